"""Exporters: a session file to HDF5, to spectra CSV, and to the original lab's CSV layout.

Every exporter reads the session read-only inside one read transaction (a consistent
snapshot even while another process is still recording into it) and writes into the folder
``out_dir``, through temporary files renamed into place, so a failure leaves no half file.
Existing outputs are never overwritten.

HDF5 (:func:`export_hdf5`, ``<out_dir>/<session name>.h5``)
    Self-describing: every dataset has a ``description`` attribute, quantities a ``units``
    attribute; the root attributes explain the layout. Arrays are row-major (one row per
    sample); MATLAB's ``h5read`` shows them transposed. Missing values: ``""`` for text,
    ``-1`` for ids and times, NaN for numbers.

    ====================================  =====================================================
    ``/spectra/counts`` (n, px) float64   raw counts of stream ``spectrometer`` (exact values)
    ``/spectra/t_ns``, ``trial_id``, ...  per spectrum: time (ns), trial (-1: none), current
                                          ``label`` (range labels applied), ``excluded``
                                          (0/1), ``integration_ms``, ``scans``, ``phase``, ``id``
    ``/spectra/wavelengths_nm`` (px,)     wavelength axis; other spectrum streams are
                                          ``/spectra_<stream>`` (``channel`` if no axis)
    ``/trials/*``                         one row per trial: ``id``, ``label``, ``object_id``,
                                          ``rotation_deg``, ``status``, ``reason``,
                                          ``start_ns``, ``stop_ns``, ``started_at``,
                                          ``excluded``, ``source``, ``plan_index`` and any
                                          imported attributes (SLURP ``material``, ...)
    ``/frames/<stream>/jpeg`` vlen uint8  JPEG bytes per frame, with ``t_ns``, ``trial_id``,
                                          ``width``, ``height``, ``id``
    ``/gripper/*``, ``/arm/*``            robot state columns (``/arm/joints`` (n, 6) rad)
    ``/events/*``, ``/phases/*``          events and phase boundaries
    ``/annotations/label_events|exclusions|notes/*``  the full annotation history
    ``/calibration/dark|white|...``       latest calibration (per-pixel means, std, mask)
    ``/metadata``                         session metadata as attributes
    ====================================  =====================================================

CSV (:func:`export_csv`, ``<out_dir>/<session name>.csv``)
    One spectrum per row of stream ``spectrometer``: ``trial, label, t_s, excluded,
    object_id``, any imported trial attributes, then one column per wavelength (header: the
    wavelength in nm, written so it reads back exactly). ``t_s`` is exact decimal seconds of
    ``t_ns``. ``spectrogui import csv FILE --label-column label --group-column trial`` reads
    it back to the same spectra, times and labels. Other spectrum streams with a wavelength
    axis go to ``<name>_<stream>.csv``; streams without one are left out (with a note).

Lab layout (:func:`export_labcsv`, into ``out_dir`` itself, which must be empty or new)
    The layout :func:`~.importers.import_labcsv` reads: per trial ``spectral/{id}.csv``,
    ``finger_pos/{id}.csv`` (gripper position and force), ``torque/{id}.csv`` (from torque
    events, if any), ``img_close/{id}.png`` and ``img_full/{id}.png`` (the trial's first
    endoscope and scene frame, decoded from JPEG), and ``labels.csv`` (``id, label,
    object_id, rotation_deg``). The sample id is the stem of the trial's ``source`` (so an
    imported dataset keeps its ids), else the trial id. Numbers are written so they read
    back exactly. Range labels and exclusions have no place in the layout and are left out
    (a note counts them).
"""

from __future__ import annotations

import csv
import json
import os
import re
import shutil
import sqlite3
import time
from collections import Counter
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from spectrogui.core.session.csv_dialect import spreadsheet_safe
from spectrogui.core.session.errors import SessionError
from spectrogui.core.session.importers import (
    LAB_FOLDERS,
    TORQUE_EVENT,
    TRIAL_ATTRIBUTES_KEY,
    ns_to_seconds,
    trial_attributes,
)
from spectrogui.core.session.store import Session

__all__ = [
    "ExportResult",
    "export_session",
    "export_hdf5",
    "export_csv",
    "export_labcsv",
    "FORMATS",
    "HDF5_FORMAT",
    "HDF5_FORMAT_VERSION",
]

#: ``format`` attribute of an exported HDF5 file, and its layout version.
HDF5_FORMAT = "spectrogui-session"
HDF5_FORMAT_VERSION = 1
SPECTRUM_STREAM = "spectrometer"


@dataclass
class ExportResult:
    """What an export wrote: ``paths`` (files, or the folder), ``notes`` for the user, and
    ``seconds`` of wall time."""

    paths: list[Path] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    seconds: float = 0.0


