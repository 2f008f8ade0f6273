"""The session file's SQLite schema, its version, and forward migrations.

Raw data tables (``spectra``, ``frames``, ``gripper_states``, ``arm_states``, ``events``,
``phases``, ``trials``, ``trial_stops``) are append-only: rows are inserted, never updated
or deleted. Annotations (``label_events``, ``exclusions``, ``notes``) live in their own
tables, and every change is a new row, so the history is the data.

Times: ``t_ns`` columns are on the recording machine's ``time.monotonic_ns()`` clock; the
``meta`` keys ``monotonic_origin_ns`` and ``wall_origin`` (Unix seconds) map them to wall time.
Wall-clock columns named ``at`` are Unix seconds.
"""

from __future__ import annotations

import sqlite3

from spectrogui.core.session.errors import SessionError

__all__ = ["SCHEMA_VERSION", "APPLICATION_ID", "create_schema", "check_schema", "migrate"]

#: Version of the layout below. Bump it and add a migration for every change.
SCHEMA_VERSION = 2
#: SQLite ``application_id`` of a SpectroGUI session ("SGSS"), so other tools can tell.
APPLICATION_ID = 0x53475353

DDL = """
CREATE TABLE meta (
    key   TEXT PRIMARY KEY,
    value TEXT NOT NULL
);
CREATE TABLE streams (
    name        TEXT PRIMARY KEY,        -- 'spectrometer', 'scene', 'endoscope', ...
    kind        TEXT NOT NULL,           -- 'spectrum' | 'frame' | 'gripper' | 'arm'
    identity    TEXT,                    -- JSON of the device identity
    wavelengths BLOB                     -- float64 nm per pixel (spectrum streams)
);
CREATE TABLE calibrations (
    id    INTEGER PRIMARY KEY,
    t_ns  INTEGER NOT NULL,
    data  TEXT NOT NULL                  -- JSON of core.calibration.Calibration.to_dict()
);
CREATE TABLE trials (
    id             INTEGER PRIMARY KEY,
    start_ns       INTEGER NOT NULL,
    started_at     REAL NOT NULL,
    plan_index     INTEGER,
    calibration_id INTEGER REFERENCES calibrations(id),
    source         TEXT                  -- where an imported trial came from (file name)
);
CREATE TABLE trial_stops (
    trial_id INTEGER PRIMARY KEY REFERENCES trials(id),
    stop_ns  INTEGER NOT NULL,
    status   TEXT NOT NULL CHECK (status IN ('completed', 'aborted', 'failed')),
    reason   TEXT NOT NULL DEFAULT ''
);
CREATE TABLE phases (
    id       INTEGER PRIMARY KEY,
    trial_id INTEGER NOT NULL REFERENCES trials(id),
    name     TEXT NOT NULL,
    t_ns     INTEGER NOT NULL
);
CREATE TABLE spectra (
    id             INTEGER PRIMARY KEY,
    stream         TEXT NOT NULL DEFAULT 'spectrometer',
    trial_id       INTEGER REFERENCES trials(id),
    seq            INTEGER NOT NULL,
    t_ns           INTEGER NOT NULL,
    device_seq     INTEGER,
    device_t_ns    INTEGER,
    integration_ms REAL NOT NULL,
    scans          INTEGER NOT NULL,
    phase          TEXT,
    dtype          TEXT NOT NULL,        -- numpy dtype string of counts, e.g. '<f8'
    n_pixels       INTEGER NOT NULL,
    counts         BLOB NOT NULL         -- raw counts, n_pixels values of dtype
);
CREATE INDEX spectra_trial ON spectra(trial_id, t_ns);
CREATE TABLE frames (
    id         INTEGER PRIMARY KEY,
    stream     TEXT NOT NULL,
    trial_id   INTEGER REFERENCES trials(id),
    seq        INTEGER NOT NULL,
    t_ns       INTEGER NOT NULL,
    device_seq INTEGER,
    width      INTEGER NOT NULL,
    height     INTEGER NOT NULL,
    jpeg       BLOB NOT NULL
);
CREATE INDEX frames_trial ON frames(trial_id, stream, t_ns);
CREATE TABLE gripper_states (
    id           INTEGER PRIMARY KEY,
    trial_id     INTEGER REFERENCES trials(id),
    seq          INTEGER NOT NULL,
    t_ns         INTEGER NOT NULL,
    position_mm  REAL NOT NULL,
    requested_mm REAL NOT NULL,
    force_n      REAL NOT NULL,
    current_ma   REAL NOT NULL,
    object       INTEGER NOT NULL,
    activated    INTEGER NOT NULL,
    moving       INTEGER NOT NULL,
    fault        INTEGER NOT NULL
);
CREATE INDEX gripper_trial ON gripper_states(trial_id, t_ns);
CREATE TABLE arm_states (
    id              INTEGER PRIMARY KEY,
    trial_id        INTEGER REFERENCES trials(id),
    seq             INTEGER NOT NULL,
    t_ns            INTEGER NOT NULL,
    x REAL NOT NULL, y REAL NOT NULL, z REAL NOT NULL,
    rx REAL NOT NULL, ry REAL NOT NULL, rz REAL NOT NULL,
    joints          BLOB NOT NULL,       -- 6 float64 radians
    moving          INTEGER NOT NULL,
    protective_stop INTEGER NOT NULL
);
CREATE INDEX arm_trial ON arm_states(trial_id, t_ns);
CREATE TABLE events (
    id       INTEGER PRIMARY KEY,
    trial_id INTEGER REFERENCES trials(id),
    t_ns     INTEGER NOT NULL,
    kind     TEXT NOT NULL,              -- 'info' | 'warning' | 'error' | ...
    stream   TEXT NOT NULL DEFAULT '',
    message  TEXT NOT NULL
);
CREATE TABLE recorder_progress (        -- what the recorder reported committed, per stream
    stream    TEXT PRIMARY KEY,
    committed INTEGER NOT NULL
);
-- annotations ---------------------------------------------------------------------------
CREATE TABLE label_events (
    id       INTEGER PRIMARY KEY,
    trial_id INTEGER NOT NULL REFERENCES trials(id),
    start_ns INTEGER,                    -- NULL with end_ns NULL: the whole trial
    end_ns   INTEGER,
    field    TEXT NOT NULL CHECK (field IN ('label', 'object_id', 'rotation_deg')),
    old      TEXT,
    new      TEXT,
    reason   TEXT NOT NULL DEFAULT '',
    author   TEXT NOT NULL DEFAULT '',
    at       REAL NOT NULL,
    reverts  INTEGER REFERENCES label_events(id)
);
CREATE INDEX label_events_trial ON label_events(trial_id, id);
CREATE TABLE exclusions (
    id       INTEGER PRIMARY KEY,
    trial_id INTEGER NOT NULL REFERENCES trials(id),
    start_ns INTEGER,                    -- NULL with end_ns NULL: the whole trial
    end_ns   INTEGER,
    excluded INTEGER NOT NULL,           -- 1 exclude, 0 include again
    reason   TEXT NOT NULL DEFAULT '',
    author   TEXT NOT NULL DEFAULT '',
    at       REAL NOT NULL,
    reverts  INTEGER REFERENCES exclusions(id)
);
CREATE TABLE notes (
    id       INTEGER PRIMARY KEY,
    trial_id INTEGER REFERENCES trials(id),
    t_ns     INTEGER,
    text     TEXT NOT NULL,
    author   TEXT NOT NULL DEFAULT '',
    at       REAL NOT NULL
);
"""

