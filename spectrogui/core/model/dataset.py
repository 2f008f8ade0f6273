"""Labelled reflectance spectra for training and evaluation, from sessions, CSV files and
Parquet datasets.

:func:`load_dataset` reads any mix of session files (``.sgsession``, recognised by content:
an SQLite file) and generic spectra CSV files into one :class:`Dataset` on one wavelength
grid:

* sessions: the ``spectrometer`` stream, current labels (latest label events, sample-range
  labels included), excluded trials/ranges and unlabelled spectra left out, raw counts turned
  into reflectance with the session's stored calibration (the trial's own calibration when it
  names one, else the latest); a session without calibration is accepted only if its values
  already look like reflectance (an imported reflectance CSV). Groups are ``"<file>#<trial>"``.
* CSV: numeric headers are wavelengths in nm, ``label_column`` (default: a column named
  ``label`` or ``class``, any case), optional ``group_column`` (default: each row is its own
  group), values taken as reflectance, or as raw counts when ``dark``/``white`` (a
  :class:`~spectrogui.core.spectra.calibration.Calibration`, or dark and white count arrays) are given.
  Rows with NaN/empty values are dropped and counted in :attr:`Dataset.notes`.
* Parquet dataset folders (``spectrogui export --format parquet``): streamed record batch by
  record batch, at most ``max_spectra`` of them kept as a stratified sample (every class and
  trial kept, long trials thinned evenly): :mod:`~spectrogui.core.model.parquet_dataset`.
* every source is interpolated linearly onto the grid (``wavelengths`` or the first
  source's), over the overlap of the grids: wavelengths outside a source's range become NaN.

:func:`load_slurp` reads the SLURP dataset directly (container material labels, file ids as
groups), calibrating with its white/black references (aligned by column name).

Every problem is one :class:`DatasetError` naming the file and what is wrong.
"""

from __future__ import annotations

import hashlib
import math
import os
import re
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "Dataset",
    "DatasetError",
    "load_dataset",
    "load_slurp",
    "is_session_file",
    "SLURP_TARGETS",
    "SLURP_DARKS",
    "reflectance_counts",
    "reflectance_notes",
]

#: Above this, values are raw counts rather than reflectance (reflectance is about 0..1.5).
REFLECTANCE_MAX = 20.0
_SQLITE_MAGIC = b"SQLite format 3\x00"
_LABEL_NAMES = ("label", "class")
_GROUP_NAMES = ("group", "trial", "trial_id", "object_id")
#: What :func:`load_slurp` can label: the container material, the content, the container.
SLURP_TARGETS = ("container", "content", "container_id")


class DatasetError(ValueError):
    """Data that cannot be used for training; ``str(err)`` names the file and the problem."""