# ---------------------------------------------------------------------------------- helpers
@contextmanager
def _reading(session: Session | str | os.PathLike) -> Iterator[Session]:
    """The session (opened read-only if a path) inside one read transaction."""
    owned = not isinstance(session, Session)
    s = Session.open(session, read_only=True) if owned else session
    path = s.path
    began = False
    try:
        try:
            if not s.conn.in_transaction:
                s.conn.execute("BEGIN")
                began = True
            yield s
        except sqlite3.DatabaseError as err:
            raise SessionError(path, f"is damaged or truncated ({err}).") from None
    finally:
        try:
            if began:
                s.conn.rollback()
        except sqlite3.Error:
            pass
        if owned:
            try:
                s.close()
            except sqlite3.Error:
                pass


def _target_file(out_dir: Path, name: str) -> Path:
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise SessionError(out_dir, f"cannot be created ({err.strerror or err}).") from None
    if not out_dir.is_dir():
        raise SessionError(out_dir, "is not a folder.")
    target = out_dir / name
    if target.exists():
        raise SessionError(target, "already exists: remove it or export to another folder.")
    return target


@contextmanager
def _atomic_file(target: Path) -> Iterator[Path]:
    """A temporary path beside ``target``, renamed to it when the block succeeds."""
    tmp = target.with_name(f".{target.name}.{os.getpid()}.partial")
    tmp.unlink(missing_ok=True)
    ok = False
    try:
        yield tmp
        os.replace(tmp, target)
        ok = True
    except OSError as err:
        raise SessionError(target, f"could not be written ({err.strerror or err}).") from None
    finally:
        if not ok:
            tmp.unlink(missing_ok=True)


def _str(x: Any) -> str:
    """A text cell, spreadsheet-safe: text starting with ``= + - @`` (or a tab or CR) gets a
    leading ``'`` so Excel or LibreOffice shows it instead of running it as a formula (CSV
    injection); the importers remove that quote again."""
    return spreadsheet_safe("" if x is None else str(x))


def _float_text(x: float) -> str:
    """A float as the shortest text that reads back to the same float."""
    return repr(float(x))


def _stem(session: Session) -> str:
    name = session.path.name
    return name[: -len(".sgsession")] if name.endswith(".sgsession") else session.path.stem


def _spectrum_streams(s: Session) -> list[str]:
    declared = {n: d for n, d in s.streams().items() if d["kind"] == "spectrum"}
    used = [r[0] for r in s.conn.execute("SELECT DISTINCT stream FROM spectra")]
    names = list(dict.fromkeys([*declared, *used]))
    names.sort(key=lambda n: (n != SPECTRUM_STREAM, n))
    return names


# -------------------------------------------------------------------------------------- HDF5
def export_hdf5(session: Session | str | os.PathLike, out_dir: str | os.PathLike) -> ExportResult:
    """Write ``<out_dir>/<session name>.h5`` (layout in the module docstring)."""
    import h5py

    t0 = time.perf_counter()
    out_dir = Path(out_dir)
    result = ExportResult()
    with _reading(session) as s:
        target = _target_file(out_dir, _stem(s) + ".h5")
        with _atomic_file(target) as tmp:
            try:
                with h5py.File(tmp, "w") as f:
                    _write_hdf5(s, f, result)
            except (OSError, ValueError, TypeError) as err:  # h5py reports as these
                raise SessionError(target, f"could not be written ({err}).") from None
        result.paths.append(target)
    result.seconds = time.perf_counter() - t0
    return result


def _ds(group, name: str, data, description: str, units: str | None = None, **attrs):
    """Create one dataset with its ``description`` (and ``units``) attribute."""
    ds = group.create_dataset(name, data=data)
    ds.attrs["description"] = description
    if units:
        ds.attrs["units"] = units
    for k, v in attrs.items():
        ds.attrs[k] = v
    return ds


def _text_ds(group, name: str, values: list, description: str):
    import h5py

    arr = np.array([_str(v) for v in values], dtype=object)
    ds = group.create_dataset(name, shape=(len(values),), dtype=h5py.string_dtype("utf-8"))
    if len(values):
        ds[...] = arr
    ds.attrs["description"] = description
    return ds


