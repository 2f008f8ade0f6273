"""The Parquet export (for pandas, Polars, DuckDB, Dask and Spark): :func:`export_parquet`
writes sessions into ONE hive-partitioned Parquet dataset, the folder ``out_dir``::

    out_dir/_common_metadata                  the schema and its metadata (Dask, Spark)
    out_dir/session=<name>/part-0.parquet     one file per session, row groups of 4,096

``session`` (the session file's name without ``.sgsession``, made unique) is the partition
column: every reader that understands hive partitioning (``pyarrow.dataset``,
``pandas.read_parquet``, ``polars.scan_parquet(..., hive_partitioning=True)``, DuckDB's
``read_parquet('DIR/**/*.parquet', hive_partitioning=true)``, Dask, Spark) gives it as a
column. One row per spectrum of stream ``spectrometer``, in recording order:

====================  ==============================  ====================================
column                type                            meaning
====================  ==============================  ====================================
``reflectance``       fixed_size_list<float32>[n_wl]  reflectance, calibration applied
``label``             string (null: unlabelled)       class key (``"kiwi/real"``), current
``label_name``        string (null: unlabelled)       display name (``"Kiwi (real)"``)
``trial_id``          int64 (null: outside trials)    trial in the session file
``object_id``         string (null: not named)        the physical object of the trial
``phase``             string (null: none)             grasp phase it was recorded in
``spectrum_id``       int64                           row id in the session file
``t_ns``              int64                           monotonic clock, ns
``time``              timestamp[us, UTC] (nullable)   wall time of the spectrum
``integration_ms``    float64                         integration time (0 = unknown)
``scans``             int64                           scans averaged into the spectrum
``calibration_id``    int64 (null: none applied)      the session's calibration used
``excluded``          bool                            left out by an exclusion annotation
====================  ==============================  ====================================

Spectra are ONE fixed-size list column, not one column per wavelength: 2,048 columns make
the Parquet footer and every reader's schema handling slow (per-column metadata and
statistics for each row group) and some tools cap the column count; a fixed-size list is one
contiguous float buffer that reads into a ``(n, n_wl)`` NumPy array without copying
(``col.combine_chunks().values.to_numpy().reshape(-1, n_wl)``), and Polars/DuckDB see it as
an array column. float32 keeps 7 significant digits, far finer than the detector's noise,
and halves the size (2,048 wavelengths: 8 KiB a spectrum).

The calibration is APPLIED: ``reflectance = (counts - dark) / (white - dark)`` with the
trial's own stored calibration (the latest one when the trial names none), the same values
``spectrogui train SESSION`` uses; masked pixels are NaN. A session without calibration is
exported as it is when its values already are reflectance (imported reflectance); raw
counts without references are refused (export them with ``--format hdf5``). The references
themselves travel in each file's schema metadata, so raw counts can be recovered
(``counts = R * (white - dark) + dark``).

Schema metadata (UTF-8 JSON values): ``spectrogui.format`` (:data:`PARQUET_FORMAT`),
``spectrogui.format_version``, ``spectrogui.wavelengths_nm`` (the n_wl wavelengths, nm,
increasing), ``spectrogui.reflectance`` (how it was computed); per file also
``spectrogui.session`` (source file, app version, session metadata) and
``spectrogui.calibrations`` (``{id: {"dark": [...], "white": [...],
"integration_time_ms": ...}}``).

Every data page carries its CRC-32 checksum (Parquet's page checksum), so damaged bytes
inside a file are found by readers that verify them (``spectrogui train DIR`` does;
``pyarrow.parquet.ParquetFile(..., page_checksum_verification=True)``) instead of being read
as other values.

Atomic like the other exporters: everything is written into ``.<name>.<pid>.partial``
beside ``out_dir`` and renamed to ``out_dir`` at the end, so a failed or killed export
leaves no half dataset (and ``spectrogui`` removes such leftovers of dead processes). An
existing non-empty ``out_dir`` is never overwritten. All sessions must share one
wavelength grid.
"""

from __future__ import annotations

import json
import os
import shutil
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any
from urllib.parse import quote

import numpy as np

from spectrogui.core.session.errors import SessionError
from spectrogui.core.session.exporters.common import (
    SPECTRUM_STREAM,
    ExportResult,
    read_snapshot,
    session_stem,
)
from spectrogui.core.session.store import Session

