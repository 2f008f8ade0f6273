"""The default training sweep against fair scikit-learn baselines, side by side in one run.

Data: 10,443 simulated spectra x 2,048 pixels of all 32 classes (5 trials each, seeded,
from the simulated rig's materials and detector at 1 ms integration, so noisy enough that
the estimators differ; see spectrogui.core.model.synthetic), the trial split.

Every run below gets the same data, the same training/test split, the same CV folds (and
the same at most ``search_max_rows`` fitting spectra per fold), the same grid (the default
TrainingConfig: 4 estimators x NMF components 2-20 x the default hyperparameter grids,
5-fold CV) and the same number of workers (``--jobs``, default 2):

* ours: ``train()`` with the default config (successive-halving sweep, :mod:`.sweep`);
* exhaustive: ``train(search="exhaustive")``, every candidate on every fold (the accuracy
  reference: the halving sweep's chosen model should be within 0.5 points of it);
* gridsearch+memory (fair baseline): per estimator ``GridSearchCV(Pipeline([NMF(k),
  StandardScaler(), estimator], memory=joblib.Memory(...)), n_jobs=JOBS)`` on our chain's
  256 bins, grid = components x hyperparameters, so NMF is fitted once per (fold, k) and
  not per hyperparameter, then refitted on the training split;
* halving (fair baseline): ``HalvingGridSearchCV`` on the same pipeline and grid;
* raw pixels (context): the same GridSearchCV on the raw reflectance columns, estimated
  from a few timed fits (the whole grid would take hours).

``fair_baseline_seconds`` is the fastest of the two fair baselines; ``--baseline-ks N``
times the fair baselines on N evenly spaced component counts of the 19 and scales their
time by 19/N (said in the output; the default, 0, runs them on all).

Wall-clock seconds are what the keys report; the machine is shared, so the CPU seconds
(this process and its worker processes) and the load average at each step are printed
too; ratios are taken between runs made back to back in this one process.

    python bench/training.py [--json] [--n N] [--jobs J] [--baseline-ks N] [--raw-samples S]

With --json the last line is one JSON object with keys seconds, cpu_seconds,
exhaustive_seconds, fair_baseline_seconds, fair_baseline (its name), speedup_vs_fair,
gridsearch_memory_seconds, halving_gridsearch_seconds, raw_gridsearch_seconds (estimate),
best_test_accuracy, exhaustive_test_accuracy, baseline test accuracies, load averages.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402


class Clock:
    """Wall and CPU seconds of a block (CPU: this process's threads and its children)."""

    def __init__(self) -> None:
        try:
            import psutil

            self._proc = psutil.Process()
        except ImportError:  # CPU of worker processes unknown: this process only
            self._proc = None

    def cpu(self) -> float:
        if self._proc is None:
            return time.process_time()
        t = self._proc.cpu_times()
        total = t.user + t.system + t.children_user + t.children_system
        for child in self._proc.children(recursive=True):
            try:
                c = child.cpu_times()
                total += c.user + c.system
            except Exception:  # exited between the listing and the read
                pass
        return total

    def __enter__(self):
        self.wall0, self.cpu0 = time.perf_counter(), self.cpu()
        return self

    def __exit__(self, *exc):
        self.wall = time.perf_counter() - self.wall0
        self.cpu_s = self.cpu() - self.cpu0
        self.load = os.getloadavg()[0]


def pipeline(k_est, memory, seed):
    from sklearn.decomposition import NMF
    from sklearn.pipeline import Pipeline
    from sklearn.preprocessing import StandardScaler

    return Pipeline(
        [
            # max_iter=1000, not the default 200: at 200 the coordinate descent has not
            # converged on these spectra (ConvergenceWarning), and the features the estimator
            # is fitted on (fit_transform's W) differ from those it is scored on (transform):
            # 78.7 % instead of 98.3 % on a fold (logistic, k=8). It converges in ~480.
            ("nmf", NMF(n_components=2, init="nndsvda", max_iter=1000, random_state=seed)),
            ("scale", StandardScaler()),
            ("est", k_est),
        ],
        memory=memory,
    )


def sklearn_search(kind, Zb, y, cv, models, plists, ks, jobs, seed, cache):
    """Run the plain search of ``kind`` ("grid" or "halving") per estimator; returns
    ``(Clock, {model: fitted search})``."""
    from joblib import Memory
    from sklearn.exceptions import ConvergenceWarning
    from sklearn.experimental import enable_halving_search_cv  # noqa: F401
    from sklearn.model_selection import GridSearchCV, HalvingGridSearchCV

    from spectrogui.core.model.estimators import make_estimator

    memory = Memory(cache, verbose=0)
    found = {}
    with Clock() as clock, warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        warnings.simplefilter("ignore", UserWarning)
        for m in models:
            grid = {
                "nmf__n_components": list(ks),
                "est": [make_estimator(m, p, seed) for p in plists[m]],
            }
            pipe = pipeline(make_estimator(m, plists[m][0], seed), memory, seed)
            if kind == "grid":
                search = GridSearchCV(pipe, grid, cv=cv, n_jobs=jobs, refit=True)
            else:
                search = HalvingGridSearchCV(
                    pipe, grid, cv=cv, n_jobs=jobs, refit=True, factor=3, random_state=seed
                )
            found[m] = search.fit(Zb, y)
            print(
                f"    {kind} {m}: best {search.best_params_['nmf__n_components']} "
                f"components, CV {search.best_score_:.3f} ({time.perf_counter() - clock.wall0:.0f} s)",
                flush=True,
            )
    memory.clear(warn=False)
    return clock, found


def raw_fit_seconds(Xr, y, cv, model, params, k, seed) -> float:
    """Wall seconds of one plain Pipeline(NMF, scaler, estimator) fit + score on raw
    pixels (the first CV fold)."""
    from sklearn.exceptions import ConvergenceWarning

    from spectrogui.core.model.estimators import make_estimator

    a, v = cv[0]
    pipe = pipeline(make_estimator(model, params, seed), None, seed).set_params(
        nmf__n_components=int(k)
    )
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        pipe.fit(Xr[a], y[a])
        pipe.score(Xr[v], y[v])
    return time.perf_counter() - t0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--n", type=int, default=10443, help="spectra (default 10443)")
    ap.add_argument("--jobs", type=int, default=2, help="workers for every run (default 2)")
    ap.add_argument(
        "--baseline-ks",
        type=int,
        default=0,
        help="time the fair baselines on this many of the component counts and scale "
        "(default 0: all of them). Linear scaling fits GridSearchCV; it overstates "
        "HalvingGridSearchCV, whose cost grows less than the number of candidates",
    )
    ap.add_argument("--raw-samples", type=int, default=2, help="raw-pixel fits timed per estimator")
    ap.add_argument(
        "--integration-ms",
        type=float,
        default=1.0,
        help="simulated integration time: shorter = noisier spectra (default 1 ms)",
    )
    ap.add_argument("--components", default="2-20", help="NMF sizes for every run (default 2-20)")
    ap.add_argument("--skip-baselines", action="store_true", help="ours (and exhaustive) only")
    ap.add_argument("--skip-exhaustive", action="store_true", help="no exhaustive reference")
    ap.add_argument(
        "--baselines",
        nargs="+",
        choices=("grid", "halving"),
        default=["grid", "halving"],
        help="which plain searches to run (default both; 'halving' alone with "
        "--baseline-ks 0 times the fastest one on the whole grid, unscaled)",
    )
    args = ap.parse_args()

    from spectrogui.core.model import TrainingConfig, train
    from spectrogui.core.model.chain import ChainConfig
    from spectrogui.core.model.estimators import param_list
    from spectrogui.core.model.splits import cv_folds, resolve_split, split_indices
    from spectrogui.core.model.sweep import thin_rows
    from spectrogui.core.model.synthetic import make_sim_dataset

    print(f"load average at start: {os.getloadavg()} on {os.cpu_count()} cores", flush=True)
    t0 = time.perf_counter()
    ds = make_sim_dataset(
        args.n, trials_per_class=5, seed=0, integration_time_ms=args.integration_ms
    )
    print(
        f"data: {ds.X.shape[0]} x {ds.X.shape[1]} simulated spectra, "
        f"{len(ds.classes)} classes, {time.perf_counter() - t0:.1f} s to make",
        flush=True,
    )
    from spectrogui.commands.train import parse_components

    comps_arg = parse_components(args.components)
    cfg = TrainingConfig(split="trial", n_jobs=args.jobs, components=comps_arg)

    def run_ours(search: str):
        last = [0.0]
        t1 = time.perf_counter()

        def progress(frac, msg):
            if frac - last[0] >= 0.1 or frac >= 1.0:
                last[0] = frac
                print(f"  {100 * frac:5.1f}% {msg}  ({time.perf_counter() - t1:.0f} s)", flush=True)

        c = TrainingConfig(split="trial", n_jobs=args.jobs, search=search, components=comps_arg)
        with Clock() as clock:
            res = train(ds, c, progress=progress)
        print(res.format_table())
        for note in res.notes:
            if note.startswith("search:"):
                print(f"  {note}")
        print(
            f"{search}: {clock.wall:.1f} s wall, {clock.cpu_s:.1f} s CPU, load {clock.load:.1f}; "
            f"chose {res.best.model} with {res.best.components} components, test accuracy "
            f"{100 * res.best.test_accuracy:.2f} %",
            flush=True,
        )
        return clock, res

    ours_clock, ours = run_ours("halving")

    def run_baselines():
        """``(results {label: (wall, cpu, test accuracy, load)}, raw-pixel seconds)``."""
        # the same split, folds and fitting rows for the plain baselines -----------------
        index = {c: i for i, c in enumerate(ds.classes)}
        y = np.array([index[c] for c in ds.y])
        _protocol, units, _notes = resolve_split("trial", ds)
        tr, te = split_indices(y, units, "trial", cfg.test_size, cfg.seed)
        folds = cv_folds(y[tr], units[tr], "trial", cfg.folds, cfg.seed)
        cv = [(thin_rows(a, y[tr], cfg.search_max_rows), v) for a, v in folds]
        chain = (cfg.chain or ChainConfig()).fit(ds.X[tr], ds.wavelengths)
        Zb = np.maximum(chain.transform(ds.X), 0.0)  # sklearn's NMF refuses tiny negatives
        grids = cfg.resolved_grids()
        plists = {m: param_list(grids[m]) for m in cfg.models}
        comps = sorted(cfg.components)
        ks = comps
        scale = 1.0
        if 0 < args.baseline_ks < len(comps):
            pick = np.unique(np.linspace(0, len(comps) - 1, args.baseline_ks).round().astype(int))
            ks = [comps[i] for i in pick]
            scale = len(comps) / len(ks)
            print(
                f"fair baselines on {len(ks)} of {len(comps)} component counts {ks}: their "
                f"times are scaled by {scale:.2f} (an estimate; too high for the halving search)",
                flush=True,
            )

        def test_accuracy(found) -> tuple[str, float]:
            m = max(found, key=lambda m: found[m].best_score_)
            return m, float(np.mean(found[m].predict(Zb[te]) == y[te]))

        results = {}
        with tempfile.TemporaryDirectory(prefix="bench-training-") as cache:
            kinds = (("grid", "gridsearch+memory"), ("halving", "halving gridsearch"))
            for kind, label in (k for k in kinds if k[0] in args.baselines):
                print(f"{label}: {len(cfg.models)} GridSearchCVs, n_jobs={args.jobs}", flush=True)
                clock, found = sklearn_search(
                    kind, Zb[tr], y[tr], cv, cfg.models, plists, ks, args.jobs, cfg.seed, cache
                )
                m, acc = test_accuracy(found)
                results[label] = (clock.wall * scale, clock.cpu_s * scale, acc, clock.load)
                print(
                    f"{label}: {clock.wall * scale:.1f} s wall, {clock.cpu_s * scale:.1f} s CPU"
                    f"{' (scaled estimate)' if scale != 1 else ''}, load {clock.load:.1f}; "
                    f"chose {m}, test accuracy {100 * acc:.2f} %",
                    flush=True,
                )

        # -- raw pixels: estimated from a few timed fits -------------------------------------
        cols = np.isfinite(ds.X[tr]).all(axis=0)
        Xr = np.clip(ds.X[tr][:, cols], 0, None)
        rng = np.random.default_rng(0)
        raw_total = 0.0
        n_raw = 0
        for m in cfg.models:
            n_fits = len(plists[m]) * len(comps) * len(folds)
            times = []
            for k in sorted(rng.choice(comps, size=args.raw_samples, replace=False).tolist()):
                p = plists[m][int(rng.integers(len(plists[m])))]
                times.append(raw_fit_seconds(Xr, y[tr], cv, m, p, int(k), cfg.seed))
                print(f"  raw pixels {m} k={k} {p}: {times[-1]:.1f} s", flush=True)
            raw_total += float(np.mean(times)) * n_fits
            n_raw += n_fits
        raw_seconds = raw_total / max(1, args.jobs)
        print(
            f"raw-pixel GridSearchCV ({Xr.shape[1]} columns, no memory): {n_raw} fits, "
            f"ESTIMATED from {args.raw_samples} timed fits per estimator: {raw_seconds:.0f} s "
            f"on {args.jobs} workers",
            flush=True,
        )

        return results, raw_seconds, ks, scale

    results, raw_seconds, ks, scale = ({}, float("nan"), [], 1.0)
    if not args.skip_baselines:
        results, raw_seconds, ks, scale = run_baselines()

    # the accuracy reference last: the speed figures above are printed even if it is cut short
    exh_clock, exh = (None, None) if args.skip_exhaustive else run_ours("exhaustive")

    nan = float("nan")
    fair_name = min(results, key=lambda k: results[k][0]) if results else None
    fair, fair_cpu = results[fair_name][:2] if results else (nan, nan)

    def res(label: str, i: int):
        digits = 4 if i == 2 else 2  # accuracy as a fraction: 0.9976, not 1.0
        return round(results[label][i], digits) if label in results else None

    ours_s = ours_clock.wall
    print()
    print(f"{'run':<24}{'wall s':>10}{'CPU s':>10}{'vs ours':>9}{'test acc %':>12}{'load':>7}")
    rows = [
        ("ours (halving sweep)", ours_s, ours_clock.cpu_s, ours.best.test_accuracy, ours_clock.load)
    ]
    if exh is not None:
        rows.append(
            (
                "exhaustive sweep",
                exh_clock.wall,
                exh_clock.cpu_s,
                exh.best.test_accuracy,
                exh_clock.load,
            )
        )
    rows += [(k, v[0], v[1], v[2], v[3]) for k, v in results.items()]
    if results:
        rows.append(("raw-pixel gridsearch*", raw_seconds, nan, nan, nan))
    for name, wall, cpu, acc, load in rows:
        print(
            f"{name:<24}{wall:>10.1f}{cpu:>10.1f}{wall / ours_s:>8.1f}x{100 * acc:>12.2f}{load:>7.1f}"
        )
    print("(* estimated from timed fits; every run on the same data, split, folds, grid, jobs)")
    print(
        f"speedup vs the fastest fair baseline ({fair_name}): {fair / ours_s:.1f}x wall, "
        f"{fair_cpu / max(ours_clock.cpu_s, 1e-9):.1f}x CPU"
    )
    if exh is not None:
        print(
            f"chosen model's test accuracy: halving {100 * ours.best.test_accuracy:.2f} %, "
            f"exhaustive {100 * exh.best.test_accuracy:.2f} % "
            f"({100 * (ours.best.test_accuracy - exh.best.test_accuracy):+.2f} points)"
        )
    if args.json:
        print(
            json.dumps(
                {
                    "seconds": round(ours_s, 2),
                    "cpu_seconds": round(ours_clock.cpu_s, 2),
                    "exhaustive_seconds": round(exh_clock.wall, 2) if exh else None,
                    "fair_baseline_seconds": round(fair, 2) if results else None,
                    "fair_baseline": fair_name,
                    "fair_baseline_cpu_seconds": round(fair_cpu, 2) if results else None,
                    "speedup_vs_fair": round(fair / ours_s, 2) if results else None,
                    "speedup_vs_fair_cpu": (
                        round(fair_cpu / max(ours_clock.cpu_s, 1e-9), 2) if results else None
                    ),
                    "gridsearch_memory_seconds": res("gridsearch+memory", 0),
                    "halving_gridsearch_seconds": res("halving gridsearch", 0),
                    "baseline_scaled_from_ks": ks if scale != 1 else None,
                    "raw_gridsearch_seconds": round(raw_seconds, 1) if results else None,
                    "raw_gridsearch_estimated": True,
                    "best_model": ours.best.model,
                    "best_components": ours.best.components,
                    "best_test_accuracy": ours.best.test_accuracy,
                    "exhaustive_test_accuracy": exh.best.test_accuracy if exh else None,
                    "gridsearch_memory_test_accuracy": res("gridsearch+memory", 2),
                    "halving_gridsearch_test_accuracy": res("halving gridsearch", 2),
                    "jobs": args.jobs,
                    "n_spectra": int(ds.X.shape[0]),
                    "load_1min": [round(r[4], 2) for r in rows if r[4] == r[4]],
                }
            )
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