def _write_hdf5(s: Session, f, result: ExportResult) -> None:
    import h5py

    meta = s.meta
    f.attrs["title"] = f"SpectroGUI session {s.path.name}"
    f.attrs["format"] = HDF5_FORMAT
    f.attrs["format_version"] = HDF5_FORMAT_VERSION
    f.attrs["source_file"] = str(s.path)
    f.attrs["exported_at"] = time.time()
    f.attrs["schema_version"] = s.schema_version
    f.attrs["app_version"] = _str(meta.get("app_version"))
    f.attrs["description"] = (
        "Spectra, trials, frames, robot state, annotations and calibration of one SpectroGUI "
        "recording session. Arrays are row-major, one row per sample (MATLAB h5read shows "
        "them transposed). Times *_ns are integer nanoseconds on the recording machine's "
        "monotonic clock: wall time = /metadata wall_origin + (t_ns - /metadata "
        "monotonic_origin_ns) / 1e9. Missing values: '' for text, -1 for ids and times, NaN "
        "for numbers. Every dataset has a 'description' attribute."
    )

    # spectra, one group per spectrum stream
    streams = s.streams()
    for name in _spectrum_streams(s):
        g = f.create_group("spectra" if name == SPECTRUM_STREAM else f"spectra_{name}")
        table = s.spectra(None, stream=name)
        labels = s.sample_labels(table)
        info = streams.get(name, {})
        g.attrs["description"] = (
            f"Every spectrum of stream '{name}', one row each, in recording order."
        )
        g.attrs["stream"] = name
        g.attrs["identity"] = json.dumps(info.get("identity"), sort_keys=True)
        npx = table.counts.shape[1] if len(table) else 0
        ds = g.create_dataset(
            "counts",
            data=table.counts,
            **(
                {"compression": "gzip", "compression_opts": 4, "shuffle": True}
                if table.counts.size
                else {}
            ),
        )
        ds.attrs["description"] = (
            "Raw detector counts, one spectrum per row (n_spectra x "
            "n_pixels), exactly as recorded (gzip-compressed)."
        )
        ds.attrs["units"] = "counts"
        _ds(g, "t_ns", table.t_ns, "Arrival time of each spectrum, monotonic clock.", "ns")
        _ds(
            g,
            "trial_id",
            table.trial_id,
            "Trial of each spectrum (/trials/id); -1 = recorded outside any trial.",
        )
        _text_ds(
            g,
            "label",
            labels,
            "Current label of each spectrum: its sample-range label "
            "if one covers it, else its trial's label (latest label event); '' = "
            "unlabelled.",
        )
        _ds(
            g,
            "excluded",
            table.excluded.astype(np.uint8),
            "1 = excluded from analysis by "
            "an exclusion annotation (trial or sample range), 0 = included.",
        )
        _ds(
            g,
            "integration_ms",
            table.integration_ms,
            "Integration time per scan (0 = unknown, e.g. imported data without it).",
            "ms",
        )
        _ds(g, "scans", table.scans, "Scans the device averaged into each spectrum.")
        _text_ds(g, "phase", table.phase, "Grasp phase the spectrum was recorded in ('' = none).")
        _ds(g, "id", table.ids, "Row id of the spectrum in the session file.")
        wl = info.get("wavelengths")
        if wl is not None and (not len(table) or wl.size == npx):
            _ds(
                g,
                "wavelengths_nm",
                np.asarray(wl, dtype=np.float64),
                "Wavelength of each pixel (column of counts).",
                "nm",
            )
        else:
            _ds(
                g,
                "channel",
                np.arange(npx, dtype=np.int64),
                "Channel index of each column "
                "of counts (this device has no known wavelength axis).",
            )

    # trials
    trials = s.trials()
    attrs_by_trial = trial_attributes(s)
    g = f.create_group("trials")
    g.attrs["description"] = "One row per trial (parallel datasets, same order)."
    _ds(g, "id", np.array([t.id for t in trials], dtype=np.int64), "Trial id.")
    _text_ds(g, "label", [t.label for t in trials], "Current trial label (class); '' = none.")
    _text_ds(g, "object_id", [t.object_id for t in trials], "Object instance id; '' = none.")
    _ds(
        g,
        "rotation_deg",
        np.array(
            [np.nan if t.rotation_deg is None else t.rotation_deg for t in trials], dtype=np.float64
        ),
        "Object rotation; NaN = not recorded.",
        "deg",
    )
    _text_ds(
        g,
        "status",
        [t.status for t in trials],
        "Exit status: completed, aborted, failed, or interrupted (no stop was recorded).",
    )
    _text_ds(g, "reason", [t.reason for t in trials], "Why the trial stopped as it did.")
    _ds(
        g,
        "start_ns",
        np.array([t.start_ns for t in trials], dtype=np.int64),
        "Trial start, monotonic clock.",
        "ns",
    )
    _ds(
        g,
        "stop_ns",
        np.array([-1 if t.stop_ns is None else t.stop_ns for t in trials], dtype=np.int64),
        "Trial stop; -1 = none (interrupted).",
        "ns",
    )
    _ds(
        g,
        "started_at",
        np.array([t.started_at for t in trials], dtype=np.float64),
        "Wall-clock start, Unix time.",
        "s",
    )
    _ds(
        g,
        "excluded",
        np.array([t.excluded for t in trials], dtype=np.uint8),
        "1 = the whole trial is excluded.",
    )
    _text_ds(g, "source", [t.source for t in trials], "File an imported trial came from.")
    _ds(
        g,
        "plan_index",
        np.array([-1 if t.plan_index is None else t.plan_index for t in trials], dtype=np.int64),
        "Position in the recording plan; -1 = none.",
    )
    attr_names = sorted({k for a in attrs_by_trial.values() for k in a})
    for name in attr_names:
        ds_name = name if name not in g else f"attr_{name}"
        _text_ds(
            g,
            ds_name,
            [attrs_by_trial.get(t.id, {}).get(name) for t in trials],
            f"Trial attribute '{name}' from the imported dataset ('' = none).",
        )
    counts_by = {t.id: t.counts for t in trials}
    for name in sorted({k for c in counts_by.values() for k in c}):
        _ds(
            g,
            f"n_{name}",
            np.array([counts_by[t.id].get(name, 0) for t in trials], dtype=np.int64),
            f"Samples of stream '{name}' per trial.",
        )

    # frames
    g = f.create_group("frames")
    g.attrs["description"] = "Camera frames, one subgroup per camera stream."
    for (stream,) in s.conn.execute("SELECT DISTINCT stream FROM frames ORDER BY stream"):
        rows = s.conn.execute(
            "SELECT id, trial_id, t_ns, width, height, jpeg FROM frames "
            "WHERE stream=? ORDER BY t_ns, id",
            (stream,),
        ).fetchall()
        fg = g.create_group(stream)
        fg.attrs["description"] = f"Frames of camera '{stream}', in time order."
        ds = fg.create_dataset("jpeg", shape=(len(rows),), dtype=h5py.vlen_dtype(np.uint8))
        for i, r in enumerate(rows):
            ds[i] = np.frombuffer(r[5], dtype=np.uint8)
        ds.attrs["description"] = (
            "JPEG file bytes of each frame (decode with any JPEG "
            "reader, e.g. cv2.imdecode or MATLAB imdecode)."
        )
        _ds(fg, "t_ns", np.array([r[2] for r in rows], dtype=np.int64), "Frame time.", "ns")
        _ds(
            fg,
            "trial_id",
            np.array([-1 if r[1] is None else r[1] for r in rows], dtype=np.int64),
            "Trial of the frame; -1 = none.",
        )
        _ds(fg, "width", np.array([r[3] for r in rows], dtype=np.int64), "Width.", "px")
        _ds(fg, "height", np.array([r[4] for r in rows], dtype=np.int64), "Height.", "px")
        _ds(fg, "id", np.array([r[0] for r in rows], dtype=np.int64), "Row id in the session.")

    # gripper and arm
    _table_group(
        f,
        s,
        "gripper",
        "gripper_states",
        [
            ("t_ns", "ns", "Time of the state."),
            ("position_mm", "mm", "Finger opening."),
            ("requested_mm", "mm", "Requested opening."),
            ("force_n", "N", "Gripping force."),
            ("current_ma", "mA", "Motor current."),
            (
                "object",
                None,
                "Object detection (Robotiq gOBJ: 0 moving, 1 contact opening, 2 "
                "contact closing, 3 at position).",
            ),
            ("activated", None, "1 = activated."),
            ("moving", None, "1 = moving."),
            ("fault", None, "Fault code (0 = none)."),
        ],
        "Gripper state samples, in time order.",
    )
    _table_group(
        f,
        s,
        "arm",
        "arm_states",
        [
            ("t_ns", "ns", "Time of the state."),
            ("x", "m", "Tool x."),
            ("y", "m", "Tool y."),
            ("z", "m", "Tool z (height)."),
            ("rx", "rad", "Tool rotation vector x."),
            ("ry", "rad", "Tool rotation vector y."),
            ("rz", "rad", "Tool rotation vector z."),
            ("moving", None, "1 = moving."),
            ("protective_stop", None, "1 = protective stop."),
        ],
        "Arm state samples, in time order.",
    )
    joints = [
        np.frombuffer(r[0], "<f8")
        for r in s.conn.execute("SELECT joints FROM arm_states ORDER BY t_ns, id")
    ]
    _ds(
        f["arm"],
        "joints",
        np.array(joints, dtype=np.float64).reshape(len(joints), 6),
        "Joint angles, base to wrist 3 (n x 6).",
        "rad",
    )

    # events, phases
    g = f.create_group("events")
    g.attrs["description"] = (
        "Events (device errors, operator actions, imported torque and "
        "environment readings with JSON messages), in time order."
    )
    rows = s.conn.execute(
        "SELECT t_ns, trial_id, kind, stream, message FROM events ORDER BY t_ns, id"
    ).fetchall()
    _ds(g, "t_ns", np.array([r[0] for r in rows], dtype=np.int64), "Event time.", "ns")
    _ds(
        g,
        "trial_id",
        np.array([-1 if r[1] is None else r[1] for r in rows], dtype=np.int64),
        "Trial; -1 = none.",
    )
    _text_ds(g, "kind", [r[2] for r in rows], "Event kind (info, warning, error, torque, ...).")
    _text_ds(g, "stream", [r[3] for r in rows], "Stream the event concerns ('' = none).")
    _text_ds(g, "message", [r[4] for r in rows], "Event text.")
    g = f.create_group("phases")
    g.attrs["description"] = "Grasp phase boundaries: the trial entered 'name' at t_ns."
    rows = s.conn.execute(
        "SELECT trial_id, name, t_ns FROM phases ORDER BY trial_id, t_ns, id"
    ).fetchall()
    _ds(g, "trial_id", np.array([r[0] for r in rows], dtype=np.int64), "Trial.")
    _text_ds(g, "name", [r[1] for r in rows], "Phase name.")
    _ds(g, "t_ns", np.array([r[2] for r in rows], dtype=np.int64), "Phase start.", "ns")

    _write_annotations(f, s)
    _write_calibration(f, s, meta, result)

    g = f.create_group("metadata")
    g.attrs["description"] = (
        "Session metadata, one attribute per key (structured values as JSON text)."
    )
    for key, value in sorted(meta.items()):
        if key in (TRIAL_ATTRIBUTES_KEY,):
            continue  # written as /trials datasets
        if isinstance(value, bool):
            value = int(value)
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            g.attrs[key] = value
            continue
        text = value if isinstance(value, str) else json.dumps(value, sort_keys=True)
        if len(text.encode()) > 32_000:  # attributes are limited to 64 kB in HDF5
            ds = g.create_dataset(key, data=text, dtype=h5py.string_dtype("utf-8"))
            ds.attrs["description"] = f"Metadata '{key}' (JSON text; too large for an attribute)."
        else:
            g.attrs[key] = text