__all__ = [
    "export_parquet",
    "spectra_schema",
    "spectra_table",
    "write_partition",
    "finish_dataset",
    "PARQUET_FORMAT",
    "PARQUET_FORMAT_VERSION",
    "ROW_GROUP_ROWS",
    "META_WAVELENGTHS",
]

#: ``spectrogui.format`` of an exported dataset, and its layout version.
PARQUET_FORMAT = "spectrogui-spectra"
PARQUET_FORMAT_VERSION = 1
#: Rows per Parquet row group: 4,096 spectra of 2,048 float32 = 32 MiB, what a streaming
#: reader holds at once.
ROW_GROUP_ROWS = 4096
#: Schema metadata key of the wavelength axis (JSON list, nm).
META_WAVELENGTHS = "spectrogui.wavelengths_nm"
#: Values above this are raw counts, not reflectance (as in core.model.dataset).
_REFLECTANCE_MAX = 20.0
_REFLECTANCE_NOTE = (
    "reflectance = (counts - dark) / (white - dark), float32, with the trial's stored "
    "calibration (calibration_id; references in spectrogui.calibrations); NaN = masked pixel"
)


def spectra_schema(wavelengths: np.ndarray, extra: dict[str, Any] | None = None):
    """The ``pyarrow.Schema`` of the dataset (columns in the module docstring) with its
    metadata; ``extra`` adds metadata entries (values are stored as JSON)."""
    import pyarrow as pa

    wl = np.asarray(wavelengths, dtype=np.float64)
    meta = {
        "spectrogui.format": PARQUET_FORMAT,
        "spectrogui.format_version": PARQUET_FORMAT_VERSION,
        META_WAVELENGTHS: wl.tolist(),
        "spectrogui.reflectance": _REFLECTANCE_NOTE,
        **(extra or {}),
    }
    fields = [
        pa.field("reflectance", pa.list_(pa.float32(), int(wl.size)), nullable=False),
        pa.field("label", pa.string()),
        pa.field("label_name", pa.string()),
        pa.field("trial_id", pa.int64()),
        pa.field("object_id", pa.string()),
        pa.field("phase", pa.string()),
        pa.field("spectrum_id", pa.int64(), nullable=False),
        pa.field("t_ns", pa.int64(), nullable=False),
        pa.field("time", pa.timestamp("us", tz="UTC")),
        pa.field("integration_ms", pa.float64()),
        pa.field("scans", pa.int64()),
        pa.field("calibration_id", pa.int64()),
        pa.field("excluded", pa.bool_(), nullable=False),
    ]
    return pa.schema(fields, metadata={k: json.dumps(v) for k, v in meta.items()})


def spectra_table(schema, reflectance: np.ndarray, columns: dict[str, Any]):
    """A ``pyarrow.Table`` of ``schema`` from reflectance (n, n_wl) and the other columns
    (name -> sequence of n values, None = null; missing columns are all null, ``excluded``
    all False, ``spectrum_id`` 0..n-1, ``t_ns`` 0)."""
    import pyarrow as pa

    R = np.ascontiguousarray(reflectance, dtype=np.float32)
    n, n_wl = R.shape
    arrays = []
    for f in schema:
        if f.name == "reflectance":
            arrays.append(pa.FixedSizeListArray.from_arrays(pa.array(R.reshape(-1)), n_wl))
            continue
        v = columns.get(f.name)
        if v is None:
            v = {
                "excluded": np.zeros(n, dtype=bool),
                "spectrum_id": np.arange(n),
                "t_ns": np.zeros(n, np.int64),
            }.get(f.name, pa.nulls(n, f.type))
        arrays.append(pa.array(v, type=f.type) if not isinstance(v, pa.Array) else v)
    return pa.Table.from_arrays(arrays, schema=schema)


def partition_dir(root: Path, session: str) -> Path:
    """``root/session=<session>`` (the name URI-escaped, as hive partitioning reads it)."""
    return Path(root) / f"session={quote(session, safe='')}"