@dataclass
class Dataset:
    """Labelled spectra on one wavelength grid.

    Attributes
    ----------
    X : ndarray float64 (n, n_wl)
        Reflectance (1 = white reference); NaN where a source did not cover a wavelength or
        the calibration masked the pixel.
    wavelengths : ndarray float64 (n_wl,)
        Increasing, nm.
    y : ndarray of str (n,)
        Class label of each spectrum (taxonomy ids like ``"kiwi/real"`` or any text).
    groups : ndarray of str (n,)
        Trial or group id of each spectrum (spectra of one group are never split apart by
        the trial-grouped protocol).
    sources : list of str
        The files read, in order.
    notes : list of str
        Things worth telling the user (rows dropped, grids interpolated, ...).
    objects : ndarray of str (n,) or None
        The physical object each spectrum was taken of (a session trial's ``object_id``,
        SLURP's container, a CSV ``--object-column``); None when no source names objects.
        Spectra of one object are never split apart by the object protocol. Trials without
        an object id count as an object of their own.
    """

    X: np.ndarray
    wavelengths: np.ndarray
    y: np.ndarray
    groups: np.ndarray
    sources: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    objects: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.X = np.asarray(self.X, dtype=np.float64)
        self.wavelengths = np.asarray(self.wavelengths, dtype=np.float64)
        self.y = np.asarray(self.y, dtype=str)
        self.groups = np.asarray(self.groups, dtype=str)
        n = self.X.shape[0]
        if self.X.ndim != 2 or self.X.shape[1] != self.wavelengths.shape[0]:
            raise DatasetError(
                f"spectra table has shape {self.X.shape} but the grid has "
                f"{self.wavelengths.shape[0]} wavelengths."
            )
        if self.y.shape != (n,) or self.groups.shape != (n,):
            raise DatasetError(
                f"{n} spectra but {self.y.shape[0]} labels and {self.groups.shape[0]} group ids."
            )
        if self.objects is not None:
            self.objects = np.asarray(self.objects, dtype=str)
            if self.objects.shape != (n,):
                raise DatasetError(f"{n} spectra but {self.objects.shape[0]} object ids.")

    @property
    def has_objects(self) -> bool:
        """True when the spectra name the physical objects they were taken of."""
        return self.objects is not None

    def object_ids(self) -> np.ndarray:
        """Object of each spectrum (n,): :attr:`objects`, or the trial where none is known."""
        return self.groups if self.objects is None else self.objects

    def __len__(self) -> int:
        return int(self.X.shape[0])

    @property
    def classes(self) -> list[str]:
        """Distinct labels: taxonomy ids in taxonomy order first, then others by name."""
        from spectrogui.core.taxonomy.classes import default_taxonomy

        tax = default_taxonomy()
        return sorted(set(self.y.tolist()), key=tax.order_key)

    def class_counts(self) -> dict[str, int]:
        """``{label: number of spectra}`` in :attr:`classes` order."""
        c = Counter(self.y.tolist())
        return {k: int(c[k]) for k in self.classes}

    def subset(self, index: np.ndarray) -> Dataset:
        """The spectra at ``index`` (int or bool array) as a new Dataset."""
        return Dataset(
            self.X[index],
            self.wavelengths,
            self.y[index],
            self.groups[index],
            list(self.sources),
            list(self.notes),
            None if self.objects is None else self.objects[index],
        )

    def fingerprint(self) -> str:
        """SHA-256 (hex) of the spectra, grid, labels and groups: identifies training data."""
        h = hashlib.sha256()
        h.update(np.ascontiguousarray(self.X).tobytes())
        h.update(np.ascontiguousarray(self.wavelengths).tobytes())
        h.update("\x1f".join(self.y.tolist()).encode())
        h.update(b"\x1e")
        h.update("\x1f".join(self.groups.tolist()).encode())
        return h.hexdigest()

    @staticmethod
    def concatenate(parts: Sequence[Dataset]) -> Dataset:
        """Stack datasets that share one grid."""
        if not parts:
            raise DatasetError("no data given.")
        wl = parts[0].wavelengths
        for p in parts[1:]:
            if p.wavelengths.shape != wl.shape or not np.allclose(p.wavelengths, wl):
                raise DatasetError("datasets to join have different wavelength grids.")
        known = any(p.objects is not None for p in parts)
        return Dataset(
            # one part (one Parquet folder of many spectra): no copy of its X
            parts[0].X if len(parts) == 1 else np.concatenate([p.X for p in parts]),
            wl,
            np.concatenate([p.y for p in parts]),
            np.concatenate([p.groups for p in parts]),
            [s for p in parts for s in p.sources],
            [n for p in parts for n in p.notes],
            np.concatenate([p.object_ids() for p in parts]) if known else None,
        )


# ------------------------------------------------------------------------------- helpers
def is_session_file(path: str | os.PathLike) -> bool:
    """True if ``path`` is an SQLite file (a session), judged by its first bytes."""
    try:
        with open(path, "rb") as fh:
            return fh.read(16) == _SQLITE_MAGIC
    except OSError:
        return False


def _interp_rows(X: np.ndarray, wl_from: np.ndarray, wl_to: np.ndarray) -> np.ndarray:
    """Rows of ``X`` on grid ``wl_from`` linearly interpolated onto ``wl_to`` (NaN outside
    ``wl_from``'s range; NaN pixels spread only to the grid points next to them)."""
    if wl_from.shape == wl_to.shape and np.allclose(wl_from, wl_to, rtol=0, atol=1e-9):
        return X
    idx = np.searchsorted(wl_from, wl_to, side="right") - 1
    inside = (wl_to >= wl_from[0]) & (wl_to <= wl_from[-1])
    idx = np.clip(idx, 0, wl_from.size - 2)
    x0, x1 = wl_from[idx], wl_from[idx + 1]
    t = np.where(x1 > x0, (wl_to - x0) / np.where(x1 > x0, x1 - x0, 1.0), 0.0)
    out = X[:, idx] * (1.0 - t) + X[:, idx + 1] * t
    # exactly on a grid point: take that value even if its neighbour is NaN
    exact = t == 0.0
    out[:, exact] = X[:, idx[exact]]
    out[:, ~inside] = np.nan
    return out