#: Schema 2: the live classifier's models and its predictions (one row per classified
#: spectrum; ``trial_id`` NULL outside trials).
PREDICTIONS_DDL = """
-- live classification (schema 2) ------------------------------------------------------------
CREATE TABLE models (                   -- the classifiers whose predictions are stored
    model_id TEXT PRIMARY KEY,           -- TrainedModel.model_id (hash of the model)
    name     TEXT NOT NULL DEFAULT '',
    classes  TEXT NOT NULL               -- JSON list of class ids, the order of the blobs
);
CREATE TABLE predictions (
    id           INTEGER PRIMARY KEY,
    trial_id     INTEGER REFERENCES trials(id),
    t_ns         INTEGER NOT NULL,       -- arrival time of the classified spectrum
    spectrum_seq INTEGER NOT NULL,       -- its hub sequence number (spectra.seq)
    model_id     TEXT NOT NULL,
    probabilities BLOB NOT NULL,         -- float32 per class (models.classes order)
    belief       BLOB NOT NULL,          -- float32 Bayes-filter belief after this update
    decision     TEXT                    -- class id decided so far in the trial, else NULL
);
CREATE INDEX predictions_trial ON predictions(trial_id, t_ns);
"""
DDL += PREDICTIONS_DDL

#: ``{from_version: SQL}`` run in order to bring a file to SCHEMA_VERSION; a change adds
#: e.g. ``2: "ALTER TABLE ..."``.
MIGRATIONS: dict[int, str] = {
    1: PREDICTIONS_DDL + "UPDATE meta SET value = '2' WHERE key = 'schema_version';\n",
}

REQUIRED_TABLES = ("meta", "trials", "trial_stops", "spectra", "frames", "label_events")


def create_schema(conn: sqlite3.Connection) -> None:
    """Create every table of a new, empty session file."""
    conn.executescript(DDL)
    conn.execute(f"PRAGMA application_id = {APPLICATION_ID}")
    conn.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")


def file_version(conn: sqlite3.Connection, path) -> int:
    """The schema version of an open file; :class:`SessionError` if it is no session."""
    try:
        tables = {r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type='table'")}
        version = conn.execute("PRAGMA user_version").fetchone()[0]
    except sqlite3.DatabaseError as err:
        if "not a database" in str(err):
            raise SessionError(path, "is not a SpectroGUI session (not an SQLite file).") from None
        raise SessionError(path, f"is damaged or truncated ({err}).") from None
    missing = [t for t in REQUIRED_TABLES if t not in tables]
    if missing:
        raise SessionError(
            path, f"is an SQLite file but not a SpectroGUI session (no {', '.join(missing)} table)."
        )
    return int(version)


def check_schema(conn: sqlite3.Connection, path) -> int:
    """Refuse files this app cannot read; return their version (may be older)."""
    version = file_version(conn, path)
    if version > SCHEMA_VERSION:
        raise SessionError(
            path,
            f"was written by a newer SpectroGUI (session format "
            f"{version}, this app reads up to {SCHEMA_VERSION}): "
            "update SpectroGUI to open it.",
        )
    if version < 1:
        raise SessionError(path, f"has an unknown session format version {version}.")
    return version


def migrate(conn: sqlite3.Connection, path) -> None:
    """Bring an older file forward to SCHEMA_VERSION in one transaction."""
    version = check_schema(conn, path)
    if version == SCHEMA_VERSION:
        return
    with conn:
        for v in range(version, SCHEMA_VERSION):
            conn.executescript(MIGRATIONS[v])
        conn.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")
