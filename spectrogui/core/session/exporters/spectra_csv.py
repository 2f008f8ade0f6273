"""The spectra CSV export: :func:`export_csv` writes ``<out_dir>/<session name>.csv``.

One spectrum per row of stream ``spectrometer``: ``trial, label, t_s, excluded,
object_id``, any imported trial attributes, then one column per wavelength (header: the
wavelength in nm, written so it reads back exactly). ``t_s`` is exact decimal seconds of
``t_ns``. ``spectrogui import csv FILE --label-column label --group-column trial`` reads
it back to the same spectra, times and labels. Other spectrum streams with a wavelength
axis go to ``<name>_<stream>.csv``; streams without one are left out (with a note).
"""

from __future__ import annotations

import csv
import os
import time
from pathlib import Path

from spectrogui.core.session.errors import SessionError
from spectrogui.core.session.exporters.common import (
    SPECTRUM_STREAM,
    ExportResult,
    atomic_file,
    csv_text_cell,
    float_text,
    new_target_file,
    read_snapshot,
    session_stem,
    spectrum_streams,
)
from spectrogui.core.session.importers import ns_to_seconds, trial_attributes
from spectrogui.core.session.store import Session

__all__ = ["export_csv"]

_CSV_COLUMNS = ("trial", "label", "t_s", "excluded", "object_id")


def export_csv(session: Session | str | os.PathLike, out_dir: str | os.PathLike) -> ExportResult:
    """Write ``<out_dir>/<session name>.csv`` (and one per extra spectrum stream)."""
    t0 = time.perf_counter()
    out_dir = Path(out_dir)
    result = ExportResult()
    with read_snapshot(session) as s:
        streams = s.streams()
        trials = {t.id: t for t in s.trials()}
        attrs = trial_attributes(s)
        attr_names = sorted({k for a in attrs.values() for k in a})
        # attribute columns must not be mistaken for a standard or a wavelength column
        attr_cols = [
            n if n not in _CSV_COLUMNS and not n[:1].isdigit() else f"attr_{n}" for n in attr_names
        ]
        names = spectrum_streams(s)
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
            file = session_stem(s) + (".csv" if name == SPECTRUM_STREAM else f"_{name}.csv")
            jobs.append((name, wl, new_target_file(out_dir, file)))
        for name, wl, target in jobs:
            table = s.spectra(None, stream=name)
            if len(table) and table.counts.shape[1] != wl.size:
                raise SessionError(
                    s.path,
                    f"stream '{name}' has {table.counts.shape[1]} pixels "
                    f"but {wl.size} wavelengths.",
                )
            labels = s.sample_labels(table)
            with atomic_file(target) as tmp:
                with open(tmp, "w", newline="", encoding="utf-8") as fh:
                    w = csv.writer(fh, lineterminator="\n")
                    w.writerow([*_CSV_COLUMNS, *attr_cols, *map(float_text, wl)])
                    for i in range(len(table)):
                        tid = int(table.trial_id[i])
                        t = trials.get(tid)
                        a = attrs.get(tid, {})
                        w.writerow(
                            [
                                tid if tid >= 0 else "",
                                csv_text_cell(labels[i]),
                                ns_to_seconds(int(table.t_ns[i])),
                                int(table.excluded[i]),
                                csv_text_cell(t.object_id if t else None),
                                *(csv_text_cell(a.get(n)) for n in attr_names),
                                *map(repr, table.counts[i].tolist()),
                            ]
                        )
            result.paths.append(target)
    result.seconds = time.perf_counter() - t0
    return result