def _calibration_from(dark: Any, white: Any, where: str):
    """A Calibration from a Calibration, or dark/white count arrays; DatasetError if bad."""
    from spectrogui.core.spectra.calibration import Calibration, Reference
    from spectrogui.core.spectra.spectrum import SpectrumError

    if isinstance(dark, Calibration):
        return dark
    if isinstance(white, Calibration):
        return white
    if dark is None or white is None:
        raise DatasetError(f"{where}: give both a dark and a white reference (or neither).")
    try:
        d = (
            dark
            if isinstance(dark, Reference)
            else Reference.from_scans(
                "dark", np.asarray(dark, dtype=float), integration_time_ms=1.0, acquired_at=0.0
            )
        )
        w = (
            white
            if isinstance(white, Reference)
            else Reference.from_scans(
                "white", np.asarray(white, dtype=float), integration_time_ms=1.0, acquired_at=0.0
            )
        )
        return Calibration(d, w)
    except SpectrumError as err:
        raise DatasetError(f"{where}: the dark/white references are unusable ({err})") from None


def _check_labels(y: list, where: str) -> None:
    if not y:
        raise DatasetError(f"{where}: holds no labelled spectra.")


# ------------------------------------------------------------------------------- sessions
def _load_session(path: Path) -> Dataset:
    from spectrogui.core.session import Session, SessionError
    from spectrogui.core.spectra.calibration import Calibration
    from spectrogui.core.spectra.spectrum import SpectrumError

    try:
        s = Session.open(path, read_only=True)
    except SessionError as err:
        raise DatasetError(str(err)) from None
    notes: list[str] = []
    try:
        wl = s.wavelengths()
        table = s.spectra(include_excluded=False)
        if len(table) == 0:
            raise DatasetError(f"{path}: holds no spectra (outside excluded trials).")
        if wl is None or wl.shape[0] != table.counts.shape[1]:
            raise DatasetError(
                f"{path}: the spectrometer stream has no wavelength axis of "
                f"{table.counts.shape[1]} values."
            )
        labels = s.sample_labels(table)
        # ``collect`` / ``record`` --no-calibration mark a session recorded raw on purpose
        raw_on_purpose = s.meta.get("calibration") == "none"
        cal_rows = dict(s.conn.execute("SELECT id, calibration_id FROM trials").fetchall())
        cal_cache: dict[int | None, Any] = {}

        def calibration(cid):
            if cid not in cal_cache:
                d = s.calibration(cid)
                if d is None and cid is not None:
                    d = s.calibration()
                try:
                    cal_cache[cid] = None if d is None else Calibration.from_dict(d)
                except SpectrumError as err:
                    raise DatasetError(
                        f"{path}: its stored calibration is unusable ({err})"
                    ) from None
            return cal_cache[cid]
    except SessionError as err:
        s.close()
        raise DatasetError(str(err)) from None
    except BaseException:
        s.close()
        raise
    try:
        keep = np.array([lab is not None and lab != "" for lab in labels], dtype=bool)
        n_unlab = int((~keep).sum())
        if n_unlab:
            notes.append(f"{path.name}: left out {n_unlab} unlabelled spectra.")
        if not keep.any():
            raise DatasetError(
                f"{path}: none of its {len(table)} spectra has a label: "
                "label the trials in the review first."
            )
        counts = table.counts[keep]
        tids = table.trial_id[keep]
        its = table.integration_ms[keep]
        y = [lab for lab, k in zip(labels, keep) if k]
        X = np.empty_like(counts)
        for tid in np.unique(tids):
            sel = tids == tid
            cal = calibration(cal_rows.get(int(tid)))
            if cal is None:
                block = counts[sel]
                if np.nanmax(np.abs(block)) > REFLECTANCE_MAX and raw_on_purpose:
                    raise DatasetError(
                        f"{path}: was recorded with --no-calibration (raw counts, no dark "
                        "and white references), so it cannot be trained: record it again "
                        "with references, or reuse earlier ones with --calibration FILE."
                    )
                if np.nanmax(np.abs(block)) > REFLECTANCE_MAX:
                    raise DatasetError(
                        f"{path}: holds raw counts (up to {np.nanmax(block):.0f}) but no "
                        "calibration: record dark and white references, or import "
                        "reflectance."
                    )
                X[sel] = block
                continue
            if cal.n_pixels != counts.shape[1]:
                raise DatasetError(
                    f"{path}: its calibration has {cal.n_pixels} pixels but the "
                    f"spectra {counts.shape[1]}."
                )
            it = its[sel]
            known = it[it > 0]
            if known.size and not np.allclose(known, cal.integration_time_ms, rtol=1e-6):
                raise DatasetError(
                    f"{path}: trial {int(tid)} was recorded at {float(known[0]):g} ms but its "
                    f"calibration at {cal.integration_time_ms:g} ms: record references at "
                    "that integration time."
                )
            X[sel] = cal.reflectance(counts[sel])
        groups = [f"{path.name}#{int(t)}" for t in tids]
        object_of = {t.id: t.object_id for t in s.trials() if t.object_id}
        objects = None
        if object_of:
            objects = np.array(
                [object_of.get(int(t)) or f"{path.name}#{int(t)}" for t in tids.tolist()],
                dtype=str,
            )
        notes.extend(reflectance_notes(X, path.name))
        return Dataset(
            X,
            np.asarray(wl, dtype=float),
            np.array(y, dtype=str),
            np.array(groups, dtype=str),
            [str(path)],
            notes,
            objects,
        )
    finally:
        s.close()


