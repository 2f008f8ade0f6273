"""The original lab's recording layout into a new session (see the package docstring)."""

from __future__ import annotations

import json
import math
import os
import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from spectrogui.core.session.csv_dialect import unescape_text
from spectrogui.core.session.errors import SessionError
from spectrogui.core.session.importers.common import (
    _INT_TEXT,
    _NUMERIC_HEADER,
    _PNG_MAGIC,
    IMPORT_AUTHOR,
    JPEG_QUALITY,
    LAB_FOLDERS,
    SPECTRUM_STREAM,
    TORQUE_EVENT,
    ImportResult,
    _check_src_dir,
    _describe,
    _float_block,
    _import_meta,
    _natural_key,
    _new_session,
    _read_csv,
    _read_text,
    _short,
    _sorted_axis,
    _times_ns,
    _wavelength_columns,
)


# ------------------------------------------------------------------------------ lab layout
@dataclass
class _LabSample:
    sid: str
    spectra_t: list[int] = field(default_factory=list)
    index: list[int] | None = None
    counts: np.ndarray | None = None
    finger: tuple[list[int], np.ndarray, np.ndarray] | None = None
    torque: tuple[list[int], np.ndarray] | None = None
    images: dict[str, tuple[bytes, int, int]] = field(default_factory=dict)
    source: str = ""


def _find_columns(path: Path, names: Sequence[str], wanted: Sequence[str]) -> list[int]:
    lower = [n.lower() for n in names]
    out = []
    for w in wanted:
        hits = [i for i, n in enumerate(lower) if n == w]
        if not hits:
            raise SessionError(
                path,
                f"has no {w!r} column (expected {','.join(wanted)}); its "
                f"columns are: {_describe(names)}.",
            )
        if len(hits) > 1:
            raise SessionError(path, f"has {len(hits)} columns named {w!r}.")
        out.append(hits[0])
    return out


def _read_lab_spectral(
    path: Path, rel: str, notes: list[str]
) -> tuple[list[int], list[int] | None, np.ndarray, np.ndarray]:
    """(t_ns, index or None, counts (n, px) float64, wavelengths nm) of a spectral file."""
    names, rows, lines = _read_csv(path, _read_text(path))
    (ti,) = _find_columns(path, names, ("time",))
    wl_names = names[ti + 1 :]
    if not wl_names:
        raise SessionError(
            path,
            "has no wavelength columns after 'time' (the lab layout: "
            "index, time, then one column per wavelength in nm).",
        )
    for j, h in enumerate(wl_names):
        if not _NUMERIC_HEADER.match(h):
            raise SessionError(
                path,
                f"column {ti + 2 + j} header {h!r} is not a wavelength "
                "(after 'time' every header must be a number in nm).",
            )
    idx, wl, _ = _wavelength_columns(path, names, set(range(ti + 1)))
    t_ns = _times_ns(path, rows, lines, ti, names[ti])
    block = _float_block(path, rows, lines, idx, [names[i] for i in idx])
    wl, block, _ = _sorted_axis(wl, block, notes, rel)
    index = None
    if ti > 0 and rows and all(_INT_TEXT.match(r[0]) for r in rows):
        index = [int(r[0]) for r in rows]
    return t_ns, index, block, wl


def _read_lab_table(path: Path, wanted: Sequence[str]) -> tuple[list[int], np.ndarray]:
    """(t_ns, float64 (n, len(wanted)-1)) of a finger_pos/torque file (columns by name)."""
    names, rows, lines = _read_csv(path, _read_text(path))
    cols = _find_columns(path, names, wanted)
    t_ns = _times_ns(path, rows, lines, cols[0], names[cols[0]])
    values = _float_block(path, rows, lines, cols[1:], [names[i] for i in cols[1:]])
    return t_ns, values


def _read_png(path: Path) -> tuple[bytes, int, int]:
    """(JPEG bytes, width, height) of a PNG file re-encoded at :data:`JPEG_QUALITY`."""
    import cv2

    try:
        data = path.read_bytes()
    except OSError as err:
        raise SessionError(path, f"cannot be read ({err.strerror or err}).") from None
    if not data.startswith(_PNG_MAGIC):
        raise SessionError(path, "is not a PNG image." if data else "is empty: not a PNG image.")
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    if img is None or img.size == 0:
        raise SessionError(path, "is a damaged PNG image (it cannot be decoded).")
    ok, jpeg = cv2.imencode(
        ".jpg",
        img,
        [
            cv2.IMWRITE_JPEG_QUALITY,
            JPEG_QUALITY,
            cv2.IMWRITE_JPEG_SAMPLING_FACTOR,
            cv2.IMWRITE_JPEG_SAMPLING_FACTOR_444,
        ],
    )
    if not ok:
        raise SessionError(path, "could not be re-encoded as JPEG.")
    return jpeg.tobytes(), int(img.shape[1]), int(img.shape[0])