def _table_group(f, s: Session, name: str, table: str, cols, description: str) -> None:
    g = f.create_group(name)
    g.attrs["description"] = description
    names = [c[0] for c in cols]
    rows = s.conn.execute(
        f"SELECT trial_id, {', '.join(names)} FROM {table} ORDER BY t_ns, id"
    ).fetchall()
    _ds(
        g,
        "trial_id",
        np.array([-1 if r[0] is None else r[0] for r in rows], dtype=np.int64),
        "Trial; -1 = recorded outside a trial.",
    )
    for j, (col, units, desc) in enumerate(cols, start=1):
        dtype = (
            np.int64
            if col in ("t_ns", "object", "activated", "moving", "fault", "protective_stop")
            else np.float64
        )
        _ds(g, col, np.array([r[j] for r in rows], dtype=dtype), desc, units)


def _write_annotations(f, s: Session) -> None:
    g = f.create_group("annotations")
    g.attrs["description"] = (
        "The annotation history: every label change, exclusion and "
        "note, oldest first. Nothing here changes the raw data."
    )
    trials = [t.id for t in s.trials()]
    events = [e for tid in trials for e in s.label_history(tid)]
    events.sort(key=lambda e: e.id)
    lg = g.create_group("label_events")
    lg.attrs["description"] = (
        "Label events: 'field' of a trial (or of its samples in "
        "[start_ns, end_ns]) changed from 'old' to 'new'. The current "
        "value is the latest active event."
    )
    _ds(lg, "id", np.array([e.id for e in events], dtype=np.int64), "Event id.")
    _ds(lg, "trial_id", np.array([e.trial_id for e in events], dtype=np.int64), "Trial.")
    _text_ds(lg, "field", [e.field for e in events], "label, object_id or rotation_deg.")
    _text_ds(lg, "old", [e.old for e in events], "Value before ('' = none).")
    _text_ds(lg, "new", [e.new for e in events], "Value after ('' = none).")
    _text_ds(lg, "reason", [e.reason for e in events], "Why it changed.")
    _text_ds(lg, "author", [e.author for e in events], "Who changed it.")
    _ds(lg, "at", np.array([e.at for e in events], dtype=np.float64), "When, Unix time.", "s")
    _ds(
        lg,
        "start_ns",
        np.array([-1 if e.start_ns is None else e.start_ns for e in events], dtype=np.int64),
        "Range start; -1 = whole trial.",
        "ns",
    )
    _ds(
        lg,
        "end_ns",
        np.array([-1 if e.end_ns is None else e.end_ns for e in events], dtype=np.int64),
        "Range end; -1 = whole trial.",
        "ns",
    )
    _ds(
        lg,
        "reverts",
        np.array([-1 if e.reverts is None else e.reverts for e in events], dtype=np.int64),
        "Id of the event this one undoes; -1 = none.",
    )
    _ds(
        lg,
        "active",
        np.array([e.active for e in events], dtype=np.uint8),
        "0 = this event was itself reverted.",
    )
    ex = s.exclusions()
    eg = g.create_group("exclusions")
    eg.attrs["description"] = (
        "Exclusion events: excluded=1 takes a trial (or its samples "
        "in [start_ns, end_ns]) out of analysis, 0 puts it back."
    )
    _ds(eg, "id", np.array([e.id for e in ex], dtype=np.int64), "Event id.")
    _ds(eg, "trial_id", np.array([e.trial_id for e in ex], dtype=np.int64), "Trial.")
    _ds(
        eg,
        "start_ns",
        np.array([-1 if e.start_ns is None else e.start_ns for e in ex], dtype=np.int64),
        "Range start; -1 = whole trial.",
        "ns",
    )
    _ds(
        eg,
        "end_ns",
        np.array([-1 if e.end_ns is None else e.end_ns for e in ex], dtype=np.int64),
        "Range end; -1 = whole trial.",
        "ns",
    )
    _ds(
        eg,
        "excluded",
        np.array([e.excluded for e in ex], dtype=np.uint8),
        "1 = exclude, 0 = include again.",
    )
    _text_ds(eg, "reason", [e.reason for e in ex], "Why.")
    _text_ds(eg, "author", [e.author for e in ex], "Who.")
    _ds(eg, "at", np.array([e.at for e in ex], dtype=np.float64), "When, Unix time.", "s")
    _ds(
        eg,
        "reverts",
        np.array([-1 if e.reverts is None else e.reverts for e in ex], dtype=np.int64),
        "Id of the event this one undoes; -1 = none.",
    )
    _ds(
        eg,
        "active",
        np.array([e.active for e in ex], dtype=np.uint8),
        "0 = this event was itself reverted.",
    )
    notes = s.notes()
    ng = g.create_group("notes")
    ng.attrs["description"] = "Operator notes."
    _ds(ng, "id", np.array([n.id for n in notes], dtype=np.int64), "Note id.")
    _ds(
        ng,
        "trial_id",
        np.array([-1 if n.trial_id is None else n.trial_id for n in notes], dtype=np.int64),
        "Trial; -1 = the whole session.",
    )
    _ds(
        ng,
        "t_ns",
        np.array([-1 if n.t_ns is None else n.t_ns for n in notes], dtype=np.int64),
        "Moment the note is about; -1 = none.",
        "ns",
    )
    _text_ds(ng, "text", [n.text for n in notes], "Note text.")
    _text_ds(ng, "author", [n.author for n in notes], "Who wrote it.")
    _ds(ng, "at", np.array([n.at for n in notes], dtype=np.float64), "When, Unix time.", "s")