# ------------------------------------------------------------------------------- CSV
def _load_csv(
    path: Path,
    label_column: str | None,
    group_column: str | None,
    calibration,
    object_column: str | None = None,
) -> Dataset:
    from spectrogui.core.session import SessionError
    from spectrogui.core.session.importers.common import _read_csv, _read_text, _wavelength_columns

    try:
        names, rows, lines = _read_csv(path, _read_text(path))
    except SessionError as err:
        raise DatasetError(str(err)) from None
    lower = [n.lower() for n in names]

    def find(
        name: str | None, defaults: Sequence[str], what: str, option: str, required: bool
    ) -> int | None:
        if name is None:
            for d in defaults:
                if d in lower:
                    return lower.index(d)
            if required:
                raise DatasetError(
                    f"{path}: has no {what} column (looked for "
                    f"{' or '.join(repr(d) for d in defaults)}; name it with {option}); its "
                    f"columns are: {', '.join(repr(n) for n in names[:8])}"
                    f"{' ...' if len(names) > 8 else ''}."
                )
            return None
        hits = [i for i, h in enumerate(names) if h == name.strip()]
        if not hits:
            raise DatasetError(f"{path}: has no {what} column {name!r} ({option}).")
        if len(hits) > 1:
            raise DatasetError(f"{path}: has {len(hits)} columns named {name!r}.")
        return hits[0]

    li = find(label_column, _LABEL_NAMES, "label", "--label-column", True)
    gi = find(group_column, (), "group", "--group-column", False)
    oi = find(object_column, (), "object", "--object-column", False)
    try:
        wl_idx, wl, _others = _wavelength_columns(
            path, names, {i for i in (li, gi, oi) if i is not None}
        )
    except SessionError as err:
        raise DatasetError(str(err)) from None
    if not rows:
        raise DatasetError(f"{path}: has a header but no spectra (no data rows).")
    if len(wl_idx) < 2:
        raise DatasetError(f"{path}: has only {len(wl_idx)} wavelength column(s).")
    block = np.empty((len(rows), len(wl_idx)))
    for i, r in enumerate(rows):
        for j, c in enumerate(wl_idx):
            v = r[c].strip()
            if not v:
                block[i, j] = math.nan
                continue
            try:
                block[i, j] = float(v)
            except ValueError:
                raise DatasetError(
                    f"{path}: line {lines[i]}, column {names[c]!r}: {v[:30]!r} is not a number."
                ) from None
    order = np.argsort(wl, kind="stable")
    wl, block = wl[order], block[:, order]
    notes: list[str] = []
    empty_cols = ~np.isfinite(block).any(axis=0)
    if empty_cols.any() and not empty_cols.all():
        notes.append(
            f"{path.name}: left out {int(empty_cols.sum())} wavelength column(s) "
            "without any value (masked pixels)."
        )
        wl, block = wl[~empty_cols], block[:, ~empty_cols]
    bad = ~np.isfinite(block).all(axis=1)
    labels = [r[li].strip() for r in rows]
    empty = np.array([not lab for lab in labels])
    if bad.any():
        notes.append(f"{path.name}: dropped {int(bad.sum())} row(s) with missing or NaN values.")
    if (empty & ~bad).any():
        notes.append(f"{path.name}: dropped {int((empty & ~bad).sum())} row(s) without a label.")
    keep = ~bad & ~empty
    if not keep.any():
        raise DatasetError(f"{path}: no row has both a label and finite values.")
    if gi is not None:
        groups = [f"{path.name}#{r[gi].strip() or 'line' + str(ln)}" for r, ln in zip(rows, lines)]
    else:
        groups = [f"{path.name}#line{ln}" for ln in lines]
    X = block[keep]
    if calibration is not None:
        if calibration.n_pixels != X.shape[1]:
            raise DatasetError(
                f"{path}: has {X.shape[1]} wavelengths but the dark/white "
                f"references {calibration.n_pixels} pixels."
            )
        X = calibration.reflectance(X)
    y = np.array(labels, dtype=object)[keep].astype(str)
    g = np.array(groups, dtype=object)[keep].astype(str)
    objects = None
    if oi is not None:
        objs = [r[oi].strip() or grp for r, grp in zip(rows, groups)]
        objects = np.array(objs, dtype=object)[keep].astype(str)
    notes.extend(reflectance_notes(X, path.name))
    return Dataset(X, wl, y, g, [str(path)], notes, objects)


