"""A session file: one SQLite database in WAL mode holding raw data and annotations.

``Session.create(path)`` makes a new file, ``Session.open(path)`` opens one for reading and
annotating, ``Session.open(path, read_only=True)`` opens it read-only (safe while another
process records into it). Raw data is only ever inserted; annotations are appended as
events, so every change is kept and can be reverted.

Writes are not committed until :meth:`Session.commit` (the recorder commits its batches at
least every 250 ms). Annotation calls commit at once: a relabel is never lost.

Opening, creating, checkpointing and closing the file live in :mod:`.session_file`
(:class:`~.session_file.SessionFile`, the base class); this module is the data and
annotation API. Every problem with a file is a :class:`SessionError` naming the file: missing, empty,
truncated, not SQLite, not a session, or from a newer app.

The file alone is the whole session: while recording, :meth:`Session.checkpoint_if_due`
folds the write-ahead log (``-wal``) into the main file every ``CHECKPOINT_INTERVAL_S`` in a
child process that outlives a crash of the recorder (:mod:`.checkpointer`,
:mod:`spectrogui.wal_guard`): a checkpoint is never cut off half-way, and after a kill the
child folds the whole ``-wal`` in, so a copy of just the ``.sgsession`` holds everything
committed; a clean close, and opening for writing after a crash, fold it in completely and
truncate it. A session in a
read-only place (a CD, a write-protected share, another user's folder) opens read-only
without SQLite writing anything beside it.
"""

from __future__ import annotations

import json
import sqlite3
import time
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from spectrogui.core.session.errors import SessionError
from spectrogui.core.session.models import (
    Exclusion,
    LabelEvent,
    Note,
    RangeLabel,
    SpectraTable,
    TrialInfo,
)
from spectrogui.core.session.predictions import ModelRecord, Prediction, to_blob
from spectrogui.core.session.session_file import (  # noqa: F401  (re-exported)
    CHECKPOINT_INTERVAL_S,
    SESSION_SUFFIX,
    SessionFile,
    _file_uri,
    _json,
    default_author,
)

__all__ = ["Session", "SESSION_SUFFIX", "CHECKPOINT_INTERVAL_S", "default_author"]

LABEL_FIELDS = ("label", "object_id", "rotation_deg")
#: Row tables holding one stream's samples, and the column that names the stream.
SAMPLE_TABLES = {
    "spectra": "stream",
    "frames": "stream",
    "gripper_states": None,
    "arm_states": None,
}