def _read_lab_labels(path: Path) -> dict[str, dict[str, Any]]:
    """``{sample id: {"label", "object_id", "rotation_deg"}}`` from a labels.csv."""
    names, rows, lines = _read_csv(path, _read_text(path))
    id_col, label_col = _find_columns(path, names, ("id", "label"))
    lower = [n.lower() for n in names]
    oc = lower.index("object_id") if "object_id" in lower else None
    rc = lower.index("rotation_deg") if "rotation_deg" in lower else None
    out: dict[str, dict[str, Any]] = {}
    for r, line in zip(rows, lines):
        sid = r[id_col].strip()
        if not sid:
            raise SessionError(path, f"line {line}: the id is empty.")
        if sid in out:
            raise SessionError(path, f"line {line}: id {sid!r} is listed twice.")
        rot = None
        if rc is not None and r[rc].strip():
            try:
                rot = float(r[rc])
            except ValueError:
                rot = math.nan
            if not math.isfinite(rot):
                raise SessionError(
                    path,
                    f"line {line}, column 'rotation_deg': "
                    f"{_short(r[rc])} is not a finite number of degrees.",
                )
        out[sid] = {
            "label": unescape_text(r[label_col].strip()) or None,
            "object_id": (unescape_text(r[oc].strip()) or None) if oc is not None else None,
            "rotation_deg": rot,
        }
    return out