# ------------------------------------------------------------------------------- public
def load_dataset(
    paths: Sequence[str | os.PathLike],
    *,
    label_column: str | None = None,
    group_column: str | None = None,
    object_column: str | None = None,
    wavelengths: np.ndarray | None = None,
    dark=None,
    white=None,
    progress: Callable[[float, str], None] | None = None,
    max_spectra: int | None = 20_000,  # = parquet_dataset.DEFAULT_MAX_SPECTRA (a test checks)
) -> Dataset:
    """Read session files, spectra CSV files and Parquet dataset folders into one
    :class:`Dataset`.

    Parameters
    ----------
    paths : file paths; sessions are recognised by content (SQLite), folders are Parquet
        datasets (:mod:`.parquet_dataset`, streamed), anything else is read as a spectra CSV.
    label_column, group_column : CSV column names (see the module docstring).
    object_column : CSV column naming the physical object of each row (for the object
        split); sessions use their trials' ``object_id``.
    wavelengths : (n_wl,) nm, optional
        Grid to bring every source onto (default: the first source's).
    dark, white : optional
        For CSV files of raw counts: a ``Calibration`` (as ``dark``), or dark and white
        count arrays (n_pixels,) or (n_scans, n_pixels) on the CSV's own grid.
    progress : callable(fraction 0..1, message), optional
    max_spectra : int or None
        Per Parquet folder, read at most this many spectra, a stratified sample
        (:data:`~.parquet_dataset.DEFAULT_MAX_SPECTRA`; None = all). Files are read whole.

    Raises
    ------
    DatasetError naming the file: missing, unreadable, no label column, no labelled spectra,
    raw counts without calibration, grids that do not overlap, one class only is *not* an
    error here (training checks it).
    """
    if isinstance(paths, (str, os.PathLike)):
        paths = [paths]
    paths = [Path(p) for p in paths]
    if not paths:
        raise DatasetError("no data files given.")
    calibration = None
    if dark is not None or white is not None:
        calibration = _calibration_from(dark, white, "references")
    parts: list[Dataset] = []
    for k, p in enumerate(paths):
        if progress is not None and not p.is_dir():  # a folder reports its own progress
            progress(k / len(paths), f"reading {p.name}")
        if not p.exists():
            raise DatasetError(f"{p}: does not exist.")
        if p.is_dir():  # a Parquet dataset (spectrogui export --format parquet), streamed
            from spectrogui.core.model.parquet_dataset import load_parquet_dataset

            sub = None
            if progress is not None:  # the folder's own progress, within this path's share

                def sub(f, msg, k=k):
                    progress((k + 0.99 * f) / len(paths), msg)

            part = load_parquet_dataset(p, max_spectra=max_spectra, progress=sub)
        elif is_session_file(p):
            part = _load_session(p)
        else:
            part = _load_csv(p, label_column, group_column, calibration, object_column)
        parts.append(part)
    grid = np.asarray(
        wavelengths if wavelengths is not None else parts[0].wavelengths, dtype=np.float64
    )
    if grid.ndim != 1 or grid.size < 2 or not np.all(np.diff(grid) > 0):
        raise DatasetError(
            "the wavelength grid must be an increasing list of at least two values in nm."
        )
    out = []
    for p, part in zip(paths, parts):
        lo, hi = part.wavelengths[0], part.wavelengths[-1]
        if hi < grid[0] or lo > grid[-1]:
            raise DatasetError(
                f"{p}: its wavelengths ({lo:.1f}-{hi:.1f} nm) do not overlap "
                f"the grid ({grid[0]:.1f}-{grid[-1]:.1f} nm)."
            )
        X = _interp_rows(part.X, part.wavelengths, grid)
        if X is not part.X:
            part.notes.append(
                f"{p.name}: interpolated from {part.wavelengths.size} "
                f"wavelengths onto the {grid.size}-point grid."
            )
        out.append(Dataset(X, grid, part.y, part.groups, part.sources, part.notes, part.objects))
    if progress is not None:
        progress(1.0, f"read {sum(len(d) for d in out)} spectra")
    return Dataset.concatenate(out)


