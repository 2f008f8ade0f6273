"""The grid search of :func:`~.training.train`: which (preprocessing, NMF size, estimator,
hyperparameters) each estimator should use, judged by grouped k-fold CV accuracy.

A *candidate* is ``(model, preprocessing, components k, parameter index)``; a *cell* is
``(preprocessing, fold, k)``: the NMF of the fold's training part with ``k`` components
(fitted once, shared by every estimator and every rung) and the standardised features of
the fold's training and validation spectra. Two strategies (``TrainingConfig.search``):

* ``"exhaustive"``: every candidate on every fold, fitted on ``search_max_rows`` spectra of
  the fold (the reference grid).
* ``"halving"`` (default): successive halving. Rung ``r`` fits the surviving candidates on
  ``rows_r`` spectra of the first ``folds_r`` folds and scores them on as many of the
  fold's validation spectra (rows and folds grow by the factor ``halving_factor`` rung by
  rung, the last rung is the exhaustive grid's: all folds, ``search_max_rows``, every
  validation spectrum; scoring a 320-spectrum fit on 1,700 validation spectra cost more
  than the fit); after each rung only the best ``1/halving_factor`` of every
  estimator's candidates go on, so hopeless cells (too few components, a C far off) cost
  a few small fits instead of five full ones. Within a cell the work is shared:
  logistic regressions are warm-started along increasing C, the RBF SVMs of one gamma
  share one precomputed Gram matrix (``SVC(kernel="precomputed")``) over every C, and for
  more than ``nystroem_above`` fitting spectra the RBF SVMs are ranked on a Nystroem
  approximation of the kernel (a linear SVM on ``nystroem_components`` kernel features)
  instead of the exact kernel.

Cells run on ``n_jobs`` threads (scikit-learn's solvers release the GIL, so both cores
work), or on a Dask cluster through joblib's dask backend (``TrainingConfig.cluster``; the
training data is scattered to the workers once per sweep). The chosen configuration per
estimator is the best mean CV accuracy of the last rung (ties: fewer components, earlier
grid entry), so the exhaustive strategy picks exactly what the grid search always did.
"""

from __future__ import annotations

import itertools
import math
import threading
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from spectrogui.core.model.estimators import DIRECT_MODELS, make_estimator
from spectrogui.core.model.nmf import Compressed, fit_nmf, ls_projection

__all__ = ["SEARCHES", "Rung", "SweepResult", "plan_rungs", "run_sweep", "thin_rows"]

#: Search strategies of :func:`run_sweep` (``TrainingConfig.search``).
SEARCHES = ("halving", "exhaustive")


class SweepCancelled(Exception):
    """The sweep's cancel event was set (train() turns this into TrainingCancelled)."""


@dataclass(frozen=True)
class Rung:
    """One round of the search: fits on ``rows`` spectra of each of the first ``folds``
    folds."""

    rows: int
    folds: int


@dataclass
class SweepResult:
    """What the search found.

    ``best``: per model ``(preprocessing, k, parameter index, mean CV accuracy)`` (k = 0:
    the chain's bins). ``curves``: per model ``{k: best CV accuracy at k}`` (from the
    deepest rung each k reached). ``H``: NMF components per ``(preprocessing, fold, k)``
    (the identity for k = 0). ``rungs``: per rung ``rows``, ``folds``, ``candidates``,
    ``fits``, ``validation`` (validation spectra per fold, at most), ``seconds``.
    ``fits``: estimator fits in all.
    """

    best: dict[str, tuple[str, int, int, float]]
    curves: dict[str, dict[int, float]]
    H: dict[tuple[str, int, int], np.ndarray]
    rungs: list[dict[str, Any]] = field(default_factory=list)
    fits: int = 0
    workers: int = 1


# ----------------------------------------------------------------------------- rows
def thin_rows(rows: np.ndarray, y: np.ndarray, max_rows: int | None) -> np.ndarray:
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