def _write_calibration(f, s: Session, meta: dict, result: ExportResult) -> None:
    g = f.create_group("calibration")
    g.attrs["description"] = (
        "Dark and white references of the latest calibration of stream "
        "'spectrometer'. Reflectance = (counts - dark) / (white - dark) "
        "where mask = 1. Empty if the session has none."
    )
    cal = s.calibration()
    if cal:
        for kind in ("dark", "white"):
            ref = cal.get(kind) or {}
            if "counts" in ref:
                _ds(
                    g,
                    kind,
                    np.asarray(ref["counts"], dtype=np.float64),
                    f"Mean raw counts of the {kind} reference per pixel.",
                    "counts",
                    n_scans=int(ref.get("n_scans", 0)),
                    integration_time_ms=float(ref.get("integration_time_ms", np.nan)),
                    scans_to_average=int(ref.get("scans_to_average", 0)),
                    acquired_at=float(ref.get("acquired_at", np.nan)),
                    device_serial=_str(ref.get("device_serial")),
                )
            if "std" in ref:
                _ds(
                    g,
                    f"{kind}_std",
                    np.asarray(ref["std"], dtype=np.float64),
                    f"Scan-to-scan standard deviation of the {kind} reference.",
                    "counts",
                )
        try:
            from spectrogui.core.spectra.calibration import Calibration

            c = Calibration.from_dict(cal)
            _ds(
                g,
                "mask",
                c.mask.astype(np.uint8),
                "1 = pixel usable for reflectance (white clearly above dark), 0 = masked.",
            )
            g.attrs["min_signal_counts"] = c.min_signal_counts
            g.attrs["min_signal_fraction"] = c.min_signal_fraction
        except Exception as err:  # a stored calibration that no longer validates
            result.notes.append(f"calibration mask not written: {err}")
        rows = s.conn.execute("SELECT id, t_ns, data FROM calibrations ORDER BY id").fetchall()
        _text_ds(
            g,
            "history_json",
            [r[2] for r in rows],
            "Every calibration stored in the "
            "session, oldest first, as JSON (Calibration.to_dict()).",
        )
    manti = meta.get("mantispectra_references")
    if isinstance(manti, dict):
        mg = g.create_group("mantispectra")
        mg.attrs["description"] = "References of the second (Mantispectra) spectrum stream."
        for kind, ref in manti.items():
            if isinstance(ref, dict) and "counts" in ref:
                _ds(
                    mg,
                    kind,
                    np.asarray(ref["counts"], dtype=np.float64),
                    f"Mean raw counts of the {kind} reference per channel.",
                    "counts",
                    n_scans=int(ref.get("n_scans", 0)),
                )