#: How :func:`load_slurp` can take the dark level of the Hamamatsu spectra.
SLURP_DARKS = ("floor", "reference")


def load_slurp(
    root: str | os.PathLike,
    target: str = "container",
    *,
    min_signal_fraction: float = 0.05,
    dark: str = "floor",
) -> Dataset:
    """The SLURP dataset (folder holding ``data/`` and ``calibration/``) as reflectance.

    ``target``: ``"container"`` labels each spectrum with its container material (11
    classes), ``"content"`` with the content (18), ``"container_id"`` with the container
    letter. Groups are the file ids (``"A1"``): one file = one trial; objects are the
    container letters (one physical container holds many contents). Reflectance is
    ``(S - D) / (W - D)`` with the Hamamatsu white reference ``W`` aligned by column name;
    edge pixels whose white signal is below ``min_signal_fraction`` of the peak (or 50
    counts) are masked (NaN).

    ``dark`` chooses ``D``: ``"floor"`` (default) is each pixel's lowest reading over all
    the data files; ``"reference"`` is ``hamamatsu_black_ref.csv``. The black reference
    does not match the data: it reads about 215 counts in every pixel, 70-90 counts above
    the darkest data readings (about 130) and above the white reference itself where the
    lamp gives no signal (about 133), so with it half of all reflectance values are
    negative and clipping them to 0 throws most of the dark containers' signal away (a
    plain NMF(10) + RBF SVM drops from 0.80 to 0.64 on the spectrum split). The floor is
    label-free (no information about classes leaks from it).
    """
    from spectrogui.core.session import SessionError
    from spectrogui.core.session.importers.common import _natural_key, _read_csv, _read_text
    from spectrogui.core.session.importers.slurp import SLURP_AXIS, _read_slurp_table
    from spectrogui.core.spectra.calibration import Calibration, Reference
    from spectrogui.core.spectra.spectrum import SpectrumError

    if target not in SLURP_TARGETS:
        raise DatasetError(f"SLURP target must be one of {SLURP_TARGETS}, got {target!r}.")
    if dark not in SLURP_DARKS:
        raise DatasetError(f"SLURP dark must be one of {SLURP_DARKS}, got {dark!r}.")
    root = Path(root)
    data_dir = root / "data" / "container_content"
    if not data_dir.is_dir():
        raise DatasetError(f"{root}: is not the SLURP dataset folder (no data/container_content/).")
    try:
        table = _read_slurp_table(root / "data" / "container_substrate.csv")
    except SessionError as err:
        raise DatasetError(str(err)) from None
    pix = re.compile(r"^Pixel (\d+)$")
    files = sorted((p for p in data_dir.glob("*.csv")), key=lambda p: _natural_key(p.stem))
    Xs, ys, gs = [], [], []
    pixel_names = None
    for p in files:
        if p.stem not in table:
            continue
        try:
            names, rows, _lines = _read_csv(p, _read_text(p))
        except SessionError as err:
            raise DatasetError(str(err)) from None
        if pixel_names is None:
            pixel_names = [n for n in names if pix.match(n)]
        cols = [names.index(n) for n in pixel_names]
        block = np.array([[float(r[c]) for c in cols] for r in rows])
        material, content, letter = table[p.stem]
        label = {"container": material, "content": content, "container_id": letter}[target]
        Xs.append(block)
        ys += [label] * block.shape[0]
        gs += [p.stem] * block.shape[0]
    if not Xs:
        raise DatasetError(f"{data_dir}: holds no SLURP data files.")

    def ref(kind: str, name: str) -> Reference:
        path = root / "calibration" / name
        try:
            names, rows, _ = _read_csv(path, _read_text(path))
        except SessionError as err:
            raise DatasetError(str(err)) from None
        cols = [names.index(n) for n in pixel_names]
        block = np.array([[float(r[c]) for c in cols] for r in rows])
        return Reference.from_scans(kind, block, integration_time_ms=1.0, acquired_at=0.0)

    counts = np.concatenate(Xs)
    if dark == "floor":
        dark_ref = Reference.from_scans(
            "dark", counts.min(axis=0), integration_time_ms=1.0, acquired_at=0.0
        )
    else:
        dark_ref = ref("dark", "hamamatsu_black_ref.csv")
    try:
        cal = Calibration(
            dark_ref,
            ref("white", "hamamatsu_white_ref.csv"),
            min_signal_fraction=min_signal_fraction,
        )
    except SpectrumError as err:
        raise DatasetError(f"{root}: SLURP references unusable ({err}).") from None
    X = cal.reflectance(counts)
    wl = SLURP_AXIS[np.array([int(pix.match(n).group(1)) for n in pixel_names]) - 1]
    what = (
        "dark = lowest reading per pixel" if dark == "floor" else "dark = hamamatsu_black_ref.csv"
    )
    return Dataset(
        X,
        wl,
        np.array(ys),
        np.array(gs),
        [str(root)],
        [f"SLURP: {what}; {cal.n_usable} of {cal.n_pixels} pixels usable after masking."]
        + reflectance_notes(X, "SLURP"),
        np.array([re.match(r"[A-Za-z]*", g).group(0) for g in gs]),
    )