def plan_rungs(
    search: str, max_rows: int, n_folds: int, n_classes: int, factor: float, min_rows=None
) -> list[Rung]:
    """The rungs of ``search`` for folds of at most ``max_rows`` fitting spectra.

    Halving: rows grow geometrically from ``min_rows`` (default 10 per class, at least 100)
    to ``max_rows`` by about ``factor`` per rung; folds from 2 to ``n_folds``. The last
    rung is always ``Rung(max_rows, n_folds)`` (the exhaustive grid's only rung)."""
    last = Rung(int(max_rows), int(n_folds))
    if search == "exhaustive":
        return [last]
    lo = int(min_rows) if min_rows else max(100, 10 * int(n_classes))
    if max_rows <= lo * 1.5:
        return [last]
    n = 1 + math.ceil(math.log(max_rows / lo) / math.log(max(factor, 1.5)) - 1e-9)
    out = []
    for i in range(n - 1):
        rows = int(round(lo * (max_rows / lo) ** (i / (n - 1))))
        folds = min(n_folds, max(2, int(round(n_folds * (i + 1) / n))))
        out.append(Rung(rows, folds))
    return [*out, last]


# ----------------------------------------------------------------------------- one cell
def _accuracy(pred: np.ndarray, y: np.ndarray) -> float:
    return float(np.mean(pred == y))


def _rbf_gram(A: np.ndarray, B: np.ndarray, gamma: float) -> np.ndarray:
    d2 = np.einsum("ij,ij->i", A, A)[:, None] - 2.0 * (A @ B.T) + np.einsum("ij,ij->i", B, B)
    np.maximum(d2, 0.0, out=d2)
    d2 *= -gamma
    return np.exp(d2, out=d2)


def fit_cell(
    Z: np.ndarray,
    y: np.ndarray,
    fit_rows: np.ndarray,
    val_rows: np.ndarray,
    k: int,
    H: np.ndarray | None,
    compressed: Compressed | None,
    candidates: list[tuple[str, int, dict]],
    options: dict[str, Any],
    cancel: threading.Event | None = None,
) -> tuple[np.ndarray, dict[tuple[str, int], float], int]:
    """Validation accuracy of every ``(model, parameter index, params)`` candidate on one
    cell. ``Z (n, n_bins)``: the chain's output of the training split; ``y (n,)``: integer
    labels; ``fit_rows``/``val_rows``: indices into them. ``H``: the cell's NMF components,
    or None to fit them (``k`` components) on ``compressed``; ``k = 0``: the bins
    themselves. Returns ``(H, {(model, parameter index): accuracy}, fits)``.

    A module-level function of plain arrays, so a Dask worker can run it; ``options``:
    ``seed``, ``nmf_max_iter``, ``shared`` (warm starts and shared Gram matrices),
    ``nystroem_above``, ``nystroem_components``, ``quiet`` (silence convergence warnings
    here: set in worker processes, whose warnings filters the caller cannot reach).
    """
    if options.get("quiet"):
        from sklearn.exceptions import ConvergenceWarning

        warnings.filterwarnings("ignore", category=ConvergenceWarning)
        warnings.filterwarnings("ignore", category=UserWarning)
        warnings.filterwarnings("ignore", category=RuntimeWarning)
    seed = int(options.get("seed", 0))

    def check() -> None:
        if cancel is not None and cancel.is_set():
            raise SweepCancelled()

    def raise_cancel() -> None:
        raise SweepCancelled()

    check()
    if k == 0:
        H = np.eye(Z.shape[1])
        Fa, Fv = Z[fit_rows], Z[val_rows]
    else:
        if H is None:
            H = fit_nmf(
                compressed,
                k,
                max_iter=int(options.get("nmf_max_iter", 200)),
                seed=seed,
                cancel=cancel,
                on_cancel=raise_cancel,
            )
        A = ls_projection(H)
        Fa, Fv = Z[fit_rows] @ A.T, Z[val_rows] @ A.T
    mu = Fa.mean(axis=0)
    sd = Fa.std(axis=0)
    sd[sd < 1e-12] = 1.0
    Fa = (Fa - mu) / sd
    Fv = (Fv - mu) / sd
    ya, yv = y[fit_rows], y[val_rows]
    shared = bool(options.get("shared", True))
    scores: dict[tuple[str, int], float] = {}
    fits = 0
    by_model: dict[str, list[tuple[int, dict]]] = {}
    for m, pi, params in candidates:
        by_model.setdefault(m, []).append((pi, params))
    for m, items in by_model.items():
        if shared and m in ("logistic", "snv_logistic"):
            # warm start along increasing C: each solve starts from the last solution
            est = None
            for pi, params in sorted(items, key=lambda t: float(t[1].get("C", 1.0))):
                check()
                if est is None:
                    est = make_estimator(m, params, seed)
                    est.set_params(warm_start=True)
                else:
                    est.set_params(C=float(params.get("C", 1.0)))
                est.fit(Fa, ya)
                scores[(m, pi)] = _accuracy(est.predict(Fv), yv)
                fits += 1
        elif shared and m == "rbf_svm":
            scores_rbf, n = _rbf_cell(Fa, ya, Fv, yv, items, options, check)
            scores.update({(m, pi): s for pi, s in scores_rbf.items()})
            fits += n
        else:
            for pi, params in items:
                check()
                est = make_estimator(m, params, seed).fit(Fa, ya)
                scores[(m, pi)] = _accuracy(est.predict(Fv), yv)
                fits += 1
    return H, scores, fits