def import_labcsv(
    src: str | os.PathLike, out: str | os.PathLike, *, label: str | None = None
) -> ImportResult:
    """Import a folder in the original lab's recording layout into a new session ``out``.

    ``label`` labels every trial (else ``labels.csv`` in ``src``, else none). See the module
    docstring for what each file becomes.
    """
    t0 = time.perf_counter()
    src = Path(src)
    _check_src_dir(src, "the lab's recordings (spectral/, finger_pos/, ...)")
    present = [f for f in LAB_FOLDERS if (src / f).is_dir()]
    notes: list[str] = []
    not_folders = [f for f in LAB_FOLDERS if (src / f).exists() and not (src / f).is_dir()]
    if "spectral" in not_folders:
        raise SessionError(
            src / "spectral",
            "is a file, but the lab layout's spectral/ is a folder of one CSV per sample: "
            "without it the trials would have no spectra.",
        )
    for f in not_folders:
        notes.append(f"{f} is a file, not the folder {f}/ of the lab layout: ignored.")
    if not present:
        raise SessionError(
            src,
            "is not the lab's recording layout (no spectral/, "
            "finger_pos/, torque/, img_close/ or img_full/ folder).",
        )
    files: dict[str, dict[str, Path]] = {}
    for folder in present:
        suffix = LAB_FOLDERS[folder]
        found, skipped = {}, 0
        for p in sorted((src / folder).iterdir()):
            if p.name.startswith(".") or not p.is_file():
                continue
            if p.suffix.lower() != suffix:
                skipped += 1
                continue
            found[p.stem] = p
        if skipped:
            notes.append(f"{folder}/: ignored {skipped} file(s) not ending in {suffix}.")
        files[folder] = found
    ids = sorted({sid for found in files.values() for sid in found}, key=_natural_key)
    if not ids:
        raise SessionError(
            src,
            "holds no recordings (its spectral/, finger_pos/, torque/, "
            "img_close/ and img_full/ folders are empty).",
        )
    labels: dict[str, dict[str, Any]] = {}
    labels_path = src / "labels.csv"
    if label is not None:
        if labels_path.is_file():
            notes.append("labels.csv ignored: --label labels every trial.")
    elif labels_path.is_file():
        labels = _read_lab_labels(labels_path)
        unknown = sorted(set(labels) - set(ids), key=_natural_key)
        if unknown:
            notes.append(
                f"labels.csv names {len(unknown)} id(s) with no recording: {_describe(unknown, 8)}."
            )

    samples: list[_LabSample] = []
    axis: np.ndarray | None = None
    axis_file = ""
    for sid in ids:
        smp = _LabSample(sid)
        for folder in LAB_FOLDERS:
            if sid in files.get(folder, {}):
                smp.source = f"{folder}/{files[folder][sid].name}"
                break
        if sid in files.get("spectral", {}):
            path = files["spectral"][sid]
            rel = f"spectral/{path.name}"
            t_ns, index, block, wl = _read_lab_spectral(path, rel, notes)
            if axis is None:
                axis, axis_file = wl, rel
            elif wl.shape != axis.shape or not np.array_equal(wl, axis):
                raise SessionError(
                    path,
                    f"has other wavelengths than {axis_file} "
                    f"({wl.size} columns, {wl[0]:g}-{wl[-1]:g} nm, vs "
                    f"{axis.size}, {axis[0]:g}-{axis[-1]:g} nm): a session "
                    "holds one wavelength axis per spectrometer.",
                )
            smp.spectra_t, smp.index, smp.counts = t_ns, index, block
        if sid in files.get("finger_pos", {}):
            t_ns, v = _read_lab_table(files["finger_pos"][sid], ("time", "pos", "force"))
            smp.finger = (t_ns, v[:, 0], v[:, 1])
        if sid in files.get("torque", {}):
            smp.torque = _read_lab_table(files["torque"][sid], ("time", "x", "y", "z"))
        for folder, stream in (("img_close", "endoscope"), ("img_full", "scene")):
            if sid in files.get(folder, {}):
                smp.images[stream] = _read_png(files[folder][sid])
        samples.append(smp)

    all_t = [
        t
        for smp in samples
        for t in (
            smp.spectra_t
            + (smp.finger[0] if smp.finger else [])
            + (smp.torque[0] if smp.torque else [])
        )
    ]
    unix = bool(all_t) and all(1e18 <= t <= 4e18 for t in all_t)
    meta = _import_meta("labcsv", src, label=label, labels_file="labels.csv" if labels else None)
    if unix:
        meta.update({"monotonic_origin_ns": 0, "wall_origin": 0.0})
    counts = Counter()
    n_events = 0
    with _new_session(out, meta) as s:
        if axis is not None:
            s.register_stream(
                SPECTRUM_STREAM, "spectrum", identity={"source": "lab csv layout"}, wavelengths=axis
            )
        if any(smp.finger for smp in samples):
            s.register_stream("gripper", "gripper", identity={"source": "lab csv finger_pos"})
        for stream in ("endoscope", "scene"):
            if any(stream in smp.images for smp in samples):
                s.register_stream(stream, "frame", identity={"source": "lab csv png"})
        now = time.time()
        spectra_rows, frame_rows, gripper_rows = [], [], []
        for smp in samples:
            times = (
                smp.spectra_t
                + (smp.finger[0] if smp.finger else [])
                + (smp.torque[0] if smp.torque else [])
            )
            start, stop = (min(times), max(times)) if times else (0, 0)
            lab = labels.get(smp.sid, {})
            tid = s.begin_trial(
                t_ns=start,
                label=label if label is not None else lab.get("label"),
                object_id=lab.get("object_id"),
                rotation_deg=lab.get("rotation_deg"),
                source=smp.source,
                author=IMPORT_AUTHOR,
                started_at=start / 1e9 if unix and times else now,
            )
            for stream in ("scene", "endoscope"):
                if stream in smp.images:
                    jpeg, w, h = smp.images[stream]
                    frame_rows.append((stream, tid, counts[stream], start, None, w, h, jpeg))
                    counts[stream] += 1
            if smp.counts is not None:
                for k, t in enumerate(smp.spectra_t):
                    dev = smp.index[k] if smp.index is not None else None
                    spectra_rows.append(
                        (
                            SPECTRUM_STREAM,
                            tid,
                            counts[SPECTRUM_STREAM],
                            t,
                            dev,
                            None,
                            0.0,
                            1,
                            None,
                            smp.counts[k],
                        )
                    )
                    counts[SPECTRUM_STREAM] += 1
            if smp.finger:
                for t, pos, force in zip(
                    smp.finger[0], smp.finger[1].tolist(), smp.finger[2].tolist()
                ):
                    gripper_rows.append(
                        (tid, counts["gripper"], t, pos, pos, force, 0.0, 0, 1, 0, 0)
                    )
                    counts["gripper"] += 1
            if smp.torque:
                for t, (x, y, z) in zip(smp.torque[0], smp.torque[1].tolist()):
                    s.add_event(
                        TORQUE_EVENT,
                        json.dumps({"x": x, "y": y, "z": z}),
                        t_ns=t,
                        stream="torque",
                        trial_id=tid,
                    )
                    n_events += 1
            s.end_trial(tid, t_ns=stop, status="completed")
        s.insert_spectra(spectra_rows)
        s.insert_frames(frame_rows)
        s.insert_gripper_states(gripper_rows)
        s.set_meta("import", {**meta["import"], "notes": notes})
    return ImportResult(
        Path(out), len(samples), dict(counts), n_events, notes, time.perf_counter() - t0
    )
