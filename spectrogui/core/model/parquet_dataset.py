"""Training data from a Parquet dataset folder (``spectrogui export --format parquet``),
streamed: memory stays flat however many spectra the folder holds.

:func:`load_parquet_dataset` reads the folder in two streaming passes over its record
batches, file by file in path order:

1. only the small columns (``label``, ``excluded``, ``session``, ``trial_id``,
   ``object_id``): which spectra are usable (labelled, not excluded) and the stratum of
   each, its (class, trial) - a few bytes per spectrum, no spectra;
2. only the ``reflectance`` column, one row group at a time (4,096 spectra, 32 MiB; row
   groups without a chosen spectrum are not read): the chosen spectra are copied into one
   preallocated array, the rest is dropped at once.

Which spectra (a stratified sample, capped by ``max_spectra``, default
:data:`DEFAULT_MAX_SPECTRA`): when the usable spectra are more than the cap, every
(class, trial) stratum keeps ``min(its size, t)`` spectra with one common share ``t``
chosen so the total is the cap (water filling): short trials stay whole, long ones are
thinned, evenly spread over the trial's time (consecutive spectra of a grasp are
near-duplicates, so an even spread loses least). Every trial and class is therefore still
there for the grouped split and CV, and the same folder always gives the same sample. Below
the cap everything is used. Peak memory is about ``max_spectra x n_wl x 8`` bytes (float64
for training: 20,000 x 2,048 = 330 MB) plus one row group, whether the folder holds 100k or
10M spectra.

The spectra are kept on their full wavelength grid (not binned here) so the model's chain
is fitted as for any other data and the saved model classifies live spectra unchanged; the
chain's binning (2,048 pixels -> 256) then runs inside training on the sample.

Every problem - not a folder, an unfinished ``.partial`` export, no Parquet files, a
truncated or corrupt file, not our layout - is one :class:`ParquetDatasetError` (a
:class:`~.dataset.DatasetError`) naming the folder or file.
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Callable
from pathlib import Path

import numpy as np

from spectrogui.core.model.dataset import Dataset, DatasetError, reflectance_notes

__all__ = [
    "DEFAULT_MAX_SPECTRA",
    "ParquetDatasetError",
    "is_parquet_dataset",
    "load_parquet_dataset",
    "stratified_quota",
]

#: Default cap on the spectra read from a Parquet folder for training (see the module
#: docstring): enough for the grid search's subsamples and a stable final fit, small enough
#: for a laptop (about 330 MB at 2,048 wavelengths).
DEFAULT_MAX_SPECTRA = 20_000
_WAVELENGTHS_KEY = b"spectrogui.wavelengths_nm"
_PARTIAL = re.compile(r"^\..+\.\d+\.partial$")
_SMALL_COLUMNS = ("label", "excluded", "trial_id", "object_id")


class ParquetDatasetError(DatasetError):
    """A Parquet dataset folder that cannot be read; ``str(err)`` names it and says why."""


def is_parquet_dataset(path: str | os.PathLike) -> bool:
    """True if ``path`` is a folder holding ``.parquet`` files (at any depth)."""
    p = Path(path)
    return p.is_dir() and next(_parquet_files(p), None) is not None


def _parquet_files(root: Path):
    for f in sorted(root.rglob("*.parquet")):
        rel = f.relative_to(root).parts
        if not any(part.startswith((".", "_")) for part in rel):
            yield f


def stratified_quota(sizes: np.ndarray, cap: int | None) -> np.ndarray:
    """Spectra to keep per stratum (ints, same shape as ``sizes``): all of them when the
    total is at most ``cap`` (or ``cap`` is None), else ``min(size, t)`` with one common
    share ``t`` (and the remainder to the largest strata) so they add up to ``cap``."""
    sizes = np.asarray(sizes, dtype=np.int64)
    total = int(sizes.sum())
    if cap is None or total <= cap:
        return sizes.copy()
    if cap < sizes.size:
        raise ParquetDatasetError(
            f"--max-train-spectra {cap} is fewer than the {sizes.size} trials x classes to "
            "keep: raise it."
        )
    order = np.sort(sizes)
    # smallest share t with sum(min(size, t)) >= cap
    before = np.concatenate([[0], np.cumsum(order)[:-1]])
    left = np.arange(order.size, 0, -1)
    for i in range(order.size):
        if before[i] + order[i] * left[i] >= cap:
            t = (cap - before[i]) // left[i]
            break
    quota = np.minimum(sizes, t)
    rest = cap - int(quota.sum())
    if rest > 0:
        room = np.flatnonzero(sizes > quota)
        room = room[np.argsort(-sizes[room], kind="stable")][:rest]
        quota[room] += 1
    return quota


def load_parquet_dataset(
    path: str | os.PathLike,
    *,
    max_spectra: int | None = DEFAULT_MAX_SPECTRA,
    progress: Callable[[float, str], None] | None = None,
) -> Dataset:
    """The labelled, not excluded spectra of the Parquet dataset folder ``path`` as a
    :class:`Dataset` (X float64 (n, n_wl) reflectance, wavelengths from the schema
    metadata, y the ``label`` column, groups ``"<session>#<trial_id>"``, objects the
    ``object_id`` column where the folder names any), at most ``max_spectra`` of them
    (None = all), chosen as the module docstring says, without ever holding more than one
    row group besides them."""
    import pyarrow as pa

    root = Path(path)
    if not root.exists():
        raise ParquetDatasetError(f"{root}: does not exist.")
    if not root.is_dir():
        raise ParquetDatasetError(f"{root}: is not a folder.")
    if _PARTIAL.match(root.name):
        raise ParquetDatasetError(
            f"{root}: is an unfinished export (a .partial folder left by an interrupted "
            "`spectrogui export`): export the sessions again."
        )
    files = list(_parquet_files(root))
    if not files:
        raise ParquetDatasetError(
            f"{root}: holds no Parquet files (*.parquet): write one with "
            "`spectrogui export SESSION... --format parquet --out DIR`."
        )
    try:
        return _load(root, files, max_spectra, progress)
    except (pa.ArrowException, OSError) as err:
        text = " ".join(str(err).split())[:200]
        raise ParquetDatasetError(
            f"{root}: is not a readable Parquet dataset ({text}): a file is truncated or "
            "damaged; export the sessions again."
        ) from None


def _fragments(root: Path, files: list[Path]):
    """``(file, session, ParquetFile)`` per data file, in path order."""
    from urllib.parse import unquote

    import pyarrow.parquet as pq

    for f in files:
        session = None
        for part in f.relative_to(root).parts[:-1]:
            if part.startswith("session="):
                session = unquote(part[len("session=") :])
        # the pages' CRC-32 (written by the export) checked: damaged bytes are an error,
        # not other reflectance values
        yield f, session or f.stem, pq.ParquetFile(f, page_checksum_verification=True)


def _wavelengths(root: Path, files: list[Path]) -> np.ndarray:
    import pyarrow.parquet as pq

    schema = pq.read_schema(files[0])
    meta = schema.metadata or {}
    if "reflectance" not in schema.names or "label" not in schema.names:
        raise ParquetDatasetError(
            f"{files[0]}: has no 'reflectance' and 'label' columns: not a SpectroGUI "
            "spectra dataset (write one with `spectrogui export --format parquet`)."
        )
    if _WAVELENGTHS_KEY not in meta:
        raise ParquetDatasetError(
            f"{files[0]}: its schema metadata has no wavelength axis ({_WAVELENGTHS_KEY.decode()})."
        )
    try:
        wl = np.asarray(json.loads(meta[_WAVELENGTHS_KEY]), dtype=np.float64)
    except (ValueError, TypeError):
        raise ParquetDatasetError(
            f"{files[0]}: its wavelength axis ({_WAVELENGTHS_KEY.decode()}) is damaged."
        ) from None
    if wl.ndim != 1 or wl.size < 2 or not np.all(np.diff(wl) > 0):
        raise ParquetDatasetError(f"{files[0]}: its wavelength axis is not increasing.")
    typ = schema.field("reflectance").type
    size = getattr(typ, "list_size", None)
    if size != wl.size:
        raise ParquetDatasetError(
            f"{files[0]}: its reflectance column ({typ}) does not hold {wl.size} values "
            "per spectrum, one per wavelength."
        )
    return wl


def _load(root, files, max_spectra, progress) -> Dataset:
    import pyarrow.compute as pc

    wl = _wavelengths(root, files)
    for f in files[1:]:  # every footer first: a damaged file fails before any progress
        other = _wavelengths(root, [f])
        if other.shape != wl.shape or not np.allclose(other, wl, rtol=0, atol=1e-9):
            raise ParquetDatasetError(f"{f}: has another wavelength grid than {files[0]}.")
    total_bytes = sum(f.stat().st_size for f in files) or 1
    # ---- pass 1: which rows, which stratum (small columns only)
    keys: dict[tuple, int] = {}
    strata: list[tuple[str, str, str | None]] = []
    codes_parts = []
    n_rows = n_unlabelled = n_excluded = 0
    has_objects = False
    for f, session, pf in _fragments(root, files):
        names = pf.schema_arrow.names
        cols = [c for c in _SMALL_COLUMNS if c in names]
        for batch in pf.iter_batches(columns=cols, batch_size=65536):
            n = batch.num_rows
            lab = batch.column("label")
            ok = pc.fill_null(pc.not_equal(lab, ""), False).to_numpy(zero_copy_only=False)
            n_unlabelled += int((~ok).sum())
            if "excluded" in cols:
                exc = pc.fill_null(batch.column("excluded"), False).to_numpy(zero_copy_only=False)
                n_excluded += int((ok & exc).sum())
                ok &= ~exc
            labels = lab.to_numpy(zero_copy_only=False)
            trials = (
                batch.column("trial_id").to_numpy(zero_copy_only=False)
                if "trial_id" in cols
                else np.full(n, None)
            )
            objs = (
                batch.column("object_id").to_numpy(zero_copy_only=False)
                if "object_id" in cols
                else np.full(n, None)
            )
            code = np.full(n, -1, dtype=np.int32)
            idx = np.flatnonzero(ok)
            if idx.size:
                trial_txt = np.array(
                    ["-" if t is None or t != t else str(int(t)) for t in trials[idx]], dtype=object
                )
                obj_txt = np.array(["" if o is None else str(o) for o in objs[idx]], dtype=object)
                combo = np.char.add(
                    np.char.add(labels[idx].astype(str), "\x1f"),
                    np.char.add(np.char.add(trial_txt.astype(str), "\x1f"), obj_txt.astype(str)),
                )
                uniq, inv = np.unique(combo, return_inverse=True)
                local = np.empty(uniq.size, dtype=np.int32)
                for j, u in enumerate(uniq.tolist()):
                    k = (session, u)
                    if k not in keys:
                        lab_j, trial_j, obj_j = u.split("\x1f")
                        group = f"{session}#{trial_j}"
                        has_objects |= bool(obj_j)
                        keys[k] = len(strata)
                        strata.append((lab_j, group, obj_j or None))
                    local[j] = keys[k]
                code[idx] = local[inv]
            codes_parts.append(code)
            n_rows += n
        if progress is not None:
            progress(0.1 * f.stat().st_size / total_bytes, f"indexing {f.parent.name}")
    codes = np.concatenate(codes_parts) if codes_parts else np.empty(0, np.int32)
    del codes_parts
    usable = np.flatnonzero(codes >= 0)
    if usable.size == 0:
        raise ParquetDatasetError(
            f"{root}: none of its {n_rows} spectra is labelled and not excluded: label the "
            "trials in the review before exporting."
        )
    # ---- the sample: per stratum, evenly spread over its rows (in recording order)
    sizes = np.bincount(codes[usable], minlength=len(strata))
    quota = stratified_quota(sizes, max_spectra)
    order = usable[np.argsort(codes[usable], kind="stable")]
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    chosen = np.zeros(n_rows, dtype=bool)
    for s_idx in np.flatnonzero(quota):
        q, size, a = int(quota[s_idx]), int(sizes[s_idx]), int(starts[s_idx])
        pos = np.round(np.linspace(0, size - 1, q)).astype(np.int64) if q < size else np.arange(q)
        chosen[order[a + pos]] = True
    n_sel = int(chosen.sum())
    sel_codes = codes[chosen]
    del codes, order, usable
    # ---- pass 2: the chosen spectra only, a row group at a time
    X = np.empty((n_sel, wl.size), dtype=np.float64)
    row = out = 0
    done_bytes = 0
    for f, _session, pf in _fragments(root, files):
        for g in range(pf.metadata.num_row_groups):
            # one row group at a time (iter_batches would buffer a whole file's column),
            # and none read whose spectra were all left out
            n = pf.metadata.row_group(g).num_rows
            pick = np.flatnonzero(chosen[row : row + n])
            if pick.size:
                col = pf.read_row_group(g, columns=["reflectance"]).column(0)
                if col.length() != n:
                    raise ParquetDatasetError(f"{f}: row group {g} is damaged.")
                col = col.take(pick).combine_chunks()
                if col.null_count:
                    raise ParquetDatasetError(f"{f}: holds spectra without values (null).")
                vals = col.flatten().to_numpy(zero_copy_only=False)
                X[out : out + pick.size] = vals.reshape(pick.size, wl.size)
                out += pick.size
                del col, vals
            row += n
        done_bytes += f.stat().st_size
        if progress is not None:
            progress(0.1 + 0.9 * done_bytes / total_bytes, f"reading {f.parent.name}")
    if row != chosen.size:
        raise ParquetDatasetError(f"{root}: changed while it was read: read it again.")
    y = np.array([strata[c][0] for c in sel_codes.tolist()], dtype=str)
    groups = np.array([strata[c][1] for c in sel_codes.tolist()], dtype=str)
    objects = None
    if has_objects:
        objects = np.array([strata[c][2] or strata[c][1] for c in sel_codes.tolist()], dtype=str)
    notes = []
    if n_unlabelled:
        notes.append(f"{root.name}: left out {n_unlabelled} unlabelled spectra.")
    if n_excluded:
        notes.append(f"{root.name}: left out {n_excluded} spectra of excluded trials or ranges.")
    if n_sel < int(sizes.sum()):
        notes.append(
            f"{root.name}: trained on {n_sel} of its {int(sizes.sum())} usable spectra "
            f"(--max-train-spectra {max_spectra}: every trial kept, long ones thinned evenly)."
        )
    notes.extend(reflectance_notes(X, root.name))
    return Dataset(X, wl, y, groups, [str(root)], notes, objects)