class Session(SessionFile):
    """An open ``.sgsession`` file: its data and annotations. Open it with
    :meth:`~.session_file.SessionFile.create` or :meth:`~.session_file.SessionFile.open`
    (``Session.create(path)``, ``Session.open(path, read_only=True)``), not the constructor.
    """

    # -- metadata ------------------------------------------------------------------------------
    @property
    def meta(self) -> dict[str, Any]:
        """Session metadata (schema version, app version, origins, rig, devices, ...)."""
        return {
            k: self._loads(v, f"metadata {k!r}")
            for k, v in self.conn.execute("SELECT key, value FROM meta")
        }

    def _loads(self, text: Any, what: str) -> Any:
        """JSON stored in the file; damage is a :class:`SessionError` naming ``what``."""
        try:
            return json.loads(text)
        except (ValueError, TypeError, RecursionError):
            raise SessionError(self.path, f"{what} is damaged (not valid JSON).") from None

    def _array(self, blob: Any, dtype: Any, what: str, n: int | None = None) -> np.ndarray:
        """A numpy vector stored as bytes; a wrong length or type is a :class:`SessionError`
        naming ``what``."""
        try:
            dt = np.dtype(dtype)
            if dt.kind not in "fiub" or not isinstance(blob, (bytes, memoryview)):
                raise TypeError
            arr = np.frombuffer(blob, dtype=dt)
        except (TypeError, ValueError):
            size = len(blob) if isinstance(blob, (bytes, str, memoryview)) else None
            held = f"{size} bytes" if size is not None else f"a {type(blob).__name__}"
            raise SessionError(
                self.path, f"{what} is damaged ({held} of {str(dtype)[:20]!r} is no array)."
            ) from None
        if n is not None and arr.size != n:
            raise SessionError(self.path, f"{what} is damaged (it has {arr.size} values, not {n}).")
        return arr

    @property
    def schema_version(self) -> int:
        """The file's schema version."""
        return int(self.conn.execute("PRAGMA user_version").fetchone()[0])

    def set_meta(self, key: str, value: Any) -> None:
        """Store one metadata value (JSON-serialisable)."""
        self._need_writable()
        self.conn.execute(
            "INSERT OR REPLACE INTO meta(key, value) VALUES (?, ?)", (key, _json(value))
        )

    def register_stream(
        self,
        name: str,
        kind: str,
        *,
        identity: dict | None = None,
        wavelengths: np.ndarray | None = None,
    ) -> None:
        """Declare a stream (idempotent): its kind, device identity and wavelength axis (nm)."""
        self._need_writable()
        wl = None if wavelengths is None else np.asarray(wavelengths, "<f8").tobytes()
        self.conn.execute(
            "INSERT INTO streams(name, kind, identity, wavelengths) VALUES (?, ?, ?, ?) "
            "ON CONFLICT(name) DO UPDATE SET identity=excluded.identity, "
            "wavelengths=COALESCE(excluded.wavelengths, streams.wavelengths)",
            (name, kind, None if identity is None else _json(identity), wl),
        )

    def streams(self) -> dict[str, dict[str, Any]]:
        """``{name: {"kind", "identity", "wavelengths"}}`` of every declared stream."""
        out = {}
        for name, kind, ident, wl in self.conn.execute(
            "SELECT name, kind, identity, wavelengths FROM streams"
        ):
            out[name] = {
                "kind": kind,
                "identity": self._loads(ident, f"the identity of stream {name!r}")
                if ident
                else None,
                "wavelengths": None
                if wl is None
                else self._array(wl, "<f8", f"the wavelength axis of stream {name!r}"),
            }
        return out

    def wavelengths(self, stream: str = "spectrometer") -> np.ndarray | None:
        """Wavelength axis in nm of a spectrum stream, or None if unknown."""
        row = self.conn.execute(
            "SELECT wavelengths FROM streams WHERE name=?", (stream,)
        ).fetchone()
        if row is None or row[0] is None:
            return None
        return self._array(row[0], "<f8", f"the wavelength axis of stream {stream!r}")

    def add_calibration(self, calibration: dict, t_ns: int) -> int:
        """Store a calibration (``Calibration.to_dict()``); returns its id."""
        self._need_writable()
        cur = self.conn.execute(
            "INSERT INTO calibrations(t_ns, data) VALUES (?, ?)", (int(t_ns), _json(calibration))
        )
        return int(cur.lastrowid)

    def calibration(self, calibration_id: int | None = None) -> dict | None:
        """A stored calibration dict by id, or the latest one; None if there is none."""
        if calibration_id is None:
            row = self.conn.execute("SELECT data FROM calibrations ORDER BY id DESC LIMIT 1")
        else:
            row = self.conn.execute("SELECT data FROM calibrations WHERE id=?", (calibration_id,))
        row = row.fetchone()
        return None if row is None else self._loads(row[0], "a stored calibration")

    # -- trials (raw) ------------------------------------------------------------------------------
    def begin_trial(
        self,
        *,
        t_ns: int,
        label: str | None = None,
        object_id: str | None = None,
        rotation_deg: float | None = None,
        plan_index: int | None = None,
        calibration_id: int | None = None,
        source: str | None = None,
        author: str | None = None,
        started_at: float | None = None,
    ) -> int:
        """Start a trial at ``t_ns``; its initial label fields become label events."""
        self._need_writable()
        cur = self.conn.execute(
            "INSERT INTO trials(start_ns, started_at, plan_index, calibration_id, source) "
            "VALUES (?, ?, ?, ?, ?)",
            (
                int(t_ns),
                time.time() if started_at is None else started_at,
                plan_index,
                calibration_id,
                source,
            ),
        )
        trial_id = int(cur.lastrowid)
        who = author or default_author()
        for fld, value in (
            ("label", label),
            ("object_id", object_id),
            ("rotation_deg", rotation_deg),
        ):
            if value is not None:
                self._insert_label_event(trial_id, fld, None, value, "recorded", who)
        return trial_id

    def end_trial(
        self, trial_id: int, *, t_ns: int, status: str = "completed", reason: str = ""
    ) -> None:
        """Record a trial's stop: ``status`` is completed, aborted or failed."""
        self._need_writable()
        if status not in ("completed", "aborted", "failed"):
            raise ValueError(f"status must be completed, aborted or failed, not {status!r}")
        try:
            self.conn.execute(
                "INSERT INTO trial_stops(trial_id, stop_ns, status, reason) VALUES (?, ?, ?, ?)",
                (trial_id, int(t_ns), status, reason),
            )
        except sqlite3.IntegrityError:
            raise SessionError(
                self.path, f"trial {trial_id} has already stopped or does not exist."
            ) from None

    def add_phase(self, trial_id: int, name: str, t_ns: int) -> None:
        """Record that ``trial_id`` entered phase ``name`` at ``t_ns``."""
        self._need_writable()
        self.conn.execute(
            "INSERT INTO phases(trial_id, name, t_ns) VALUES (?, ?, ?)", (trial_id, name, int(t_ns))
        )

    # -- samples (raw, batched) ------------------------------------------------------------------
    def insert_spectra(self, rows: Iterable[Sequence]) -> None:
        """Insert spectra rows ``(stream, trial_id, seq, t_ns, device_seq, device_t_ns,
        integration_ms, scans, phase, counts)`` where ``counts`` is a 1-D numpy array."""
        self._need_writable()
        self.conn.executemany(
            "INSERT INTO spectra(stream, trial_id, seq, t_ns, device_seq, device_t_ns, "
            "integration_ms, scans, phase, dtype, n_pixels, counts) "
            "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
            (
                (
                    r[0],
                    r[1],
                    r[2],
                    r[3],
                    r[4],
                    r[5],
                    r[6],
                    r[7],
                    r[8],
                    r[9].dtype.str,
                    r[9].size,
                    r[9].tobytes(),
                )
                for r in rows
            ),
        )

    def insert_frames(self, rows: Iterable[Sequence]) -> None:
        """Insert frame rows ``(stream, trial_id, seq, t_ns, device_seq, width, height, jpeg)``."""
        self._need_writable()
        self.conn.executemany(
            "INSERT INTO frames(stream, trial_id, seq, t_ns, device_seq, width, height, jpeg) "
            "VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
            rows,
        )

    def insert_gripper_states(self, rows: Iterable[Sequence]) -> None:
        """Insert ``(trial_id, seq, t_ns, position_mm, requested_mm, force_n, current_ma,
        object, activated, moving, fault)`` rows."""
        self._need_writable()
        self.conn.executemany(
            "INSERT INTO gripper_states(trial_id, seq, t_ns, position_mm, requested_mm, "
            "force_n, current_ma, object, activated, moving, fault) "
            "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
            rows,
        )

    def insert_arm_states(self, rows: Iterable[Sequence]) -> None:
        """Insert ``(trial_id, seq, t_ns, x, y, z, rx, ry, rz, joints, moving,
        protective_stop)`` rows; ``joints`` is a (6,) array."""
        self._need_writable()
        self.conn.executemany(
            "INSERT INTO arm_states(trial_id, seq, t_ns, x, y, z, rx, ry, rz, joints, moving, "
            "protective_stop) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
            ((*r[:9], np.asarray(r[9], "<f8").tobytes(), r[10], r[11]) for r in rows),
        )

    def add_event(
        self, kind: str, message: str, *, t_ns: int, stream: str = "", trial_id: int | None = None
    ) -> None:
        """Record an event (device error, operator action, ...)."""
        self._need_writable()
        self.conn.execute(
            "INSERT INTO events(trial_id, t_ns, kind, stream, message) VALUES (?, ?, ?, ?, ?)",
            (trial_id, int(t_ns), kind, stream, message),
        )

    def set_recorder_progress(self, committed: dict[str, int]) -> None:
        """Store the recorder's committed count per stream (in the same transaction)."""
        self.conn.executemany(
            "INSERT INTO recorder_progress(stream, committed) VALUES (?, ?) "
            "ON CONFLICT(stream) DO UPDATE SET committed=excluded.committed",
            list(committed.items()),
        )

    def recorder_progress(self) -> dict[str, int]:
        """What the recorder last reported committed, per stream (cumulative over the file)."""
        return dict(self.conn.execute("SELECT stream, committed FROM recorder_progress"))

    # -- live classification (schema 2) ---------------------------------------------------------
    def add_model(self, model_id: str, name: str, classes: Sequence[str]) -> None:
        """Name a classifier whose predictions this file holds (idempotent per model_id)."""
        self._need_writable()
        self.conn.execute(
            "INSERT INTO models(model_id, name, classes) VALUES (?, ?, ?) "
            "ON CONFLICT(model_id) DO UPDATE SET name=excluded.name",
            (str(model_id), str(name), json.dumps([str(c) for c in classes])),
        )

    def add_predictions(self, rows: Iterable[Sequence]) -> None:
        """Insert prediction rows ``(trial_id, t_ns, spectrum_seq, model_id, probabilities,
        belief, decision)``; the vectors are (k,) arrays stored as float32, ``decision`` a
        class id or None. Not committed until :meth:`commit`."""
        self._need_writable()
        self.conn.executemany(
            "INSERT INTO predictions(trial_id, t_ns, spectrum_seq, model_id, probabilities, "
            "belief, decision) VALUES (?, ?, ?, ?, ?, ?, ?)",
            (
                (
                    r[0],
                    int(r[1]),
                    int(r[2]),
                    str(r[3]),
                    to_blob(r[4]),
                    to_blob(r[5]),
                    None if r[6] is None else str(r[6]),
                )
                for r in rows
            ),
        )

    def _has_predictions(self) -> bool:
        return self.schema_version >= 2  # a read-only older file has no such tables

    def models(self) -> dict[str, ModelRecord]:
        """``{model_id: ModelRecord}`` of the classifiers named in this file."""
        if not self._has_predictions():
            return {}
        return {
            mid: ModelRecord(mid, name, tuple(self._loads(classes, f"model {mid!r}")))
            for mid, name, classes in self.conn.execute(
                "SELECT model_id, name, classes FROM models ORDER BY rowid"
            )
        }

    def predictions(self, trial_id: int | None = None) -> list[Prediction]:
        """Stored predictions of a trial (None: the whole file), in time order."""
        if not self._has_predictions():
            return []
        where, args = ("WHERE trial_id=?", (trial_id,)) if trial_id is not None else ("", ())
        return [
            Prediction(
                i,
                tid,
                t,
                seq,
                mid,
                self._array(p, "<f4", f"prediction {i}"),
                self._array(b, "<f4", f"prediction {i}"),
                d,
            )
            for i, tid, t, seq, mid, p, b, d in self.conn.execute(
                "SELECT id, trial_id, t_ns, spectrum_seq, model_id, probabilities, belief, "
                f"decision FROM predictions {where} ORDER BY t_ns, id",
                args,
            )
        ]

    # -- reading -----------------------------------------------------------------------------------
    def counts(self, trial_id: int | None = None) -> dict[str, int]:
        """Samples per stream, in one trial or (None) in the whole file."""
        where, args = ("WHERE trial_id=?", (trial_id,)) if trial_id is not None else ("", ())
        out: dict[str, int] = {}
        for stream, n in self.conn.execute(
            f"SELECT stream, count(*) FROM spectra {where} GROUP BY stream", args
        ):
            out[stream] = n
        for stream, n in self.conn.execute(
            f"SELECT stream, count(*) FROM frames {where} GROUP BY stream", args
        ):
            out[stream] = n
        for table, name in (("gripper_states", "gripper"), ("arm_states", "arm")):
            n = self.conn.execute(f"SELECT count(*) FROM {table} {where}", args).fetchone()[0]
            if n:
                out[name] = n
        return out

    def time_span(self) -> tuple[int, int] | None:
        """(first, last) ``t_ns`` of any spectrum or trial boundary, None for an empty file."""
        row = self.conn.execute(
            "SELECT min(t), max(t) FROM (SELECT min(t_ns) t FROM spectra UNION ALL "
            "SELECT max(t_ns) FROM spectra UNION ALL SELECT min(start_ns) FROM trials "
            "UNION ALL SELECT max(stop_ns) FROM trial_stops)"
        ).fetchone()
        return None if row[0] is None else (int(row[0]), int(row[1]))

    def trials(self) -> list[TrialInfo]:
        """Every trial with its current labels, status and per-stream counts, in order."""
        counts: dict[int, dict[str, int]] = {}
        for tid, stream, n in self.conn.execute(
            "SELECT trial_id, stream, count(*) FROM spectra WHERE trial_id IS NOT NULL "
            "GROUP BY trial_id, stream UNION ALL "
            "SELECT trial_id, stream, count(*) FROM frames WHERE trial_id IS NOT NULL "
            "GROUP BY trial_id, stream UNION ALL "
            "SELECT trial_id, 'gripper', count(*) FROM gripper_states "
            "WHERE trial_id IS NOT NULL GROUP BY trial_id UNION ALL "
            "SELECT trial_id, 'arm', count(*) FROM arm_states WHERE trial_id IS NOT NULL "
            "GROUP BY trial_id"
        ):
            counts.setdefault(tid, {})[stream] = n
        labels = self._current_labels()
        excluded = self._trial_exclusion_state()
        out = []
        for (
            tid,
            start_ns,
            started_at,
            plan_index,
            source,
            stop_ns,
            status,
            reason,
        ) in self.conn.execute(
            "SELECT t.id, t.start_ns, t.started_at, t.plan_index, t.source, s.stop_ns, "
            "s.status, s.reason FROM trials t LEFT JOIN trial_stops s "
            "ON s.trial_id = t.id ORDER BY t.id"
        ):
            lab = labels.get(tid, {})
            rot = lab.get("rotation_deg")
            out.append(
                TrialInfo(
                    id=tid,
                    label=lab.get("label"),
                    object_id=lab.get("object_id"),
                    rotation_deg=None if rot is None else float(rot),
                    status=status or "interrupted",
                    reason=reason or "",
                    start_ns=start_ns,
                    stop_ns=stop_ns,
                    started_at=started_at,
                    counts=counts.get(tid, {}),
                    excluded=excluded.get(tid, False),
                    plan_index=plan_index,
                    source=source,
                )
            )
        return out

    def trial(self, trial_id: int) -> TrialInfo:
        """One trial by id (:class:`SessionError` if there is none)."""
        for t in self.trials():
            if t.id == trial_id:
                return t
        raise SessionError(self.path, f"has no trial {trial_id}.")

    def phases(self, trial_id: int) -> list[tuple[str, int]]:
        """``[(phase name, t_ns), ...]`` of a trial in time order."""
        return [
            (n, t)
            for n, t in self.conn.execute(
                "SELECT name, t_ns FROM phases WHERE trial_id=? ORDER BY t_ns, id", (trial_id,)
            )
        ]

    def events(self, trial_id: int | None = None) -> list[tuple[int, str, str, str]]:
        """``[(t_ns, kind, stream, message), ...]`` of a trial or the whole file."""
        where, args = ("WHERE trial_id=?", (trial_id,)) if trial_id is not None else ("", ())
        return list(
            self.conn.execute(
                f"SELECT t_ns, kind, stream, message FROM events {where} ORDER BY t_ns, id", args
            )
        )

    def spectra(
        self,
        trial_id: int | None = None,
        *,
        stream: str = "spectrometer",
        include_excluded: bool = True,
        since_id: int = 0,
    ) -> SpectraTable:
        """Spectra of a trial (or, with None, of the whole file), oldest first.

        ``since_id`` returns only rows with a larger id (for following a live recording).
        """
        where = ["stream=?", "id>?"]
        args: list[Any] = [stream, since_id]
        if trial_id is not None:
            where.append("trial_id=?")
            args.append(trial_id)
        rows = self.conn.execute(
            "SELECT id, trial_id, t_ns, integration_ms, scans, phase, dtype, n_pixels, counts "
            f"FROM spectra WHERE {' AND '.join(where)} ORDER BY id",
            args,
        ).fetchall()
        n = len(rows)
        npx = rows[0][7] if rows else 0
        if not isinstance(npx, int) or not 0 <= npx <= 1_000_000:
            raise SessionError(self.path, f"spectrum {rows[0][0]} has a damaged pixel count.")
        counts = np.empty((n, npx), dtype=np.float64)
        for i, r in enumerate(rows):
            if r[7] != npx:
                raise SessionError(self.path, f"spectrum {r[0]} has {r[7]} pixels, others {npx}.")
            counts[i] = self._array(r[8], r[6], f"spectrum {r[0]}", npx)
        table = SpectraTable(
            ids=np.array([r[0] for r in rows], dtype=np.int64),
            trial_id=np.array([-1 if r[1] is None else r[1] for r in rows], dtype=np.int64),
            t_ns=np.array([r[2] for r in rows], dtype=np.int64),
            counts=counts,
            integration_ms=np.array([r[3] for r in rows], dtype=float),
            scans=np.array([r[4] for r in rows], dtype=np.int64),
            phase=[r[5] for r in rows],
            excluded=np.zeros(n, dtype=bool),
        )
        table.excluded = self._excluded_mask(table.trial_id, table.t_ns)
        if not include_excluded and table.excluded.any():
            keep = ~table.excluded
            table = SpectraTable(
                table.ids[keep],
                table.trial_id[keep],
                table.t_ns[keep],
                table.counts[keep],
                table.integration_ms[keep],
                table.scans[keep],
                [p for p, k in zip(table.phase, keep) if k],
                table.excluded[keep],
            )
        return table

    def frame_index(self, trial_id: int | None, stream: str) -> list[tuple[int, int]]:
        """``[(frame id, t_ns), ...]`` of one camera stream in a trial (None: whole file)."""
        if trial_id is None:
            q, args = "SELECT id, t_ns FROM frames WHERE stream=? ORDER BY t_ns", (stream,)
        else:
            q = "SELECT id, t_ns FROM frames WHERE stream=? AND trial_id=? ORDER BY t_ns"
            args = (stream, trial_id)
        return [(i, t) for i, t in self.conn.execute(q, args)]

    def frame_jpeg(self, frame_id: int) -> bytes:
        """The JPEG bytes of one frame."""
        row = self.conn.execute("SELECT jpeg FROM frames WHERE id=?", (frame_id,)).fetchone()
        if row is None:
            raise SessionError(self.path, f"has no frame {frame_id}.")
        return bytes(row[0])

    def frame_image(self, frame_id: int) -> np.ndarray:
        """One frame decoded to RGB uint8 (height, width, 3)."""
        import cv2

        data = np.frombuffer(self.frame_jpeg(frame_id), dtype=np.uint8)
        bgr = cv2.imdecode(data, cv2.IMREAD_COLOR)
        if bgr is None:
            raise SessionError(self.path, f"frame {frame_id} is not a readable JPEG.")
        return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)

    def gripper_states(self, trial_id: int | None) -> dict[str, np.ndarray]:
        """Gripper columns as arrays: t_ns, position_mm, force_n, current_ma, object, ..."""
        cols = (
            "t_ns",
            "position_mm",
            "requested_mm",
            "force_n",
            "current_ma",
            "object",
            "activated",
            "moving",
            "fault",
        )
        return self._columns("gripper_states", cols, trial_id)

    def arm_states(self, trial_id: int | None) -> dict[str, np.ndarray]:
        """Arm columns as arrays: t_ns, x, y, z (m), rx, ry, rz (rad), moving, ..."""
        cols = ("t_ns", "x", "y", "z", "rx", "ry", "rz", "moving", "protective_stop")
        return self._columns("arm_states", cols, trial_id)

    def _columns(
        self, table: str, cols: Sequence[str], trial_id: int | None
    ) -> dict[str, np.ndarray]:
        where, args = ("WHERE trial_id=?", (trial_id,)) if trial_id is not None else ("", ())
        rows = self.conn.execute(
            f"SELECT {', '.join(cols)} FROM {table} {where} ORDER BY t_ns, id", args
        ).fetchall()
        data = np.array(rows, dtype=float).reshape(len(rows), len(cols))
        out = {c: data[:, i] for i, c in enumerate(cols)}
        out["t_ns"] = np.array([r[0] for r in rows], dtype=np.int64)
        return out

    # -- annotations: labels ---------------------------------------------------------------------
    def _insert_label_event(
        self,
        trial_id: int,
        field: str,
        old,
        new,
        reason: str,
        author: str,
        start_ns: int | None = None,
        end_ns: int | None = None,
        reverts: int | None = None,
    ) -> int:
        if field not in LABEL_FIELDS:
            raise ValueError(f"label field must be one of {LABEL_FIELDS}, not {field!r}")
        cur = self.conn.execute(
            "INSERT INTO label_events(trial_id, start_ns, end_ns, field, old, new, reason, "
            "author, at, reverts) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
            (
                trial_id,
                start_ns,
                end_ns,
                field,
                None if old is None else str(old),
                None if new is None else str(new),
                reason,
                author,
                time.time(),
                reverts,
            ),
        )
        return int(cur.lastrowid)

    def add_label_event(
        self,
        trial_id: int,
        new: str | float | None,
        *,
        old=None,
        field: str = "label",
        reason: str = "",
        author: str | None = None,
        start_ns: int | None = None,
        end_ns: int | None = None,
    ) -> int:
        """Append a label event inside the caller's transaction (for batch writers such as
        importers; not committed until :meth:`commit`). Interactive changes use
        :meth:`set_label`, which works out ``old`` and commits at once."""
        self._need_writable()
        return self._insert_label_event(
            trial_id, field, old, new, reason, author or default_author(), start_ns, end_ns
        )

    def set_label(
        self,
        trial_id: int,
        new: str | float | None,
        *,
        field: str = "label",
        reason: str = "",
        author: str | None = None,
        start_ns: int | None = None,
        end_ns: int | None = None,
    ) -> int:
        """Change a trial's label (or object id, rotation), or a sample range's label.

        Recorded as a label event (old -> new, reason, author, time) and committed at once.
        Returns the event id.
        """
        self._need_writable()
        self.trial(trial_id)
        if (start_ns is None) != (end_ns is None):
            raise ValueError("give both start_ns and end_ns for a range label, or neither")
        if start_ns is not None and end_ns < start_ns:
            start_ns, end_ns = end_ns, start_ns
        old = (
            self._current_labels().get(trial_id, {}).get(field)
            if start_ns is None
            else self._range_label_at(trial_id, start_ns)
        )
        with self.conn:
            return self._insert_label_event(
                trial_id, field, old, new, reason, author or default_author(), start_ns, end_ns
            )

    def set_labels(
        self,
        trial_ids: Iterable[int],
        new: str | None,
        *,
        reason: str = "",
        author: str | None = None,
    ) -> list[int]:
        """Relabel several trials at once (one event each, one transaction)."""
        self._need_writable()
        labels = self._current_labels()
        who = author or default_author()
        with self.conn:
            return [
                self._insert_label_event(
                    t, "label", labels.get(t, {}).get("label"), new, reason, who
                )
                for t in trial_ids
            ]

    def label_history(self, trial_id: int) -> list[LabelEvent]:
        """Every label event of a trial, oldest first, with ``active`` False if reverted."""
        rows = self.conn.execute(
            "SELECT id, trial_id, field, old, new, reason, author, at, start_ns, end_ns, "
            "reverts FROM label_events WHERE trial_id=? ORDER BY id",
            (trial_id,),
        ).fetchall()
        active = _active_ids([(r[0], r[10]) for r in rows])
        return [LabelEvent(*r, active=r[0] in active) for r in rows]

    def revert_label_event(
        self, event_id: int, *, author: str | None = None, reason: str = "reverted"
    ) -> int:
        """Undo one label event (a revert is itself an event, and can be reverted)."""
        self._need_writable()
        row = self.conn.execute(
            "SELECT trial_id, field, old, new, start_ns, end_ns FROM label_events WHERE id=?",
            (event_id,),
        ).fetchone()
        if row is None:
            raise SessionError(self.path, f"has no label event {event_id}.")
        trial_id, field, old, new, start_ns, end_ns = row
        with self.conn:
            return self._insert_label_event(
                trial_id,
                field,
                new,
                old,
                reason,
                author or default_author(),
                start_ns,
                end_ns,
                reverts=event_id,
            )

    def _label_rows(self):
        rows = self.conn.execute(
            "SELECT id, trial_id, field, new, start_ns, end_ns, reverts FROM label_events "
            "ORDER BY id"
        ).fetchall()
        active = _active_ids([(r[0], r[6]) for r in rows])
        return [r for r in rows if r[0] in active and r[6] is None]

    def _current_labels(self) -> dict[int, dict[str, str | None]]:
        out: dict[int, dict[str, str | None]] = {}
        for _id, tid, field, new, start_ns, _end, _rev in self._label_rows():
            if start_ns is None:
                out.setdefault(tid, {})[field] = new
        return out

    def range_labels(self, trial_id: int) -> list[RangeLabel]:
        """Sample-range labels in force in a trial (later ones override earlier overlaps)."""
        return [
            RangeLabel(tid, s, e, new, i)
            for i, tid, field, new, s, e, _r in self._label_rows()
            if tid == trial_id and s is not None and field == "label"
        ]

    def _range_label_at(self, trial_id: int, t_ns: int) -> str | None:
        label = self._current_labels().get(trial_id, {}).get("label")
        for r in self.range_labels(trial_id):
            if r.start_ns <= t_ns <= r.end_ns:
                label = r.label
        return label

    def sample_labels(self, table: SpectraTable) -> list[str | None]:
        """The label of each spectrum of ``table``: its range label, else its trial's."""
        trial_labels = self._current_labels()
        ranges: dict[int, list[RangeLabel]] = {}
        for tid in set(table.trial_id.tolist()):
            ranges[tid] = self.range_labels(tid)
        out = []
        for tid, t in zip(table.trial_id.tolist(), table.t_ns.tolist()):
            label = trial_labels.get(tid, {}).get("label")
            for r in ranges.get(tid, ()):
                if r.start_ns <= t <= r.end_ns:
                    label = r.label
            out.append(label)
        return out

    # -- annotations: exclusions -------------------------------------------------------------------
    def exclude(
        self,
        trial_id: int,
        *,
        start_ns: int | None = None,
        end_ns: int | None = None,
        excluded: bool = True,
        reason: str = "",
        author: str | None = None,
    ) -> int:
        """Exclude (or with ``excluded=False`` include again) a trial or a sample range."""
        self._need_writable()
        self.trial(trial_id)
        if (start_ns is None) != (end_ns is None):
            raise ValueError("give both start_ns and end_ns for a range, or neither")
        if start_ns is not None and end_ns < start_ns:
            start_ns, end_ns = end_ns, start_ns
        with self.conn:
            cur = self.conn.execute(
                "INSERT INTO exclusions(trial_id, start_ns, end_ns, excluded, reason, author, at)"
                " VALUES (?, ?, ?, ?, ?, ?, ?)",
                (
                    trial_id,
                    start_ns,
                    end_ns,
                    int(excluded),
                    reason,
                    author or default_author(),
                    time.time(),
                ),
            )
        return int(cur.lastrowid)

    def exclusions(self, trial_id: int | None = None) -> list[Exclusion]:
        """Exclusion events of a trial (or all), oldest first, ``active`` False if reverted."""
        where, args = ("WHERE trial_id=?", (trial_id,)) if trial_id is not None else ("", ())
        rows = self.conn.execute(
            "SELECT id, trial_id, start_ns, end_ns, excluded, reason, author, at, reverts "
            f"FROM exclusions {where} ORDER BY id",
            args,
        ).fetchall()
        all_rows = self.conn.execute("SELECT id, reverts FROM exclusions").fetchall()
        active = _active_ids(all_rows)
        return [
            Exclusion(
                r[0], r[1], r[2], r[3], bool(r[4]), r[5], r[6], r[7], r[8], active=r[0] in active
            )
            for r in rows
        ]

    def revert_exclusion(
        self, exclusion_id: int, *, author: str | None = None, reason: str = "reverted"
    ) -> int:
        """Undo one exclusion event."""
        self._need_writable()
        row = self.conn.execute(
            "SELECT trial_id, start_ns, end_ns, excluded FROM exclusions WHERE id=?",
            (exclusion_id,),
        ).fetchone()
        if row is None:
            raise SessionError(self.path, f"has no exclusion {exclusion_id}.")
        with self.conn:
            cur = self.conn.execute(
                "INSERT INTO exclusions(trial_id, start_ns, end_ns, excluded, reason, author, "
                "at, reverts) VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                (
                    row[0],
                    row[1],
                    row[2],
                    int(not row[3]),
                    reason,
                    author or default_author(),
                    time.time(),
                    exclusion_id,
                ),
            )
        return int(cur.lastrowid)

    def _effective_exclusions(self) -> list[Exclusion]:
        return [e for e in self.exclusions() if e.active and e.reverts is None]

    def _trial_exclusion_state(self) -> dict[int, bool]:
        out: dict[int, bool] = {}
        for e in self._effective_exclusions():
            if e.start_ns is None:
                out[e.trial_id] = e.excluded
        return out

    def _excluded_mask(self, trial_ids: np.ndarray, t_ns: np.ndarray) -> np.ndarray:
        mask = np.zeros(trial_ids.shape, dtype=bool)
        for e in self._effective_exclusions():
            sel = trial_ids == e.trial_id
            if e.start_ns is not None:
                sel &= (t_ns >= e.start_ns) & (t_ns <= e.end_ns)
            mask[sel] = e.excluded
        return mask

    # -- annotations: notes ------------------------------------------------------------------------
    def add_note(
        self,
        text: str,
        *,
        trial_id: int | None = None,
        t_ns: int | None = None,
        author: str | None = None,
    ) -> int:
        """Add a timestamped note (to the session, a trial, or a moment of a trial)."""
        self._need_writable()
        if not text.strip():
            raise ValueError("a note needs some text")
        with self.conn:
            cur = self.conn.execute(
                "INSERT INTO notes(trial_id, t_ns, text, author, at) VALUES (?, ?, ?, ?, ?)",
                (trial_id, t_ns, text, author or default_author(), time.time()),
            )
        return int(cur.lastrowid)

    def notes(self, trial_id: int | None = None) -> list[Note]:
        """Notes of a trial (or, with None, all), oldest first."""
        where, args = ("WHERE trial_id=?", (trial_id,)) if trial_id is not None else ("", ())
        return [
            Note(*r)
            for r in self.conn.execute(
                f"SELECT id, trial_id, t_ns, text, author, at FROM notes {where} ORDER BY id", args
            )
        ]


def _active_ids(pairs: Iterable[tuple[int, int | None]]) -> set[int]:
    """Ids of events still in force: an event is undone by an active event that reverts it.

    ``pairs`` are ``(id, reverts)``. Reverts point backwards, so one pass from the newest
    event decides each: a revert that is itself undone does not undo its target.
    """
    pairs = sorted(pairs, reverse=True)
    undone: set[int] = set()
    active: set[int] = set()
    for eid, reverts in pairs:
        if eid in undone:
            continue
        active.add(eid)
        if reverts is not None:
            undone.add(reverts)
    return active