def _rbf_cell(Fa, ya, Fv, yv, items, options, check) -> tuple[dict[int, float], int]:
    """RBF SVM candidates of one cell: one Gram matrix per gamma shared by every C, or a
    Nystroem kernel approximation for many fitting spectra."""
    from sklearn.svm import SVC, LinearSVC

    seed = int(options.get("seed", 0))
    out: dict[int, float] = {}
    by_gamma: dict[float, list[tuple[int, dict]]] = {}
    for pi, params in items:
        by_gamma.setdefault(float(params.get("gamma", 0.1)), []).append((pi, params))
    nystroem = Fa.shape[0] > int(options.get("nystroem_above", 4000))
    for gamma, group in by_gamma.items():
        check()
        if nystroem:
            from sklearn.kernel_approximation import Nystroem

            n_comp = min(int(options.get("nystroem_components", 400)), Fa.shape[0])
            ny = Nystroem(gamma=gamma, n_components=n_comp, random_state=seed).fit(Fa)
            Pa, Pv = ny.transform(Fa), ny.transform(Fv)
            for pi, params in group:
                check()
                est = LinearSVC(C=float(params.get("C", 1.0)), dual=False, tol=1e-3)
                est.fit(Pa, ya)
                out[pi] = _accuracy(est.predict(Pv), yv)
            continue
        Ka = _rbf_gram(Fa, Fa, gamma)
        Kv = _rbf_gram(Fv, Fa, gamma)
        for pi, params in group:
            check()
            est = SVC(
                C=float(params.get("C", 1.0)),
                kernel="precomputed",
                decision_function_shape="ovo",
                cache_size=500,
                tol=1e-3,
            )
            est.fit(Ka, ya)
            out[pi] = _accuracy(est.predict(Kv), yv)
    return out, len(items)


