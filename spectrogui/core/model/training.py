"""Training: split, grid search with k-fold CV over NMF components and hyperparameters,
refit, calibrate, measure (the paper's Table I and Table II).

Protocol (:func:`train`):

1. Hold out a test split (``test_size``, default 20 %): by *trial* (default; whole groups,
   stratified by class with ``StratifiedGroupKFold``, so no trial is on both sides) or by
   *spectrum* (stratified random, the paper's protocol).
2. Fit the preprocessing chain on the training split.
3. k-fold CV on the training split (``StratifiedGroupKFold`` / ``StratifiedKFold``): for
   every (fold, components) the NMF is fitted ONCE on the fold's training part and shared by
   every estimator and hyperparameter; features are NMF coordinates
   (:func:`~.nmf.ls_projection`), standardised. (fold, components) cells run in parallel
   on ``n_jobs`` threads.
4. Per estimator, the configuration with the best mean CV accuracy is refitted on the whole
   training split; its probabilities are calibrated with a softmax (Platt) fitted on its
   out-of-fold CV decisions; it is scored on the test split.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass
from typing import Any

import numpy as np

from spectrogui.core.model.chain import ChainConfig, ChainError
from spectrogui.core.model.dataset import Dataset
from spectrogui.core.model.estimators import (
    MODELS,
    Decision,
    Softmax,
    compile_estimator,
    default_grids,
    fit_quietly,
    make_estimator,
    param_list,
)
from spectrogui.core.model.nmf import Compressed, fit_nmf, ls_projection
from spectrogui.core.model.results import ResultRow, TrainingResult
from spectrogui.core.model.trained import TrainedModel

__all__ = [
    "TrainingConfig",
    "TrainingCancelled",
    "TrainingError",
    "train",
    "split_indices",
    "cv_folds",
]

SPLITS = ("trial", "spectrum")


class TrainingCancelled(Exception):
    """Raised by :func:`train` when its ``cancel`` event was set."""


class TrainingError(ValueError):
    """The data or settings cannot be trained on; the message says why."""


@dataclass
class TrainingConfig:
    """Settings of :func:`train`.

    ``models``: estimators to try (:data:`~.estimators.MODELS`). ``components``: NMF sizes.
    ``folds``: CV folds. ``split``: ``"trial"`` (grouped) or ``"spectrum"``. ``test_size``:
    held-out fraction. ``grids``: per-model hyperparameter grids (missing models use
    :func:`~.estimators.default_grids`). ``chain``: preprocessing (default
    :class:`~.chain.ChainConfig()`). ``nmf_max_iter``: HALS iterations per NMF fit;
    ``nmf_max_rows``: NMF components are learnt from at most this many (random) training
    spectra (None = all; features are then computed for every spectrum).
    ``search_max_rows``: each CV fit uses at most this many spectra of its fold's training
    part, spread evenly over every class and trial (consecutive spectra of a trial are
    near-duplicates); validation always uses the whole fold and the final refit the whole
    training split (None = no subsampling).
    ``n_jobs``: threads for the CV cells. ``measure_latency``: time the live path per model.
    """

    models: tuple[str, ...] = MODELS
    components: tuple[int, ...] = tuple(range(2, 21))
    folds: int = 5
    split: str = "trial"
    test_size: float = 0.2
    seed: int = 0
    grids: dict | None = None
    chain: ChainConfig | None = None
    nmf_max_iter: int = 200
    nmf_max_rows: int | None = 4000
    search_max_rows: int | None = 2000
    n_jobs: int = 2
    measure_latency: bool = True

    def resolved_grids(self) -> dict[str, dict[str, list]]:
        """The grid of every selected model."""
        base = default_grids()
        for m, g in (self.grids or {}).items():
            base[m] = g
        return {m: base[m] for m in self.models}

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable settings."""
        return {
            "models": list(self.models),
            "components": list(self.components),
            "folds": self.folds,
            "split": self.split,
            "test_size": self.test_size,
            "seed": self.seed,
            "grids": self.resolved_grids(),
            "chain": (self.chain or ChainConfig()).to_dict(),
            "nmf_max_iter": self.nmf_max_iter,
            "nmf_max_rows": self.nmf_max_rows,
            "search_max_rows": self.search_max_rows,
        }

    def validate(self) -> None:
        """:class:`TrainingError` for unusable settings."""
        if not self.models:
            raise TrainingError("choose at least one model.")
        for m in self.models:
            if m not in MODELS:
                raise TrainingError(f"unknown model {m!r}; choose from {', '.join(MODELS)}.")
        if not self.components or any(int(k) < 1 for k in self.components):
            raise TrainingError("NMF components must be whole numbers of at least 1.")
        if int(self.folds) < 2:
            raise TrainingError(f"cross-validation needs at least 2 folds, got {self.folds}.")
        if self.split not in SPLITS:
            raise TrainingError(f"split must be 'trial' or 'spectrum', got {self.split!r}.")
        if not 0.0 < float(self.test_size) < 1.0:
            raise TrainingError(f"test size must be between 0 and 1, got {self.test_size}.")
        for m, g in self.resolved_grids().items():
            try:
                param_list(g)
            except ValueError as err:
                raise TrainingError(f"grid of {m}: {err}") from None


