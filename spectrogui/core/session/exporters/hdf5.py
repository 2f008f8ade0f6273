"""The HDF5 export (for MATLAB and h5py users): :func:`export_hdf5` writes
``<out_dir>/<session name>.h5``.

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
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np

from spectrogui.core.session.errors import SessionError
from spectrogui.core.session.exporters.common import (
    SPECTRUM_STREAM,
    ExportResult,
    atomic_file,
    new_target_file,
    read_snapshot,
    session_stem,
    spectrum_streams,
    text_or_empty,
)
from spectrogui.core.session.importers import TRIAL_ATTRIBUTES_KEY, trial_attributes
from spectrogui.core.session.store import Session

__all__ = ["export_hdf5", "HDF5_FORMAT", "HDF5_FORMAT_VERSION"]

#: ``format`` attribute of an exported HDF5 file, and its layout version.
HDF5_FORMAT = "spectrogui-session"
HDF5_FORMAT_VERSION = 1


def export_hdf5(session: Session | str | os.PathLike, out_dir: str | os.PathLike) -> ExportResult:
    """Write ``<out_dir>/<session name>.h5`` (layout in the module docstring)."""
    import h5py

    t0 = time.perf_counter()
    out_dir = Path(out_dir)
    result = ExportResult()
    with read_snapshot(session) as s:
        target = new_target_file(out_dir, session_stem(s) + ".h5")
        with atomic_file(target) as tmp:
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

    arr = np.array([text_or_empty(v) for v in values], dtype=object)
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
    f.attrs["app_version"] = text_or_empty(meta.get("app_version"))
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
    for name in spectrum_streams(s):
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
                    device_serial=text_or_empty(ref.get("device_serial")),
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