# ----------------------------------------------------------------------------- sweep
def run_sweep(
    Zs: dict[str, np.ndarray],
    y: np.ndarray,
    folds: list[tuple[np.ndarray, np.ndarray]],
    *,
    models: list[str],
    plists: dict[str, list[dict]],
    preps: list[str],
    comps: list[int],
    compressed: Callable[[str, int], Compressed],
    search: str = "halving",
    max_rows: int | None = 2000,
    factor: float = 3.0,
    min_rows: int | None = None,
    n_jobs: int = 2,
    seed: int = 0,
    nmf_max_iter: int = 200,
    nystroem_above: int = 4000,
    nystroem_components: int = 400,
    client=None,
    progress: Callable[[float, str], None] | None = None,
    cancel: threading.Event | None = None,
    on_curve: Callable[[str, int, float], None] | None = None,
) -> SweepResult:
    """Search every model's grid (module docstring).

    ``Zs``: the chain's output of the training split per preprocessing ``(n, n_bins)``;
    ``y (n,)``: integer labels; ``folds``: CV ``(train, validation)`` row indices into
    them. NMF models search ``preps`` x ``comps``; :data:`~.estimators.DIRECT_MODELS`
    their own preprocessing with k = 0. ``compressed(prep, fold)``: the fold's
    :class:`~.nmf.Compressed` training data. ``client``: a ``distributed.Client`` to run
    the cells on (else ``n_jobs`` threads). ``progress(fraction of the search, message)``
    is called on the calling thread as cells finish. ``on_curve(model, k, accuracy)``, on
    the calling thread after each rung, gives the curve points that rung measured (a later
    rung's point replaces an earlier one: the last report of each is the final curve).
    Raises :class:`SweepCancelled` when ``cancel`` is set.
    """
    cancel = cancel or threading.Event()
    K = int(np.unique(y).size)
    fits_rows = [thin_rows(a, y, max_rows) for a, _v in folds]
    rows_max = max(int(r.size) for r in fits_rows)
    rungs = plan_rungs(search, rows_max, len(folds), K, factor, min_rows)
    shared = search != "exhaustive"
    options = {
        "seed": seed,
        "nmf_max_iter": nmf_max_iter,
        "shared": shared,
        "nystroem_above": nystroem_above,
        "nystroem_components": nystroem_components,
        "quiet": client is not None,
    }
    cands: list[tuple[str, str, int, int]] = []  # (model, prep, k, parameter index)
    for m in models:
        cells = (
            [(DIRECT_MODELS[m], 0)]
            if m in DIRECT_MODELS
            else [(p, k) for p in preps for k in comps]
        )
        for p, k in cells:
            cands += [(m, p, k, pi) for pi in range(len(plists[m]))]
    # how many candidates each rung keeps (known in advance: the progress bar's total)
    counts = {m: sum(1 for c in cands if c[0] == m) for m in models}
    plan = []
    for i in range(len(rungs)):
        plan.append(dict(counts))
        if i < len(rungs) - 1:
            counts = {m: max(min(n, 2), math.ceil(n / factor)) for m, n in counts.items()}
    cost = [sum(c.values()) * r.folds * (r.rows / rows_max) for c, r in zip(plan, rungs)]
    total_cost = max(sum(cost), 1e-9)
    done_cost = 0.0

    H: dict[tuple[str, int, int], np.ndarray] = {}
    alive = list(cands)
    deepest: dict[tuple[str, str, int, int], float] = {}
    reached: dict[tuple[str, str, int, int], int] = {}
    summary: list[dict[str, Any]] = []
    n_fits = 0
    mapper = _Mapper(client, n_jobs, Zs, y, cancel)
    try:
        for ri, rung in enumerate(rungs):
            t0 = time.perf_counter()
            rows_f = [thin_rows(fits_rows[f], y, rung.rows) for f in range(rung.folds)]
            last_rung = ri == len(rungs) - 1
            val_f = [
                folds[f][1] if last_rung else thin_rows(folds[f][1], y, rung.rows)
                for f in range(rung.folds)
            ]
            cells: dict[tuple[str, int, int], list[tuple[str, int, dict]]] = {}
            for m, p, k, pi in alive:
                for f in range(rung.folds):
                    cells.setdefault((p, f, k), []).append((m, pi, plists[m][pi]))
            order = sorted(cells, key=lambda c: (-len(cells[c]) * (c[2] + 5), c))
            jobs = []
            for p, f, k in order:
                h = H.get((p, f, k))
                comp = mapper.compressed(compressed, p, f) if (k and h is None) else None
                jobs.append(((p, f, k), (p, rows_f[f], val_f[f], k, h, comp, cells[(p, f, k)])))
            scores: dict[tuple[str, str, int, int], list[float]] = {}
            unit = rung.rows / rows_max
            n_done = 0
            for key, (h, sc, nf) in mapper.map(jobs, options):
                p, f, k = key
                H[key] = h
                n_fits += nf
                for (m, pi), s in sc.items():
                    scores.setdefault((m, p, k, pi), []).append(s)
                n_done += 1
                done_cost += len(sc) * unit
                if progress is not None:
                    where = f" on {mapper.workers} workers" if client is not None else ""
                    progress(
                        min(1.0, done_cost / total_cost),
                        f"search rung {ri + 1}/{len(rungs)}: {n_done}/{len(jobs)} cells{where}",
                    )
            mean = {c: float(np.mean(s)) for c, s in scores.items()}
            deepest.update(mean)
            reached.update({c: ri for c in mean})
            if on_curve is not None:
                points: dict[tuple[str, int], float] = {}
                for (m, _p, k, _pi), acc in mean.items():
                    if k:
                        points[(m, k)] = max(points.get((m, k), -1.0), acc)
                for (m, k), acc in sorted(points.items()):
                    on_curve(m, k, acc)
            summary.append(
                {
                    "rows": rung.rows,
                    "folds": rung.folds,
                    "candidates": len(alive),
                    "fits": int(sum(len(v) for v in cells.values())),
                    "validation": int(max(v.size for v in val_f)),
                    "seconds": round(time.perf_counter() - t0, 2),
                }
            )
            if ri < len(rungs) - 1:
                nxt = plan[ri + 1]
                keep = []
                for m in models:
                    mine = [c for c in alive if c[0] == m]
                    mine.sort(key=lambda c: (-mean[c], c[2], c[1], c[3]))
                    keep += mine[: nxt[m]]
                alive = keep
    finally:
        mapper.close()

    final = {c: deepest[c] for c in alive}
    best: dict[str, tuple[str, int, int, float]] = {}
    for m in models:
        mine = sorted((c for c in final if c[0] == m), key=lambda c: (c[1], c[2], c[3]))
        # the first maximum in (preprocessing, k, parameter) order: exhaustive == the grid
        for c in mine:
            if m not in best or final[c] > best[m][3] + 1e-12:
                best[m] = (c[1], c[2], c[3], final[c])
    curves: dict[str, dict[int, float]] = {m: {} for m in models}
    depth: dict[tuple[str, int], int] = {}
    for c, d in reached.items():  # deepest rung each (model, k) reached, best accuracy there
        m, _p, k, _pi = c
        if not k:
            continue
        if (m, k) not in depth or d > depth[(m, k)]:
            depth[(m, k)] = d
            curves[m][k] = deepest[c]
        elif d == depth[(m, k)]:
            curves[m][k] = max(curves[m][k], deepest[c])
    for m in models:
        curves[m] = dict(sorted(curves[m].items()))
    return SweepResult(
        best=best, curves=curves, H=H, rungs=summary, fits=n_fits, workers=mapper.workers
    )