#: Reflectance above this is counted as out of range (a white tile reads 1; gloss a bit more).
REFLECTANCE_HIGH = 1.5


def reflectance_counts(X: np.ndarray) -> dict[str, int]:
    """``{"values", "negative", "high"}``: finite values of ``X`` and how many are below 0
    or above :data:`REFLECTANCE_HIGH` (the chain clips them: say so rather than hide it)."""
    X = np.asarray(X, dtype=np.float64)
    finite = np.isfinite(X)
    with np.errstate(invalid="ignore"):
        return {
            "values": int(finite.sum()),
            "negative": int(np.sum(finite & (X < 0.0))),
            "high": int(np.sum(finite & (X > REFLECTANCE_HIGH))),
        }


def reflectance_notes(X: np.ndarray, where: str) -> list[str]:
    """One note when some reflectance is negative or above :data:`REFLECTANCE_HIGH`."""
    c = reflectance_counts(X)
    if not c["values"] or not (c["negative"] or c["high"]):
        return []
    pct = 100.0 / c["values"]
    parts = []
    if c["negative"]:
        parts.append(f"{c['negative']} ({pct * c['negative']:.1f} %) are negative")
    if c["high"]:
        parts.append(f"{c['high']} ({pct * c['high']:.1f} %) above {REFLECTANCE_HIGH:g}")
    return [
        f"{where}: of {c['values']} reflectance values, {' and '.join(parts)} (the chain "
        "clips them to its range: check the dark and white references)."
    ]