# ----------------------------------------------------------------------------- splits
def split_indices(
    y: np.ndarray, groups: np.ndarray, split: str, test_size: float, seed: int
) -> tuple[np.ndarray, np.ndarray]:
    """(train, test) row indices. ``"trial"``: no group on both sides, stratified by
    class; ``"spectrum"``: stratified random."""
    n = y.shape[0]
    if split == "spectrum":
        from sklearn.model_selection import train_test_split

        idx = np.arange(n)
        counts = np.unique(y, return_counts=True)[1]
        strat = y if counts.min() >= 2 else None
        tr, te = train_test_split(idx, test_size=test_size, random_state=seed, stratify=strat)
        return np.sort(tr), np.sort(te)
    from sklearn.model_selection import StratifiedGroupKFold

    n_groups = np.unique(groups).size
    n_splits = max(2, int(round(1.0 / test_size)))
    if n_groups < n_splits:
        n_splits = n_groups
    if n_splits < 2:
        raise TrainingError(
            f"the trial split needs at least 2 trials (groups), the data has "
            f"{n_groups}: record more trials or use --split spectrum."
        )
    sgk = StratifiedGroupKFold(n_splits=n_splits, shuffle=True, random_state=seed)
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        tr, te = next(sgk.split(np.zeros(n), y, groups))
    return np.sort(tr), np.sort(te)