# --------------------------------------------------------------------------------------- CSV
_CSV_COLUMNS = ("trial", "label", "t_s", "excluded", "object_id")


def export_csv(session: Session | str | os.PathLike, out_dir: str | os.PathLike) -> ExportResult:
    """Write ``<out_dir>/<session name>.csv`` (and one per extra spectrum stream)."""
    t0 = time.perf_counter()
    out_dir = Path(out_dir)
    result = ExportResult()
    with _reading(session) as s:
        streams = s.streams()
        trials = {t.id: t for t in s.trials()}
        attrs = trial_attributes(s)
        attr_names = sorted({k for a in attrs.values() for k in a})
        # attribute columns must not be mistaken for a standard or a wavelength column
        attr_cols = [
            n if n not in _CSV_COLUMNS and not n[:1].isdigit() else f"attr_{n}" for n in attr_names
        ]
        names = _spectrum_streams(s)
        if not names:
            raise SessionError(s.path, "has no spectra to export.")
        jobs = []
        for name in names:
            wl = (streams.get(name) or {}).get("wavelengths")
            if wl is None:
                if name == SPECTRUM_STREAM:
                    raise SessionError(
                        s.path,
                        f"has no wavelength axis for stream '{name}': "
                        "CSV columns need wavelengths in nm.",
                    )
                result.notes.append(
                    f"stream '{name}' has no wavelength axis: not exported "
                    "to CSV (it is in the HDF5 export)."
                )
                continue
            file = _stem(s) + (".csv" if name == SPECTRUM_STREAM else f"_{name}.csv")
            jobs.append((name, wl, _target_file(out_dir, file)))
        for name, wl, target in jobs:
            table = s.spectra(None, stream=name)
            if len(table) and table.counts.shape[1] != wl.size:
                raise SessionError(
                    s.path,
                    f"stream '{name}' has {table.counts.shape[1]} pixels "
                    f"but {wl.size} wavelengths.",
                )
            labels = s.sample_labels(table)
            with _atomic_file(target) as tmp:
                with open(tmp, "w", newline="", encoding="utf-8") as fh:
                    w = csv.writer(fh, lineterminator="\n")
                    w.writerow([*_CSV_COLUMNS, *attr_cols, *map(_float_text, wl)])
                    for i in range(len(table)):
                        tid = int(table.trial_id[i])
                        t = trials.get(tid)
                        a = attrs.get(tid, {})
                        w.writerow(
                            [
                                tid if tid >= 0 else "",
                                _str(labels[i]),
                                ns_to_seconds(int(table.t_ns[i])),
                                int(table.excluded[i]),
                                _str(t.object_id if t else None),
                                *(_str(a.get(n)) for n in attr_names),
                                *map(repr, table.counts[i].tolist()),
                            ]
                        )
            result.paths.append(target)
    result.seconds = time.perf_counter() - t0
    return result