def write_partition(root: Path, session: str, tables, *, part: int = 0) -> Path:
    """Write ``tables`` (an iterable of ``pyarrow.Table`` of one schema) as
    ``root/session=<session>/part-<part>.parquet`` in row groups of :data:`ROW_GROUP_ROWS`,
    table by table (never all in memory), every page with its CRC-32 (so readers that check
    them, as ``spectrogui train DIR`` does, notice damaged bytes); returns the file."""
    import pyarrow.parquet as pq

    d = partition_dir(root, session)
    d.mkdir(parents=True, exist_ok=True)
    path = d / f"part-{part}.parquet"
    writer = None
    try:
        for t in tables:
            if writer is None:
                writer = pq.ParquetWriter(path, t.schema, write_page_checksum=True)
            writer.write_table(t, row_group_size=ROW_GROUP_ROWS)
    finally:
        if writer is not None:
            writer.close()
    return path


def finish_dataset(tmp: Path, target: Path, schema) -> None:
    """Write ``_common_metadata`` into the temporary folder ``tmp`` and rename it to
    ``target`` (SessionError if that fails; ``tmp`` is then removed)."""
    import pyarrow.parquet as pq

    try:
        pq.write_metadata(schema, tmp / "_common_metadata")
        if target.is_dir():
            target.rmdir()  # empty (checked before): rename needs it gone
        os.replace(tmp, target)
    except OSError as err:
        shutil.rmtree(tmp, ignore_errors=True)
        raise SessionError(target, f"could not be written ({err.strerror or err}).") from None


def new_target_dir(out_dir: Path) -> Path:
    """``out_dir`` checked for the dataset: absent or an empty folder (SessionError else);
    returns the temporary folder to write into beside it."""
    if out_dir.exists() and (not out_dir.is_dir() or any(out_dir.iterdir())):
        raise SessionError(out_dir, "already exists: remove it or export to another folder.")
    try:
        out_dir.parent.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise SessionError(out_dir, f"cannot be created ({err.strerror or err}).") from None
    tmp = out_dir.parent / f".{out_dir.name}.{os.getpid()}.partial"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    return tmp