def cv_folds(
    y: np.ndarray, groups: np.ndarray, split: str, folds: int, seed: int
) -> list[tuple[np.ndarray, np.ndarray]]:
    """CV folds (train, validation) within the training split, same protocol as the split."""
    import warnings

    from sklearn.model_selection import StratifiedGroupKFold, StratifiedKFold

    n = y.shape[0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        if split == "trial":
            k = min(int(folds), np.unique(groups).size)
            if k < 2:
                raise TrainingError("cross-validation by trial needs at least 2 training trials.")
            cv = StratifiedGroupKFold(n_splits=k, shuffle=True, random_state=seed)
            return list(cv.split(np.zeros(n), y, groups))
        k = min(int(folds), n)
        counts = np.unique(y, return_counts=True)[1]
        if counts.max() < k:
            k = int(max(2, counts.max()))
        cv = StratifiedKFold(n_splits=k, shuffle=True, random_state=seed)
        return list(cv.split(np.zeros(n), y))


# ----------------------------------------------------------------------------- helpers
def _thin(rows: np.ndarray, y: np.ndarray, max_rows: int | None) -> np.ndarray:
    """At most ``max_rows`` of ``rows`` (indices), the same fraction of every class,
    evenly spaced in data order (so every trial keeps some spectra)."""
    if max_rows is None or rows.size <= max_rows:
        return rows
    frac = max_rows / rows.size
    keep = []
    for c in np.unique(y[rows]):
        r = rows[y[rows] == c]
        n = max(2, int(round(frac * r.size)))
        keep.append(
            r[np.unique(np.linspace(0, r.size - 1, min(n, r.size)).round().astype(np.int64))]
        )
    return np.sort(np.concatenate(keep))


def _standardise(F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    mu = F.mean(axis=0)
    sd = F.std(axis=0)
    sd[sd < 1e-12] = 1.0
    return mu, sd


class _Progress:
    """Thread-safe progress reporting on a fixed number of work units."""

    def __init__(self, fn, total: float) -> None:
        self.fn = fn
        self.total = max(total, 1.0)
        self.done = 0.0
        self.lock = threading.Lock()

    def step(self, units: float, message: str) -> None:
        with self.lock:
            self.done += units
            frac = min(1.0, self.done / self.total)
        if self.fn is not None:
            self.fn(frac, message)


def _macro_f1(y_true: np.ndarray, y_pred: np.ndarray, k: int) -> float:
    f1s = []
    for c in range(k):
        tp = np.sum((y_pred == c) & (y_true == c))
        fp = np.sum((y_pred == c) & (y_true != c))
        fn = np.sum((y_pred != c) & (y_true == c))
        if tp + fp + fn == 0:
            continue  # class absent from both: not counted
        f1s.append(2 * tp / (2 * tp + fp + fn))
    return float(np.mean(f1s)) if f1s else 0.0


def _run_cells(config: TrainingConfig, comps, folds, cell, cancel: threading.Event):
    """Run ``cell(fold, k)`` for every (fold, k) on ``config.n_jobs`` threads; returns
    ({(fold, k): H}, {(model, k, param index): [fold accuracies]})."""
    H_cache: dict[tuple[int, int], np.ndarray] = {}
    cv: dict[tuple[str, int, int], list[float]] = {}
    tasks = [(f, k) for k in comps for f in range(len(folds))]

    def collect(f, k, H, scores):
        H_cache[(f, k)] = H
        for (m, pi), s in scores.items():
            cv.setdefault((m, k, pi), []).append(s)

    n_jobs = max(1, int(config.n_jobs))
    if n_jobs == 1:
        for f, k in tasks:
            collect(*cell(f, k))
        return H_cache, cv
    pool = ThreadPoolExecutor(max_workers=n_jobs, thread_name_prefix="train-cv")
    try:
        futs = [pool.submit(cell, f, k) for f, k in tasks]
        for fut in as_completed(futs):
            collect(*fut.result())
    except BaseException:
        cancel.set()  # stop the other cells quickly
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    pool.shutdown(wait=True)
    return H_cache, cv


# ----------------------------------------------------------------------------- train
def train(
    dataset: Dataset,
    config: TrainingConfig | None = None,
    *,
    progress: Callable[[float, str], None] | None = None,
    cancel: threading.Event | None = None,
) -> TrainingResult:
    """Grid-search, refit and evaluate every configured estimator (module docstring).

    ``progress(fraction 0..1, message)`` is called from worker threads as work completes.
    Setting ``cancel`` makes :func:`train` raise :class:`TrainingCancelled` within about a
    second. Bad data or settings raise :class:`TrainingError`.
    """
    t_start = time.perf_counter()
    config = config or TrainingConfig()
    config.validate()
    cancel = cancel or threading.Event()

    def check():
        if cancel.is_set():
            raise TrainingCancelled("training cancelled")

    X, y_str, groups = dataset.X, dataset.y, dataset.groups
    if len(dataset) == 0:
        raise TrainingError("the dataset holds no spectra.")
    classes = dataset.classes
    if len(classes) < 2:
        raise TrainingError(
            f"training needs at least two classes; the data has only {classes[0]!r}."
        )
    counts = dataset.class_counts()
    small = [c for c, n in counts.items() if n < 2]
    if small:
        raise TrainingError(
            f"class {small[0]!r} has only {counts[small[0]]} spectrum: every "
            "class needs at least 2."
        )
    if config.split == "trial":
        per_class = {c: np.unique(groups[y_str == c]).size for c in classes}
        lonely = [c for c, n in per_class.items() if n < 2]
        if lonely:
            raise TrainingError(
                f"class {lonely[0]!r} has only one trial: the trial split "
                "needs at least two per class (record more trials or use "
                "--split spectrum)."
            )
    index = {c: i for i, c in enumerate(classes)}
    y = np.array([index[c] for c in y_str.tolist()], dtype=np.int64)
    K = len(classes)
    grids = config.resolved_grids()
    plists = {m: param_list(grids[m]) for m in config.models}
    comps = sorted({int(k) for k in config.components})
    notes: list[str] = []

    tr, te = split_indices(y, groups, config.split, config.test_size, config.seed)
    missing = sorted(set(range(K)) - set(y[tr].tolist()))
    if missing:
        raise TrainingError(
            f"class {classes[missing[0]]!r} has no spectra in the training "
            "split: record more of it."
        )
    check()
    chain_cfg = config.chain or ChainConfig()
    try:
        chain = chain_cfg.fit(X[tr], dataset.wavelengths)
    except ChainError as err:
        raise TrainingError(str(err)) from None
    Z = chain.transform(X)
    Ztr, ytr, gtr = Z[tr], y[tr], groups[tr]
    max_k = min(chain.n_out, Ztr.shape[0] - 1)
    if max(comps) > max_k:
        dropped = [k for k in comps if k > max_k]
        comps = [k for k in comps if k <= max_k]
        notes.append(f"skipped NMF sizes {dropped}: at most {max_k} for this data.")
        if not comps:
            raise TrainingError("too few spectra or wavelengths for any NMF size.")
    folds = cv_folds(ytr, gtr, config.split, config.folds, config.seed)

    n_fits_cell = sum(len(p) for p in plists.values())
    units_cell = 1.0 + n_fits_cell
    total = len(folds) * len(comps) * units_cell + len(config.models) * (len(folds) + 3)
    prog = _Progress(progress, total)
    prog.step(0.0, "preparing")
    rank = min(60, max(comps) + 25)
    compressed = [
        Compressed(
            np.maximum(Ztr[a], 0.0), rank=rank, max_rows=config.nmf_max_rows, seed=config.seed
        )
        for a, _ in folds
    ]

    thinned = [_thin(a, ytr, config.search_max_rows) for a, _ in folds]

    def on_cancel():
        raise TrainingCancelled("training cancelled")

    def cell(f: int, k: int):
        a, v = folds[f]
        check()
        H = fit_nmf(
            compressed[f],
            k,
            max_iter=config.nmf_max_iter,
            seed=config.seed,
            cancel=cancel,
            on_cancel=on_cancel,
        )
        A = ls_projection(H)
        a_fit = thinned[f]
        Fa = Ztr[a_fit] @ A.T
        Fv = Ztr[v] @ A.T
        mu, sd = _standardise(Fa)
        Fa = (Fa - mu) / sd
        Fv = (Fv - mu) / sd
        prog.step(1.0, f"NMF {k} components, fold {f + 1}")
        scores = {}
        for m in config.models:
            for pi, p in enumerate(plists[m]):
                check()
                est = fit_quietly(make_estimator(m, p, config.seed), Fa, ytr[a_fit], guard=False)
                scores[(m, pi)] = float(np.mean(est.predict(Fv) == ytr[v]))
                prog.step(1.0, f"{m} {k} components, fold {f + 1}")
        return f, k, H, scores

    H_cache: dict[tuple[int, int], np.ndarray] = {}
    from threadpoolctl import threadpool_limits

    # one BLAS thread per worker: n_jobs workers x n BLAS threads would oversubscribe
    limiter = threadpool_limits(limits=1, user_api="blas") if config.n_jobs > 1 else None
    import warnings

    from sklearn.exceptions import ConvergenceWarning

    try:
        with warnings.catch_warnings():  # once here: worker threads must not touch filters
            warnings.simplefilter("ignore", ConvergenceWarning)
            warnings.simplefilter("ignore", UserWarning)
            H_cache, cv = _run_cells(config, comps, folds, cell, cancel)
    finally:
        if limiter is not None:
            limiter.restore_original_limits()
    check()

    # -- selection ---------------------------------------------------------------------
    curves: dict[str, dict[int, float]] = {}
    best_cfg: dict[str, tuple[int, int, float]] = {}
    for m in config.models:
        curves[m] = {}
        for k in comps:
            accs = [float(np.mean(cv[(m, k, pi)])) for pi in range(len(plists[m]))]
            curves[m][k] = max(accs)
            pi = int(np.argmax(accs))
            if m not in best_cfg or accs[pi] > best_cfg[m][2] + 1e-12:
                best_cfg[m] = (k, pi, accs[pi])

    # -- refit, calibrate, test --------------------------------------------------------
    full_comp = Compressed(
        np.maximum(Ztr, 0.0), rank=rank, max_rows=config.nmf_max_rows, seed=config.seed
    )
    H_full: dict[int, np.ndarray] = {}
    models: dict[str, TrainedModel] = {}
    rows: dict[str, ResultRow] = {}
    settings = config.to_dict()
    settings.update(
        {"n_train": int(tr.size), "n_test": int(te.size), "n_folds": len(folds), "classes": classes}
    )
    data_hash = dataset.fingerprint()
    from spectrogui.core.model.model_file import model_bytes

    for m in config.models:
        k, pi, cv_acc = best_cfg[m]
        params = plists[m][pi]
        check()
        # out-of-fold decisions of this configuration for the calibration
        D_oof, y_oof = [], []
        for f, (_a, v) in enumerate(folds):
            check()
            A = ls_projection(H_cache[(f, k)])
            Fa = Ztr[thinned[f]] @ A.T
            mu, sd = _standardise(Fa)
            est = fit_quietly(
                make_estimator(m, params, config.seed), (Fa - mu) / sd, ytr[thinned[f]]
            )
            prog.step(1.0, f"calibrating {m}")
            if len(est.classes_) != K:
                continue  # a class missing from this fold's training part
            dec = Decision(m, compile_estimator(m, est, K), K)
            D_oof.append(dec((Ztr[v] @ A.T - mu) / sd))
            y_oof.append(ytr[v])
        if k not in H_full:
            H_full[k] = fit_nmf(
                full_comp,
                k,
                max_iter=config.nmf_max_iter,
                seed=config.seed,
                cancel=cancel,
                on_cancel=on_cancel,
            )
        H = H_full[k]
        A = ls_projection(H)
        F = Ztr @ A.T
        mu, sd = _standardise(F)
        est = fit_quietly(make_estimator(m, params, config.seed), (F - mu) / sd, ytr)
        prog.step(1.0, f"refitting {m}")
        arrays = compile_estimator(m, est, K)
        if D_oof:
            calib = Softmax.fit(np.concatenate(D_oof), np.concatenate(y_oof), K)
        else:  # pragma: no cover - every fold lacked a class
            calib = Softmax(1.0, None, K)
            notes.append(f"{m}: no complete CV fold to calibrate on; uncalibrated scores.")
        model = TrainedModel(
            classes=classes,
            chain=chain,
            components=H,
            projection=A,
            scaler_mean=mu,
            scaler_scale=sd,
            estimator=m,
            params=params,
            estimator_arrays=arrays,
            calibration=calib,
            settings=settings,
            data_sha256=data_hash,
        )
        p_tr = model.predict_proba(X[tr]).argmax(axis=1)
        train_acc = float(np.mean(p_tr == ytr))
        if te.size:
            p_te = model.predict_proba(X[te]).argmax(axis=1)
            test_acc = float(np.mean(p_te == y[te]))
            f1 = _macro_f1(y[te], p_te, K)
        else:
            test_acc = f1 = float("nan")
        prog.step(1.0, f"testing {m}")
        latency = 0.0
        if config.measure_latency:
            live = model.live_classifier()
            sample = X[te[:100]] if te.size else X[tr[:100]]
            ts = []
            for x in sample:
                t0 = time.perf_counter()
                live.predict_proba_one(x)
                ts.append(time.perf_counter() - t0)
            latency = float(np.median(ts) * 1e6)
        model.metrics = {
            "cv_accuracy": cv_acc,
            "train_accuracy": train_acc,
            "test_accuracy": test_acc,
            "test_macro_f1": f1,
            "components": k,
            "params": params,
            "inference_us": latency,
        }
        model._model_id = None
        size = len(model_bytes(model))
        row = ResultRow(
            model=m,
            components=k,
            params=params,
            cv_accuracy=cv_acc,
            train_accuracy=train_acc,
            test_accuracy=test_acc,
            test_macro_f1=f1,
            size_bytes=size,
            inference_us=latency,
        )
        model.metrics["size_bytes"] = size
        model._model_id = None
        models[m] = model
        rows[m] = row
        prog.step(1.0, f"{m} done")

    table = [rows[m] for m in config.models]
    best = max(table, key=lambda r: (r.cv_accuracy, np.nan_to_num(r.test_accuracy)))
    model = models[best.model]
    conf = np.zeros((K, K), dtype=np.int64)
    per_class: dict[str, float] = {}
    if te.size:
        pred = model.predict_proba(X[te]).argmax(axis=1)
        np.add.at(conf, (y[te], pred), 1)
        for i, c in enumerate(classes):
            n = conf[i].sum()
            if n:
                per_class[c] = float(conf[i, i] / n)
    if progress is not None:
        progress(1.0, "done")
    return TrainingResult(
        table=table,
        curves=curves,
        best=best,
        confusion=conf,
        classes=classes,
        per_class_accuracy=per_class,
        model=model,
        models=models,
        split=config.split,
        n_train=int(tr.size),
        n_test=int(te.size),
        seconds=time.perf_counter() - t_start,
        notes=notes + list(dataset.notes),
    )