class _Mapper:
    """Runs cells on threads or on a Dask cluster, yielding results as they finish."""

    def __init__(self, client, n_jobs: int, Zs, y, cancel: threading.Event) -> None:
        self.client = client
        self.n_jobs = max(1, int(n_jobs))
        self.Zs = Zs
        self.y = y
        self.cancel = cancel
        self.workers = self.n_jobs
        self._ctx = None
        self._parts: dict[tuple[str, int], tuple] = {}
        if client is not None:
            from joblib import parallel_config

            self.workers = max(1, len(client.scheduler_info().get("workers", {})))
            # the training data goes to the workers once; cells refer to it by future
            self._ctx = parallel_config(
                backend="dask", scatter=[*Zs.values(), y], wait_for_workers_timeout=30
            )
            self._ctx.__enter__()

    def map(self, jobs, options):
        """Yield ``(key, fit_cell(...))`` for every ``(key, args)`` of ``jobs``."""
        if self.client is not None:
            yield from self._on_cluster(jobs, options)
            return

        def call(key, p, fit_rows, val_rows, k, h, comp, cands):
            return key, fit_cell(
                self.Zs[p], self.y, fit_rows, val_rows, k, h, comp, cands, options, self.cancel
            )

        if self.n_jobs > 1:
            yield from self._on_threads(jobs, call)
            return
        for key, a in jobs:
            if self.cancel.is_set():
                raise SweepCancelled()
            yield call(key, *a)

    def _on_cluster(self, jobs, options):
        """The cells on the Dask cluster through joblib, yielded as they finish (no cancel
        event reaches the workers: a cancel ends the sweep at the next result)."""
        from joblib import Parallel, delayed

        par = Parallel(n_jobs=-1, return_as="generator_unordered")
        gen = par(
            delayed(_remote_cell)(key, self.Zs[a[0]], self.y, *a[1:], options) for key, a in jobs
        )
        try:
            for out in gen:
                if self.cancel.is_set():
                    raise SweepCancelled()
                yield out
        finally:
            gen.close()

    def _on_threads(self, jobs, call):
        """``call(key, *args)`` of every job on ``n_jobs`` threads, at most that many at a
        time (big cells first, as ordered), yielded as they finish. However the caller
        leaves (done, an error, cancelled, the generator closed), no cell outlives this
        generator: the running ones are told to stop (the cancel event, checked between
        fits) and waited for, so nothing they do lands after :func:`run_sweep` returned
        (a fit's warning after the caller's warning filters are gone)."""
        from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait

        queue = iter(jobs)
        pool = ThreadPoolExecutor(self.n_jobs, thread_name_prefix="train-sweep")
        running = {pool.submit(call, key, *a) for key, a in itertools.islice(queue, self.n_jobs)}
        finished = False
        try:
            while running:
                done, running = wait(running, return_when=FIRST_COMPLETED)
                for fut in done:
                    out = fut.result()  # a cell's error (or SweepCancelled) ends the sweep
                    if self.cancel.is_set():
                        raise SweepCancelled()
                    nxt = next(queue, None)
                    if nxt is not None:
                        running.add(pool.submit(call, nxt[0], *nxt[1]))
                    yield out
            finished = True
        finally:
            if not finished:
                self.cancel.set()  # the running cells stop at their next check
            pool.shutdown(wait=True, cancel_futures=True)

    def compressed(self, make, prep: str, fold: int):
        """The fold's Compressed data as a cell argument: the object itself for threads;
        for Dask its arrays in one tuple (made once, so joblib scatters it once)."""
        comp = make(prep, fold)
        if self.client is None:
            return comp
        key = (prep, fold)
        if key not in self._parts:
            self._parts[key] = (comp.X, comp.V, comp.Y, comp.norm2)
        return self._parts[key]

    def close(self) -> None:
        if self._ctx is not None:
            self._ctx.__exit__(None, None, None)
            self._ctx = None


def _remote_cell(key, Z, y, fit_rows, val_rows, k, h, comp, cands, options):
    """:func:`fit_cell` on a Dask worker (no cancel event: it cannot cross processes;
    ``comp``: the Compressed data's arrays, see :meth:`_Mapper.compressed`)."""
    if comp is not None:
        parts, comp = comp, Compressed.__new__(Compressed)
        comp.X, comp.V, comp.Y, comp.norm2 = parts
    return key, fit_cell(Z, y, fit_rows, val_rows, k, h, comp, cands, options, None)
