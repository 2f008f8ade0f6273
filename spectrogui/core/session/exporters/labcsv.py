"""The original lab's CSV layout (``reference/hardware.md``): :func:`export_labcsv` writes
into ``out_dir`` itself, which must be empty or new.

The layout :func:`~spectrogui.core.session.importers.import_labcsv` reads: per trial ``spectral/{id}.csv``,
``finger_pos/{id}.csv`` (gripper position and force), ``torque/{id}.csv`` (from torque
events, if any), ``img_close/{id}.png`` and ``img_full/{id}.png`` (the trial's first
endoscope and scene frame, decoded from JPEG), and ``labels.csv`` (``id, label,
object_id, rotation_deg``). The sample id is the stem of the trial's ``source`` (so an
imported dataset keeps its ids), else the trial id. Numbers are written so they read
back exactly. Range labels and exclusions have no place in the layout and are left out
(a note counts them).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import time
from collections import Counter
from pathlib import Path

from spectrogui.core.session.errors import SessionError
from spectrogui.core.session.exporters.common import (
    SPECTRUM_STREAM,
    ExportResult,
    csv_text_cell,
    float_text,
    read_snapshot,
    write_rows,
)
from spectrogui.core.session.importers import LAB_FOLDERS, TORQUE_EVENT, ns_to_seconds
from spectrogui.core.session.store import Session

__all__ = ["export_labcsv"]

_SAFE_ID = re.compile(r"^[\w.\-]+$")


def _torque(s: Session, message: str) -> dict:
    """One torque event's ``{"x", "y", "z"}``; damage is a SessionError naming the file."""
    try:
        v = json.loads(message)
        return {k: float(v[k]) for k in ("x", "y", "z")}
    except (ValueError, TypeError, KeyError, RecursionError):
        raise SessionError(s.path, f"a torque event is damaged ({message[:40]!r}).") from None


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
    with read_snapshot(session) as s:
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
                    write_rows(
                        tmp / "spectral" / f"{sid}.csv",
                        ["", "time", *map(float_text, wl)],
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
                    write_rows(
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
                    write_rows(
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
            write_rows(
                tmp / "labels.csv",
                ["id", "label", "object_id", "rotation_deg"],
                (
                    [
                        ids[t.id],
                        csv_text_cell(t.label),
                        csv_text_cell(t.object_id),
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