# -------------------------------------------------------------------------------- lab layout
_SAFE_ID = re.compile(r"^[\w.\-]+$")


def _sample_ids(trials) -> dict[int, str]:
    cand = {}
    for t in trials:
        stem = Path(t.source).stem if t.source else ""
        cand[t.id] = stem if stem and _SAFE_ID.match(stem) else ""
    used = Counter(cand.values())
    taken = set()
    out = {}
    for t in trials:
        c = cand[t.id]
        sid = c if c and used[c] == 1 else str(t.id)
        while sid in taken:
            sid = f"{sid}_{t.id}"
        taken.add(sid)
        out[t.id] = sid
    return out


def export_labcsv(session: Session | str | os.PathLike, out_dir: str | os.PathLike) -> ExportResult:
    """Write the original lab's layout into ``out_dir`` (which must be empty or new)."""
    import cv2

    t0 = time.perf_counter()
    out_dir = Path(out_dir)
    result = ExportResult()
    if out_dir.exists() and (not out_dir.is_dir() or any(out_dir.iterdir())):
        raise SessionError(
            out_dir, "is not an empty folder: the lab layout is written into a new or empty folder."
        )
    with _reading(session) as s:
        wl = s.wavelengths(SPECTRUM_STREAM)
        n_spectra = s.counts().get(SPECTRUM_STREAM, 0)
        if n_spectra and wl is None:
            raise SessionError(
                s.path,
                "has no wavelength axis for its spectra: the lab "
                "layout's spectral files need wavelengths in nm.",
            )
        trials = s.trials()
        ids = _sample_ids(trials)
        tmp = out_dir.with_name(f".{out_dir.name}.{os.getpid()}.partial")
        shutil.rmtree(tmp, ignore_errors=True)
        try:
            for folder in LAB_FOLDERS:
                (tmp / folder).mkdir(parents=True)
            n_ranges = 0
            for t in trials:
                sid = ids[t.id]
                table = s.spectra(t.id, stream=SPECTRUM_STREAM)
                if len(table):
                    rows = s.conn.execute(
                        "SELECT device_seq FROM spectra WHERE stream=? AND trial_id=? ORDER BY id",
                        (SPECTRUM_STREAM, t.id),
                    ).fetchall()
                    index = [r[0] if r[0] is not None else k for k, r in enumerate(rows)]
                    _write_rows(
                        tmp / "spectral" / f"{sid}.csv",
                        ["", "time", *map(_float_text, wl)],
                        (
                            [
                                index[k],
                                ns_to_seconds(int(table.t_ns[k])),
                                *map(repr, table.counts[k].tolist()),
                            ]
                            for k in range(len(table))
                        ),
                    )
                g = s.gripper_states(t.id)
                if g["t_ns"].size:
                    _write_rows(
                        tmp / "finger_pos" / f"{sid}.csv",
                        ["time", "pos", "force"],
                        (
                            [ns_to_seconds(int(tt)), repr(float(p)), repr(float(fo))]
                            for tt, p, fo in zip(
                                g["t_ns"].tolist(), g["position_mm"].tolist(), g["force_n"].tolist()
                            )
                        ),
                    )
                torque = [
                    (tt, _torque(s, m))
                    for tt, kind, _st, m in s.events(t.id)
                    if kind == TORQUE_EVENT
                ]
                if torque:
                    _write_rows(
                        tmp / "torque" / f"{sid}.csv",
                        ["time", "x", "y", "z"],
                        (
                            [
                                ns_to_seconds(tt),
                                repr(float(v["x"])),
                                repr(float(v["y"])),
                                repr(float(v["z"])),
                            ]
                            for tt, v in torque
                        ),
                    )
                for folder, stream in (("img_close", "endoscope"), ("img_full", "scene")):
                    frames = s.frame_index(t.id, stream)
                    if frames:
                        rgb = s.frame_image(frames[0][0])
                        ok, png = cv2.imencode(".png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
                        if not ok:
                            raise SessionError(
                                s.path, f"frame {frames[0][0]} could not be encoded as PNG."
                            )
                        (tmp / folder / f"{sid}.png").write_bytes(png.tobytes())
                n_ranges += len(s.range_labels(t.id))
            _write_rows(
                tmp / "labels.csv",
                ["id", "label", "object_id", "rotation_deg"],
                (
                    [
                        ids[t.id],
                        _str(t.label),
                        _str(t.object_id),
                        "" if t.rotation_deg is None else repr(float(t.rotation_deg)),
                    ]
                    for t in trials
                ),
            )
            n_ex = len(s.exclusions())
            if n_ranges or n_ex:
                result.notes.append(
                    f"left out {n_ranges} sample-range label(s) and {n_ex} "
                    "exclusion event(s): the lab layout has no place for them."
                )
            if out_dir.exists():
                out_dir.rmdir()
            out_dir.parent.mkdir(parents=True, exist_ok=True)
            os.replace(tmp, out_dir)
        except OSError as err:
            raise SessionError(out_dir, f"could not be written ({err.strerror or err}).") from None
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
        result.paths.append(out_dir)
    result.seconds = time.perf_counter() - t0
    return result


def _torque(s: Session, message: str) -> dict:
    """One torque event's ``{"x", "y", "z"}``; damage is a SessionError naming the file."""
    try:
        v = json.loads(message)
        return {k: float(v[k]) for k in ("x", "y", "z")}
    except (ValueError, TypeError, KeyError, RecursionError):
        raise SessionError(s.path, f"a torque event is damaged ({message[:40]!r}).") from None


def _write_rows(path: Path, header: list, rows) -> None:
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(header)
        w.writerows(rows)


#: ``--format`` name -> exporter.
FORMATS: dict[str, Callable[..., ExportResult]] = {
    "hdf5": export_hdf5,
    "csv": export_csv,
    "labcsv": export_labcsv,
}


def export_session(path: str | os.PathLike, fmt: str, out_dir: str | os.PathLike) -> ExportResult:
    """Export the session file ``path`` as ``fmt`` (a key of :data:`FORMATS`) into ``out_dir``."""
    if fmt not in FORMATS:
        raise ValueError(f"unknown export format {fmt!r}; choose from {', '.join(FORMATS)}")
    return FORMATS[fmt](path, out_dir)
