"""The split protocols of training: which spectra are held out for the test, and the CV
folds inside the training part (see :mod:`.training`'s docstring for the protocol).

* ``"object"``: whole physical objects held out; classes with a single object stay in
  training whole. ``"trial"``: whole trials (grasps). ``"spectrum"``: stratified random
  spectra. ``"auto"``: object when the data names objects, else trial, else spectrum
  (:func:`resolve_split`).
* CV folds are grouped the same way (:func:`cv_folds`), falling back to single spectra only
  when grouped folds could not train (a fold with one class).
"""

from __future__ import annotations

import numpy as np

from spectrogui.core.model.dataset import Dataset

__all__ = [
    "SPLITS",
    "TrainingError",
    "cv_folds",
    "folds_are_grouped",
    "resolve_split",
    "split_indices",
]

SPLITS = ("auto", "object", "trial", "spectrum")


class TrainingError(ValueError):
    """The data or settings cannot be trained on; the message says why."""


def split_indices(
    y: np.ndarray, groups: np.ndarray, split: str, test_size: float, seed: int
) -> tuple[np.ndarray, np.ndarray]:
    """(train, test) row indices. ``"trial"``/``"object"``: no group (trial, object id) on
    both sides, stratified by class, and only classes with at least two groups have any
    held out; ``"spectrum"``: stratified random."""
    n = y.shape[0]
    if split == "spectrum":
        from sklearn.model_selection import train_test_split

        idx = np.arange(n)
        counts = np.unique(y, return_counts=True)[1]
        strat = y if counts.min() >= 2 else None
        tr, te = train_test_split(idx, test_size=test_size, random_state=seed, stratify=strat)
        return np.sort(tr), np.sort(te)
    from sklearn.model_selection import StratifiedGroupKFold

    per_class = {c: np.unique(groups[y == c]).size for c in np.unique(y)}
    eligible = np.isin(y, [c for c, k in per_class.items() if k >= 2])
    if eligible.any() and not eligible.all():
        rows = np.flatnonzero(eligible)
        tr, te = split_indices(y[rows], groups[rows], split, test_size, seed)
        test = rows[te]
        return np.setdiff1d(np.arange(n), test), np.sort(test)
    n_groups = np.unique(groups).size
    n_splits = max(2, int(round(1.0 / test_size)))
    if n_groups < n_splits:
        n_splits = n_groups
    if n_splits < 2:
        what = "objects" if split == "object" else "trials (groups)"
        raise TrainingError(
            f"the {split} split needs at least 2 {what}, the data has "
            f"{n_groups}: record more or use --split spectrum."
        )
    sgk = StratifiedGroupKFold(n_splits=n_splits, shuffle=True, random_state=seed)
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        tr, te = next(sgk.split(np.zeros(n), y, groups))
    return np.sort(tr), np.sort(te)


def folds_are_grouped(folds, groups: np.ndarray) -> bool:
    """Whether no group (trial or object) of ``groups (n,)`` is on both sides of a fold."""
    return all(set(groups[a].tolist()).isdisjoint(groups[v].tolist()) for a, v in folds)


def cv_folds(
    y: np.ndarray, groups: np.ndarray, split: str, folds: int, seed: int
) -> list[tuple[np.ndarray, np.ndarray]]:
    """CV folds (train, validation) within the training split, same protocol as the split.

    A grouped fold may train without a class whose only trial (or object) it holds out: that
    is how held-out objects of unknown classes are scored. But a grouped fold that would
    train on a single class (two trials per class, one of each kept for the test) cannot
    train at all: then the CV falls back to folds of single spectra (:func:`folds_are_grouped`
    tells); the test split stays grouped.
    """
    import warnings

    from sklearn.model_selection import StratifiedGroupKFold, StratifiedKFold

    n = y.shape[0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        if split in ("trial", "object"):
            k = min(int(folds), np.unique(groups).size)
            if k < 2:
                raise TrainingError(
                    f"cross-validation by {split} needs at least 2 training {split}s."
                )
            cv = StratifiedGroupKFold(n_splits=k, shuffle=True, random_state=seed)
            grouped = list(cv.split(np.zeros(n), y, groups))
            if all(np.unique(y[a]).size >= 2 for a, _v in grouped):
                return grouped
        k = min(int(folds), n)
        counts = np.unique(y, return_counts=True)[1]
        if counts.max() < k:
            k = int(max(2, counts.max()))
        cv = StratifiedKFold(n_splits=k, shuffle=True, random_state=seed)
        return list(cv.split(np.zeros(n), y))


def resolve_split(split: str, dataset: Dataset) -> tuple[str, np.ndarray, list[str]]:
    """``(protocol, unit of each spectrum (n,), notes)`` for ``split`` on ``dataset``:
    ``"auto"`` becomes object, trial or spectrum (module docstring); an object split on
    data that names no objects, or whose objects cannot be split (no class with two), falls
    back to the trial split with a note."""
    notes: list[str] = []
    y, groups = dataset.y, dataset.groups
    if split in ("auto", "object"):
        if dataset.has_objects:
            objs = dataset.object_ids()
            multi = [c for c in dataset.classes if np.unique(objs[y == c]).size >= 2]
            if multi:
                single = [c for c in dataset.classes if c not in multi]
                if single:
                    notes.append(
                        f"object split: {len(single)} of {len(dataset.classes)} classes have "
                        f"a single object ({', '.join(single[:6])}{' ...' if len(single) > 6 else ''}): "
                        "they stay in training and are not tested on a new object."
                    )
                return "object", objs, notes
            notes.append("object split: no class has two objects; split by trial instead.")
        elif split == "object":
            notes.append("object split: the data names no objects; split by trial instead.")
        split = "trial" if split == "object" else split
    if split == "auto":
        split = "trial" if np.unique(groups).size < groups.size else "spectrum"
    return split, groups, notes