def _session_columns(s: Session) -> tuple[np.ndarray, np.ndarray, dict[str, Any], dict]:
    """``(wavelengths, reflectance (n, n_wl), columns, calibrations)`` of session ``s``."""
    from spectrogui.core.spectra.calibration import Calibration
    from spectrogui.core.spectra.spectrum import SpectrumError
    from spectrogui.core.taxonomy.classes import default_taxonomy

    wl = s.wavelengths(SPECTRUM_STREAM)
    table = s.spectra(None, stream=SPECTRUM_STREAM)
    if len(table) == 0:
        raise SessionError(s.path, "holds no spectra to export.")
    if wl is None or wl.shape[0] != table.counts.shape[1]:
        raise SessionError(
            s.path, f"has no wavelength axis of {table.counts.shape[1]} values for its spectra."
        )
    labels = s.sample_labels(table)
    trials = {t.id: t for t in s.trials()}
    cal_of_trial = dict(s.conn.execute("SELECT id, calibration_id FROM trials").fetchall())
    latest = s.conn.execute("SELECT max(id) FROM calibrations").fetchone()[0]
    cals: dict[int, Any] = {}
    R = np.empty(table.counts.shape, dtype=np.float32)
    cal_ids: list[int | None] = [None] * len(table)
    for tid in np.unique(table.trial_id):
        sel = table.trial_id == tid
        cid = cal_of_trial.get(int(tid)) or latest
        block = table.counts[sel]
        if cid is None:
            if np.nanmax(np.abs(block)) > _REFLECTANCE_MAX:
                raise SessionError(
                    s.path,
                    "holds raw counts but no calibration (dark and white references), so it "
                    "has no reflectance for Parquet: export it with --format hdf5.",
                )
            R[sel] = block
            continue
        if cid not in cals:
            d = s.calibration(cid)
            try:
                cals[cid] = Calibration.from_dict(d)
            except (SpectrumError, TypeError, KeyError) as err:
                raise SessionError(s.path, f"its calibration {cid} is unusable ({err}).") from None
        cal = cals[cid]
        if cal.n_pixels != block.shape[1]:
            raise SessionError(
                s.path,
                f"its calibration has {cal.n_pixels} pixels but the spectra {block.shape[1]}.",
            )
        it = table.integration_ms[sel]
        known = it[it > 0]
        if known.size and not np.allclose(known, cal.integration_time_ms, rtol=1e-6):
            raise SessionError(
                s.path,
                f"trial {int(tid)} was recorded at {float(known[0]):g} ms but its calibration "
                f"at {cal.integration_time_ms:g} ms, so it has no reflectance.",
            )
        R[sel] = cal.reflectance(block)
        for i in np.flatnonzero(sel):
            cal_ids[i] = int(cid)
    tax = default_taxonomy()
    meta = s.meta
    times = None
    if "wall_origin" in meta and "monotonic_origin_ns" in meta:
        wall_ns = float(meta["wall_origin"]) * 1e9 + (table.t_ns - int(meta["monotonic_origin_ns"]))
        times = (wall_ns // 1000).astype("int64").astype("datetime64[us]")
    trial_ids = [None if t < 0 else int(t) for t in table.trial_id.tolist()]
    labs = [lab or None for lab in labels]
    columns = {
        "label": labs,
        "label_name": [None if lab is None else tax.display_name(lab) for lab in labs],
        "trial_id": trial_ids,
        "object_id": [None if t is None else trials[t].object_id or None for t in trial_ids],
        "phase": [p or None for p in table.phase],
        "spectrum_id": table.ids,
        "t_ns": table.t_ns,
        "time": times,
        "integration_ms": table.integration_ms,
        "scans": table.scans,
        "calibration_id": cal_ids,
        "excluded": table.excluded.astype(bool),
    }
    cal_meta = {
        str(cid): {
            "dark": c.dark.counts.tolist(),
            "white": c.white.counts.tolist(),
            "integration_time_ms": c.integration_time_ms,
        }
        for cid, c in cals.items()
    }
    return np.asarray(wl, dtype=np.float64), R, columns, cal_meta


def export_parquet(
    sessions: Sequence[Session | str | os.PathLike] | Session | str | os.PathLike,
    out_dir: str | os.PathLike,
) -> ExportResult:
    """Write the sessions as one Parquet dataset, the folder ``out_dir`` (layout in the
    module docstring); one session is read into memory at a time."""
    t0 = time.perf_counter()
    if isinstance(sessions, (str, os.PathLike, Session)):
        sessions = [sessions]
    if not sessions:
        raise ValueError("no sessions to export.")
    out_dir = Path(out_dir)
    result = ExportResult()
    tmp = new_target_dir(out_dir)
    ok = False
    try:
        grid = None
        schema = None
        names: set[str] = set()
        n_rows = 0
        for src in sessions:
            with read_snapshot(src) as s:
                wl, R, columns, cal_meta = _session_columns(s)
                if grid is None:
                    grid = wl
                elif wl.shape != grid.shape or not np.allclose(wl, grid, rtol=0, atol=1e-9):
                    raise SessionError(
                        s.path,
                        f"has another wavelength grid ({wl.size} values, {wl[0]:.1f}-"
                        f"{wl[-1]:.1f} nm) than the first session ({grid.size}, "
                        f"{grid[0]:.1f}-{grid[-1]:.1f} nm): export them to separate folders.",
                    )
                name = session_stem(s)
                k = 2
                while name in names:
                    name = f"{session_stem(s)}-{k}"
                    k += 1
                names.add(name)
                meta = s.meta
                info = {
                    "source_file": str(s.path),
                    "partition": name,
                    "app_version": meta.get("app_version"),
                    "metadata": meta,
                }
                schema = spectra_schema(grid)
                file_schema = spectra_schema(
                    grid, {"spectrogui.session": info, "spectrogui.calibrations": cal_meta}
                )
                try:
                    write_partition(tmp, name, _chunks(file_schema, R, columns, ROW_GROUP_ROWS * 4))
                except OSError as err:
                    raise SessionError(
                        out_dir, f"could not be written ({err.strerror or err})."
                    ) from None
                n_rows += R.shape[0]
        finish_dataset(tmp, out_dir, schema)
        ok = True
    finally:
        if not ok:
            shutil.rmtree(tmp, ignore_errors=True)
    result.paths.append(out_dir)
    result.notes.append(
        f"{n_rows} spectra of {len(names)} session(s), reflectance on {grid.size} wavelengths."
    )
    result.seconds = time.perf_counter() - t0
    return result


def _chunks(schema, R: np.ndarray, columns: dict[str, Any], rows: int):
    """Tables of at most ``rows`` rows of ``R`` and ``columns`` (bounded conversion memory)."""
    for a in range(0, R.shape[0], rows):
        b = min(a + rows, R.shape[0])
        part = {k: (None if v is None else v[a:b]) for k, v in columns.items()}
        yield spectra_table(schema, R[a:b], part)
