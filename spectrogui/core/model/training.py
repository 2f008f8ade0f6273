"""Training: split, grid search with grouped k-fold CV over preprocessing, NMF components
and hyperparameters, refit, calibrate, measure (the paper's Table I and Table II, plus the
plain baselines, calibration and the Bayes filter on held-out trials).

Protocol (:func:`train`):

1. Hold out a test split (``test_size``, default 20 %) by the ``split`` protocol:

   * ``"object"``: whole physical objects (the session trials' ``object_id``, SLURP's
     container, a CSV object column) - what the system meets in use, an object it has never
     seen. Only classes with at least two objects can have one held out; the others stay in
     training whole (a note says which).
   * ``"trial"``: whole trials (grasps), but the same objects on both sides.
   * ``"spectrum"``: stratified random spectra (the paper's protocol: near-duplicates of
     training spectra in the test set).
   * ``"auto"`` (default): object when the data names objects, else trial when trials hold
     several spectra, else spectrum.

   Object and trial splits are stratified by class with ``StratifiedGroupKFold``.
2. For every preprocessing (``preprocessings``: :data:`~.chain.PREPROCESSINGS`, e.g. mean
   normalisation, SNV, MSC, Savitzky-Golay 1st/2nd derivative) fit the chain on the
   training split.
3. k-fold CV on the training split, grouped the same way as the split (objects, trials):
   for every (preprocessing, fold, components) the NMF is fitted ONCE on the fold's training
   part and shared by every estimator and hyperparameter; features are ridge least-squares
   NMF coordinates (:func:`~.nmf.ls_projection`), standardised. PLS-DA and SNV+logistic
   (:data:`~.estimators.DIRECT_MODELS`) work on the chain's bins, without NMF. Cells run in
   parallel on ``n_jobs`` threads.
4. Per estimator, the configuration with the best mean CV accuracy (of ``predict``: the
   same decision rule as everywhere after) is refitted on the whole training split. From
   its out-of-fold CV runs: a temperature (:class:`~.estimators.Softmax`, no per-class
   bias, so the most probable class stays the estimator's decision), the open-set
   threshold (:mod:`.openset`, on spectra of held-out objects of known classes) and the
   Bayes filter's temper (:func:`~.bayes.fit_temper`, on held-out trials).
5. Scored on the test split: accuracy, macro-F1, top-label ECE with a reliability table, the
   open-set unknown rate, and the Bayes filter on each held-out trial's consecutive
   spectra (decided at ``kappa`` only: decision accuracy, confident-wrong rate). The plain
   baselines (:data:`~.estimators.BASELINES`: NMF10 + RBF SVM, SNV + logistic, PLS-DA) are
   fitted on the same training split and scored on the same test split.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np

from spectrogui.core.model.bayes import fit_temper
from spectrogui.core.model.chain import PREPROCESSINGS, ChainConfig, ChainError
from spectrogui.core.model.dataset import Dataset
from spectrogui.core.model.estimators import (
    BASELINES,
    DIRECT_MODELS,
    MODELS,
    NMF_MODELS,
    Decision,
    Softmax,
    compile_estimator,
    default_grids,
    fit_quietly,
    make_estimator,
    param_list,
)
from spectrogui.core.model.nmf import Compressed, fit_nmf, ls_projection
from spectrogui.core.model.openset import OpenSet, calibrate_threshold, relative_residual
from spectrogui.core.model.results import ResultRow, TrainingResult
from spectrogui.core.model.splits import (
    SPLITS,
    TrainingError,
    cv_folds,
    folds_are_grouped,
    resolve_split,
    split_indices,
)
from spectrogui.core.model.sweep import SEARCHES, SweepCancelled, run_sweep, thin_rows
from spectrogui.core.model.trained import TrainedModel, row_hashes

__all__ = [
    "TrainingConfig",
    "TrainingCancelled",
    "TrainingError",  # from .splits, raised by train() too
    "train",
    "trial_outcomes",
]


class TrainingCancelled(Exception):
    """Raised by :func:`train` when its ``cancel`` event was set."""


@dataclass
class TrainingConfig:
    """Settings of :func:`train`.

    ``models``: estimators to try (:data:`~.estimators.MODELS`). ``components``: NMF sizes.
    ``folds``: CV folds. ``split``: one of :data:`SPLITS` (module docstring). ``test_size``:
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
    ``preprocessings``: chain variants searched (:data:`~.chain.PREPROCESSINGS` names;
    applied on top of ``chain``; default mean normalisation only - the CLI and the training
    tab search all five). ``baselines``: also measure the plain baselines (the CLI and the
    training tab always do).
    ``kappa``: the Bayes filter's decision belief for the held-out trial figures.
    ``max_confident_wrong``: the temper is fitted (on held-out trials of the inner CV) to
    decide as many trials as it can with at most this fraction of decisions wrong.
    ``search``: ``"halving"`` (successive halving, the default) or ``"exhaustive"`` (every
    candidate on every fold), see :mod:`.sweep`; ``halving_factor``: candidates kept per
    rung (1 in this many) and growth of the rows; ``halving_min_rows``: fitting spectra in
    the first rung (None: 10 per class); ``nystroem_above``: rank RBF SVMs on a Nystroem
    kernel approximation when a fit has more spectra than this.
    ``cluster``: run the search on Dask (:mod:`.cluster`): a scheduler address
    (``tcp://host:8786``), ``"local"`` (a ``distributed.LocalCluster`` of ``n_jobs``
    worker processes) or a ``distributed.Client``; None: ``n_jobs`` threads here.
    """

    models: tuple[str, ...] = NMF_MODELS
    components: tuple[int, ...] = tuple(range(2, 21))
    folds: int = 5
    split: str = "auto"
    test_size: float = 0.2
    seed: int = 0
    grids: dict | None = None
    chain: ChainConfig | None = None
    nmf_max_iter: int = 200
    nmf_max_rows: int | None = 4000
    search_max_rows: int | None = 2000
    n_jobs: int = 2
    measure_latency: bool = True
    preprocessings: tuple[str, ...] = ("mean",)
    baselines: bool = False
    kappa: float = 0.95
    max_confident_wrong: float = 0.10
    search: str = "halving"
    halving_factor: float = 3.0
    halving_min_rows: int | None = None
    nystroem_above: int = 4000
    cluster: Any = None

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
            "preprocessings": list(self.preprocessings),
            "baselines": self.baselines,
            "kappa": self.kappa,
            "max_confident_wrong": self.max_confident_wrong,
            "search": self.search,
            "halving_factor": self.halving_factor,
            "halving_min_rows": self.halving_min_rows,
            "nystroem_above": self.nystroem_above,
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
        if self.search not in SEARCHES:
            raise TrainingError(
                f"search must be one of {', '.join(SEARCHES)}, got {self.search!r}."
            )
        if float(self.halving_factor) <= 1.0:
            raise TrainingError(f"halving factor must be above 1, got {self.halving_factor}.")
        if self.split not in SPLITS:
            raise TrainingError(f"split must be one of {', '.join(SPLITS)}, got {self.split!r}.")
        if not self.preprocessings:
            raise TrainingError("choose at least one preprocessing.")
        for p in self.preprocessings:
            if p not in PREPROCESSINGS:
                raise TrainingError(
                    f"unknown preprocessing {p!r}; choose from {', '.join(PREPROCESSINGS)}."
                )
        if not 0.0 <= float(self.max_confident_wrong) < 1.0:
            raise TrainingError(
                f"max confident-wrong rate must be in [0, 1), got {self.max_confident_wrong}."
            )
        if not 0.0 < float(self.test_size) < 1.0:
            raise TrainingError(f"test size must be between 0 and 1, got {self.test_size}.")
        for m, g in self.resolved_grids().items():
            try:
                param_list(g)
            except ValueError as err:
                raise TrainingError(f"grid of {m}: {err}") from None


# ----------------------------------------------------------------------------- helpers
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


#: Training classes whose spectrum counts are within this ratio are balanced: the grids'
#: class_weight="balanced" candidates (weights within ~1.2 of 1) are left out of the search.
BALANCED_WITHIN = 1.5


def _class_prior(y: np.ndarray, k: int) -> np.ndarray:
    counts = np.maximum(np.bincount(y, minlength=k).astype(np.float64), 0.5)
    return counts / counts.sum()


def _top_label_ece(P: np.ndarray, y: np.ndarray, bins: int = 10) -> tuple[float, list[dict]]:
    """Top-label expected calibration error and the reliability table (per confidence bin:
    ``confidence`` (mean), ``accuracy``, ``count``)."""
    if P.shape[0] == 0:
        return float("nan"), []
    conf = P.max(axis=1)
    right = (P.argmax(axis=1) == y).astype(np.float64)
    edges = np.linspace(0.0, 1.0, bins + 1)
    idx = np.clip(np.searchsorted(edges, conf, side="right") - 1, 0, bins - 1)
    ece, table = 0.0, []
    for b in range(bins):
        m = idx == b
        if not m.any():
            continue
        c, a = float(conf[m].mean()), float(right[m].mean())
        ece += m.mean() * abs(c - a)
        table.append({"confidence": c, "accuracy": a, "count": int(m.sum())})
    return float(ece), table


def trial_outcomes(
    P: np.ndarray,
    y: np.ndarray,
    groups: np.ndarray,
    *,
    prior=None,
    temper: float = 1.0,
    kappa: float = 0.95,
    unknown: np.ndarray | None = None,
) -> dict[str, Any]:
    """The Bayes filter over each trial's consecutive spectra (rows of one group, in
    order), decided at ``kappa`` only: ``trials``, ``decided``, ``decision_accuracy``
    (right decisions / trials), ``decision_rate`` (decided / trials), ``confident_wrong_rate`` (wrong decisions / decided trials,
    0 without decisions), ``unknown_trials``, ``median_spectra_to_decide``. Labels < 0 (not
    known to the model) make every decision wrong."""
    from spectrogui.core.model.bayes import run_filter

    order: dict[str, list[int]] = {}
    for i, g in enumerate(groups.tolist()):
        order.setdefault(g, []).append(i)
    n = decided = right = wrong = unk = 0
    steps = []
    for rows in order.values():
        r = np.asarray(rows)
        dec, _b, step, is_unk = run_filter(
            P[r],
            prior=prior,
            temper=temper,
            kappa=kappa,
            unknown=None if unknown is None else unknown[r],
        )
        n += 1
        truth = np.bincount(np.maximum(y[r], 0)).argmax() if (y[r] >= 0).any() else -1
        if is_unk:
            unk += 1
        elif dec is not None:
            decided += 1
            steps.append(step)
            if dec == truth:
                right += 1
            else:
                wrong += 1
    return {
        "trials": n,
        "decided": decided,
        "decision_accuracy": right / n if n else float("nan"),
        "decision_rate": decided / n if n else float("nan"),
        "confident_wrong_rate": wrong / decided if decided else 0.0,
        "unknown_trials": unk,
        "median_spectra_to_decide": float(np.median(steps)) if steps else None,
    }


def _fold_decisions(m: str, est, F: np.ndarray, K: int) -> np.ndarray:
    """Decision scores (n, K) of a fold's estimator, which may lack some classes (a class
    with all its objects in the fold's validation part): those get a score far below every
    other, so calibrated they have probability ~0 (the fold's model cannot name them)."""
    present = np.asarray(est.classes_, dtype=np.int64)
    if present.size == K:
        return Decision(m, compile_estimator(m, est, K), K)(F)
    if present.size < 2:
        out = np.full((F.shape[0], K), -50.0)
        out[:, present] = 0.0
        return out
    remap = np.searchsorted(present, present)  # 0..p-1: compile as a p-class problem
    est.classes_ = remap
    D = Decision(m, compile_estimator(m, est, present.size), present.size)(F)
    est.classes_ = present
    out = np.full((F.shape[0], K), float(D.min()) - 50.0)
    out[:, present] = D
    return out


# ----------------------------------------------------------------------------- train
def train(
    dataset: Dataset,
    config: TrainingConfig | None = None,
    *,
    progress: Callable[[float, str], None] | None = None,
    cancel: threading.Event | None = None,
    on_fit: Callable[[str, dict], None] | None = None,
) -> TrainingResult:
    """Grid-search, refit and evaluate every configured estimator (module docstring).

    ``progress(fraction 0..1, message)`` is called from worker threads as work completes.
    ``on_fit(kind, info)`` reports results as they are known, from a worker thread:
    ``("cv", {"model", "components", "accuracy"})`` when every fold of a grid cell is
    done (``accuracy``: the best mean CV accuracy of ``model`` at ``components`` so far,
    0..1, a point of ``TrainingResult.curves``), and ``("row", {"row": ResultRow})`` when a
    model is refitted and tested (a row of ``TrainingResult.table``).
    Setting ``cancel`` makes :func:`train` raise :class:`TrainingCancelled` within about a
    second. Bad data or settings raise :class:`TrainingError`.
    """
    from threadpoolctl import threadpool_limits

    # one BLAS thread: the matrices are small, and threaded BLAS on a busy machine spins
    # (the eigendecompositions of the NMF compression took seconds instead of ms)
    with threadpool_limits(limits=1, user_api="blas"):
        return _train(dataset, config, progress, cancel, on_fit)


def _train(dataset, config, progress, cancel, on_fit=None) -> TrainingResult:
    t_start = time.perf_counter()
    config = config or TrainingConfig()
    config.validate()
    cancel = cancel or threading.Event()

    def check():
        if cancel.is_set():
            raise TrainingCancelled("training cancelled")

    X, y_str = dataset.X, dataset.y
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
    split, units, notes = resolve_split(config.split, dataset)
    if split == "trial":
        per_class = {c: np.unique(units[y_str == c]).size for c in classes}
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
    comps = sorted({int(k) for k in config.components})

    tr, te = split_indices(y, units, split, config.test_size, config.seed)
    counts = np.bincount(y[tr], minlength=K)
    if counts.min() > 0 and counts.max() <= BALANCED_WITHIN * counts.min():
        # "balanced" weights equal 1 on balanced classes: the same fits twice
        own = config.grids or {}
        for m, grid in grids.items():
            if "class_weight" in grid and "class_weight" not in own.get(m, {}):
                grids[m] = {**grid, "class_weight": [None]}
    plists = {m: param_list(grids[m]) for m in config.models}
    missing = sorted(set(range(K)) - set(y[tr].tolist()))
    if missing:
        raise TrainingError(
            f"class {classes[missing[0]]!r} has no spectra in the training "
            "split: record more of it."
        )
    check()
    base_chain = config.chain or ChainConfig()
    nmf_models = [m for m in config.models if m in NMF_MODELS]
    direct_models = [m for m in config.models if m in DIRECT_MODELS]
    preps = list(dict.fromkeys(config.preprocessings))
    if not nmf_models:
        preps = []
    needed = set(preps) | {DIRECT_MODELS[m] for m in direct_models}
    if config.baselines:
        needed |= {b[1] for b in BASELINES.values()}
    chains, Zs = {}, {}
    for prep in sorted(needed, key=list(PREPROCESSINGS).index):
        try:
            chains[prep] = base_chain.variant(prep).fit(X[tr], dataset.wavelengths)
        except ChainError as err:
            raise TrainingError(str(err)) from None
        Zs[prep] = chains[prep].transform(X)
    ytr, gtr = y[tr], units[tr]
    trials_tr = dataset.groups[tr]
    n_out = min(c.n_out for c in chains.values())
    max_k = min(n_out, tr.size - 1)
    if comps and max(comps) > max_k:
        dropped = [k for k in comps if k > max_k]
        comps = [k for k in comps if k <= max_k]
        notes.append(f"skipped NMF sizes {dropped}: at most {max_k} for this data.")
        if not comps and nmf_models:
            raise TrainingError("too few spectra or wavelengths for any NMF size.")
    folds = cv_folds(ytr, gtr, split, config.folds, config.seed)
    # The open set's thresholds come from held-out trials (objects): spectra of a trial
    # seen in training would set them far too tight, so without two of every class there
    # is no "unknown" outcome.
    calibrate_open = split == "spectrum" or folds_are_grouped(folds, gtr)
    if not calibrate_open:
        notes.append(
            f"model selection by single spectra and no 'unknown' outcome: too few {split}s "
            f"per class in the training part to hold one out (the test is still on held-out "
            f"{split}s)."
        )
    thinned = [thin_rows(a, ytr, config.search_max_rows) for a, _ in folds]

    n_final = len(config.models) * (len(folds) + 3) + 6
    if config.baselines:
        n_final += len(BASELINES)
    # the search is ~90 % of the work on the bar; refits, calibration and tests the rest
    search_share = 0.9
    prog = _Progress(progress, n_final / (1.0 - search_share))
    prog.step(0.0, "preparing")
    rank = min(60, (max(comps) if comps else 10) + 25)
    compressed: dict[tuple[str, int], Compressed] = {}
    compressed_lock = threading.Lock()

    def compressed_for(prep: str, f: int) -> Compressed:
        with compressed_lock:
            key = (prep, f)
            if key not in compressed:
                a = folds[f][0]
                compressed[key] = Compressed(
                    np.maximum(Zs[prep][tr][a], 0.0),
                    rank=rank,
                    max_rows=config.nmf_max_rows,
                    seed=config.seed,
                )
            return compressed[key]

    def on_cancel():
        raise TrainingCancelled("training cancelled")

    def search_progress(frac: float, message: str) -> None:
        if progress is not None:
            with prog.lock:
                prog.done = frac * search_share * prog.total
            progress(min(1.0, frac * search_share), message)

    import warnings

    from sklearn.exceptions import ConvergenceWarning

    from spectrogui.core.model.cluster import open_client

    Z_train = {p: Zs[p][tr] for p in sorted(set(preps) | {DIRECT_MODELS[m] for m in direct_models})}
    with open_client(config.cluster, config.n_jobs) as client:
        try:
            with warnings.catch_warnings():  # once here: worker threads must not touch filters
                warnings.simplefilter("ignore", ConvergenceWarning)
                warnings.simplefilter("ignore", UserWarning)
                warnings.simplefilter("ignore", RuntimeWarning)
                found = run_sweep(
                    Z_train,
                    ytr,
                    folds,
                    models=list(config.models),
                    plists=plists,
                    preps=preps,
                    comps=comps,
                    compressed=compressed_for,
                    search=config.search,
                    max_rows=config.search_max_rows,
                    factor=config.halving_factor,
                    min_rows=config.halving_min_rows,
                    n_jobs=config.n_jobs,
                    seed=config.seed,
                    nmf_max_iter=config.nmf_max_iter,
                    nystroem_above=config.nystroem_above,
                    client=client,
                    progress=search_progress,
                    cancel=cancel,
                    on_curve=None
                    if on_fit is None
                    else lambda m, k, acc: on_fit(
                        "cv", {"model": m, "components": k, "accuracy": acc}
                    ),
                )
        except SweepCancelled:
            raise TrainingCancelled("training cancelled") from None
    check()
    H_cache, curves, best_cfg = found.H, found.curves, found.best
    notes.append(
        f"search: {config.search}, {found.fits} fits in "
        + ", ".join(f"{r['candidates']} x {r['folds']} folds x {r['rows']}" for r in found.rungs)
        + (f" on {found.workers} Dask workers" if client is not None else "")
    )

    # -- refit, calibrate, test --------------------------------------------------------
    full_H: dict[tuple[str, int], np.ndarray] = {}
    full_lock = threading.Lock()  # refits run on threads: one NMF per (prep, k)

    def full_projection(prep: str, k: int) -> tuple[np.ndarray, np.ndarray]:
        if k == 0:
            H = np.eye(chains[prep].n_out)
            return H, H
        with full_lock:
            if (prep, k) not in full_H:
                comp = Compressed(
                    np.maximum(Zs[prep][tr], 0.0),
                    rank=rank,
                    max_rows=config.nmf_max_rows,
                    seed=config.seed,
                )
                full_H[(prep, k)] = fit_nmf(
                    comp,
                    k,
                    max_iter=config.nmf_max_iter,
                    seed=config.seed,
                    cancel=cancel,
                    on_cancel=on_cancel,
                )
        H = full_H[(prep, k)]
        return H, ls_projection(H)

    settings = config.to_dict()
    settings.update(
        {
            "split": split,
            "n_train": int(tr.size),
            "n_test": int(te.size),
            "n_folds": len(folds),
            "classes": classes,
        }
    )
    data_hash = dataset.fingerprint()
    train_rows = np.sort(row_hashes(X[tr]))
    prior = _class_prior(ytr, K)
    from spectrogui.core.model.model_file import model_bytes

    def build(m: str, prep: str, k: int, params: dict, with_oof: bool) -> TrainedModel:
        """Refit ``m`` on the training split; with ``with_oof`` its temperature, open-set
        threshold and temper come from out-of-fold runs, else defaults (baselines)."""
        D_oof, y_oof, g_oof, d_oof, r_oof = [], [], [], [], []
        Ztr = Zs[prep][tr]
        if with_oof:
            for f, (_a, v) in enumerate(folds):
                check()
                Hf = H_cache.get((prep, f, k))
                A = Hf if k == 0 else ls_projection(Hf)
                Fa = Ztr[thinned[f]] @ A.T
                mu_f, sd_f = _standardise(Fa)
                est_f = fit_quietly(
                    make_estimator(m, params, config.seed),
                    (Fa - mu_f) / sd_f,
                    ytr[thinned[f]],
                    guard=False,
                )
                prog.step(1.0, f"calibrating {m}")
                present = np.zeros(K, bool)
                present[np.unique(ytr[thinned[f]])] = True
                Fv = (Ztr[v] @ A.T - mu_f) / sd_f
                os_f = OpenSet.fit((Fa - mu_f) / sd_f, ytr[thinned[f]], K)
                d_oof.append(os_f.nearest(Fv))
                if k:
                    r_oof.append(relative_residual(Ztr[v], Hf, A))
                D_oof.append(_fold_decisions(m, est_f, Fv, K))
                y_oof.append(np.where(present[ytr[v]], ytr[v], -1))
                g_oof.append(trials_tr[v])
        H, A = full_projection(prep, k)
        F = Ztr @ A.T
        mu, sd = _standardise(F)
        Fs = (F - mu) / sd
        est = fit_quietly(make_estimator(m, params, config.seed), Fs, ytr, guard=False)
        arrays = compile_estimator(m, est, K)
        temper = 1.0
        if D_oof:
            Dc, yc, gc = np.concatenate(D_oof), np.concatenate(y_oof), np.concatenate(g_oof)
            ok = yc >= 0  # rows whose class the fold's model knew
            calib = Softmax.fit(Dc[ok], yc[ok], K)
            Pc = calib(Dc)
        else:
            calib = Softmax.fit(Decision(m, arrays, K)(Fs), ytr, K)
        openset = OpenSet.fit(Fs, ytr, K)
        if d_oof:
            dc = np.concatenate(d_oof)
            rejected = np.zeros(dc.shape[0], dtype=bool)
            if calibrate_open:
                openset.threshold = calibrate_threshold(dc[ok])
                rejected = dc > openset.threshold
            if r_oof and calibrate_open:
                rc = np.concatenate(r_oof)
                openset.residual_threshold = calibrate_threshold(rc[ok])
                rejected |= rc > openset.residual_threshold
            seqs, masks = [], []
            for g in np.unique(gc[ok]):
                r = np.flatnonzero((gc == g) & ok)
                seqs.append((Pc[r], yc[r]))
                masks.append(rejected[r])
            temper = fit_temper(
                seqs,
                prior,
                kappa=config.kappa,
                max_wrong=config.max_confident_wrong,
                unknown=masks,
            )
        chain = chains[prep]
        return TrainedModel(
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
            settings={**settings, "preprocessing": prep},
            data_sha256=data_hash,
            openset=openset if with_oof else None,
            class_prior=prior,
            temper=temper,
            train_rows=train_rows,
        )

    def score(model: TrainedModel) -> dict[str, Any]:
        p_tr = model.predict_proba(X[tr]).argmax(axis=1)
        out: dict[str, Any] = {"train_accuracy": float(np.mean(p_tr == ytr))}
        if te.size:
            P = model.predict_proba(X[te])
            pred = P.argmax(axis=1)
            unk = model.unknown(X[te])
            out["test_accuracy"] = float(np.mean(pred == y[te]))
            out["test_macro_f1"] = _macro_f1(y[te], pred, K)
            out["ece"], out["reliability"] = _top_label_ece(P, y[te])
            out["unknown_rate"] = float(unk.mean())
            out.update(
                trial_outcomes(
                    P,
                    y[te],
                    dataset.groups[te],
                    prior=model.class_prior,
                    temper=model.temper,
                    kappa=config.kappa,
                    unknown=unk,
                )
            )
        else:
            out.update(test_accuracy=float("nan"), test_macro_f1=float("nan"))
        return out

    def refit(m: str) -> tuple[TrainedModel, dict[str, Any]]:
        prep, k, pi, _cv = best_cfg[m]
        check()
        model = build(m, prep, k, plists[m][pi], with_oof=True)
        prog.step(1.0, f"refitting {m}")
        sc = score(model)
        prog.step(1.0, f"testing {m}")
        return model, sc

    def baseline(name: str) -> float:
        m, prep, k, params = BASELINES[name]
        check()
        k = min(k, max_k) if k else 0
        bm = build(m, prep, k, params, with_oof=False)
        pred = bm.predict_proba(X[te]).argmax(axis=1)
        prog.step(1.0, f"baseline {name}")
        return float(np.mean(pred == y[te]))

    # refits, calibrations and baselines in parallel (the slowest, the MLP, first)
    jobs = [("model", m) for m in sorted(config.models, key=lambda m: m != "mlp")]
    if config.baselines and te.size:
        jobs += [("baseline", name) for name in BASELINES]

    def run_job(job):
        kind, name = job
        return refit(name) if kind == "model" else baseline(name)

    with warnings.catch_warnings():  # once here: worker threads must not touch filters
        warnings.simplefilter("ignore", ConvergenceWarning)
        warnings.simplefilter("ignore", UserWarning)
        warnings.simplefilter("ignore", RuntimeWarning)
        if max(1, int(config.n_jobs)) == 1:
            done = {job: run_job(job) for job in jobs}
        else:
            with ThreadPoolExecutor(int(config.n_jobs), thread_name_prefix="train-fit") as pool:
                futs = {job: pool.submit(run_job, job) for job in jobs}
                try:
                    done = {job: fut.result() for job, fut in futs.items()}
                except BaseException:
                    cancel.set()  # stop the other fits quickly
                    raise
    check()

    models: dict[str, TrainedModel] = {}
    rows: dict[str, ResultRow] = {}
    extra: dict[str, dict[str, Any]] = {}
    for m in config.models:
        prep, k, pi, cv_acc = best_cfg[m]
        params = plists[m][pi]
        model, sc = done[("model", m)]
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
            "components": k,
            "preprocessing": prep,
            "params": params,
            "inference_us": latency,
            **{key: v for key, v in sc.items() if key != "reliability"},
        }
        model._model_id = None
        size = len(model_bytes(model))
        rows[m] = ResultRow(
            model=m,
            components=k,
            params=params,
            cv_accuracy=cv_acc,
            train_accuracy=sc["train_accuracy"],
            test_accuracy=sc["test_accuracy"],
            test_macro_f1=sc["test_macro_f1"],
            size_bytes=size,
            inference_us=latency,
            preprocessing=prep,
        )
        model.metrics["size_bytes"] = size
        model._model_id = None
        models[m] = model
        extra[m] = sc
        prog.step(1.0, f"{m} done")
        if on_fit is not None:
            on_fit("row", {"row": rows[m]})

    baselines: dict[str, float] = {
        name: done[(kind, name)] for kind, name in jobs if kind == "baseline"
    }

    table = [rows[m] for m in config.models]
    # by CV accuracy alone (ties: the first in Table I order): the test split never chooses
    best = max(table, key=lambda r: r.cv_accuracy)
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
    sc = extra[best.model]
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
        split=split,
        n_train=int(tr.size),
        n_test=int(te.size),
        seconds=time.perf_counter() - t_start,
        notes=notes + list(dataset.notes),
        baselines=baselines,
        ece=sc.get("ece", float("nan")),
        reliability=sc.get("reliability", []),
        confident_wrong_rate=sc.get("confident_wrong_rate", float("nan")),
        decision_accuracy=sc.get("decision_accuracy", float("nan")),
        decision_rate=sc.get("decision_rate", float("nan")),
        unknown_rate=sc.get("unknown_rate", float("nan")),
        held_out_trials=int(sc.get("trials", 0)),
        decided_trials=int(sc.get("decided", 0)),
    )
