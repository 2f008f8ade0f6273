"""The full Table I sweep against scikit-learn's plain grid search, on paper-sized data.

Data: 10,443 simulated spectra x 2,048 pixels of all 32 classes (5 trials each, seeded,
from the simulated rig's materials and detector at 1 ms integration, so noisy enough that
the estimators differ; see spectrogui.core.model.synthetic).

Ours: ``spectrogui.core.model.train`` with the default TrainingConfig (4 estimators, NMF
components 2-20, 5-fold CV, default grids, trial-grouped split), i.e. the chain (mask, crop,
256 bins, smoothing, mean normalisation), one compressed-HALS NMF per (fold, components)
shared by every estimator, 2 threads.

Baseline: ``GridSearchCV(Pipeline([NMF(k), StandardScaler(), estimator]), grid, cv=5)``
as a plain user would run it: on the raw reflectance columns (masked NaN columns dropped,
negatives clipped to 0 so NMF accepts them), the same NMF sizes and hyperparameter grids and
the same CV folds. Running it in full would take hours, so a sample of its fits (one per
estimator at a few component counts) is timed and extrapolated to the grid's fit count
(folds x components x hyperparameters per estimator); ``--baseline-chain`` gives the
baseline our chain's 256-bin output instead of raw pixels (reported too).

    python bench/training.py [--json] [--n N] [--samples S]

With --json the last line is one JSON object with keys seconds, baseline_seconds_estimate,
speedup, best_model, best_test_accuracy.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402


def baseline_fit_seconds(Xb, y, folds, model, params, k, seed=0) -> float:
    """Seconds of one plain Pipeline(NMF, scaler, estimator) fit + score on one fold."""
    from sklearn.decomposition import NMF
    from sklearn.exceptions import ConvergenceWarning
    from sklearn.pipeline import Pipeline
    from sklearn.preprocessing import StandardScaler

    from spectrogui.core.model.estimators import make_estimator

    a, v = folds[0]
    pipe = Pipeline(
        [
            ("nmf", NMF(n_components=k, init="nndsvda", max_iter=200, random_state=seed)),
            ("scale", StandardScaler()),
            ("est", make_estimator(model, params, seed)),
        ]
    )
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        pipe.fit(Xb[a], y[a])
        pipe.score(Xb[v], y[v])
    return time.perf_counter() - t0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--n", type=int, default=10443, help="spectra (default 10443)")
    ap.add_argument(
        "--samples", type=int, default=2, help="baseline fits timed per estimator (default 2)"
    )
    ap.add_argument(
        "--integration-ms",
        type=float,
        default=1.0,
        help="simulated integration time: shorter = noisier spectra (default 1 "
        "ms; at 10 ms every estimator scores 100 %%)",
    )
    ap.add_argument(
        "--baseline-chain",
        action="store_true",
        help="also time the baseline on our chain's 256-bin output",
    )
    args = ap.parse_args()

    from spectrogui.core.model import TrainingConfig, train
    from spectrogui.core.model.estimators import param_list
    from spectrogui.core.model.synthetic import make_sim_dataset
    from spectrogui.core.model.training import cv_folds, split_indices

    t0 = time.perf_counter()
    ds = make_sim_dataset(
        args.n, trials_per_class=5, seed=0, integration_time_ms=args.integration_ms
    )
    print(
        f"data: {ds.X.shape[0]} x {ds.X.shape[1]} simulated spectra, "
        f"{len(ds.classes)} classes, {time.perf_counter() - t0:.1f} s to make",
        flush=True,
    )
    cfg = TrainingConfig()
    last = [0.0]

    def progress(frac, msg):
        if frac - last[0] >= 0.1 or frac >= 1.0:
            last[0] = frac
            print(f"  {100 * frac:5.1f}% {msg}  ({time.perf_counter() - t1:.0f} s)", flush=True)

    t1 = time.perf_counter()
    res = train(ds, cfg, progress=progress)
    ours = time.perf_counter() - t1
    print(res.format_table())
    print(f"ours: full sweep in {ours:.1f} s")

    # -- baseline ---------------------------------------------------------------------
    index = {c: i for i, c in enumerate(ds.classes)}
    y = np.array([index[c] for c in ds.y])
    tr, _te = split_indices(y, ds.groups, cfg.split, cfg.test_size, cfg.seed)
    cols = np.isfinite(ds.X[tr]).all(axis=0)
    Xraw = np.clip(ds.X[tr][:, cols], 0, None)
    folds = cv_folds(y[tr], ds.groups[tr], cfg.split, cfg.folds, cfg.seed)
    grids = cfg.resolved_grids()
    rng = np.random.default_rng(0)
    comps = list(cfg.components)
    n_fits_total = 0
    est_total = 0.0
    inputs = [("raw", Xraw)]
    if args.baseline_chain:
        chain = (
            cfg.chain
            or __import__("spectrogui.core.model.chain", fromlist=["ChainConfig"]).ChainConfig()
        ).fit(ds.X[tr], ds.wavelengths)
        inputs.append(("chain", np.clip(chain.transform(ds.X[tr]), 0, None)))
    estimates = {}
    for label, Xb in inputs:
        est_total = 0.0
        n_fits_total = 0
        for m in cfg.models:
            plist = param_list(grids[m])
            n_fits = len(plist) * len(comps) * len(folds)
            ks = sorted(rng.choice(comps, size=args.samples, replace=False).tolist())
            times = []
            for k in ks:
                p = plist[int(rng.integers(len(plist)))]
                s = baseline_fit_seconds(Xb, y[tr], folds, m, p, int(k))
                times.append(s)
                print(f"  baseline ({label}) {m} k={k} {p}: {s:.1f} s", flush=True)
            est_total += float(np.mean(times)) * n_fits
            n_fits_total += n_fits
        estimates[label] = est_total
        print(
            f"baseline ({label} input, {Xb.shape[1]} columns): {n_fits_total} fits, "
            f"estimated {est_total:.0f} s ({est_total / 3600:.1f} h) single-threaded"
        )
    base = estimates["raw"]
    speedup = base / ours
    print(
        "(ours ran on 2 threads; GridSearchCV(n_jobs=2) would take about half the "
        f"estimate: {speedup / 2:.1f}x; ours also fits each CV configuration on at most "
        f"{cfg.search_max_rows} spectra of the fold and learns NMF from at most "
        f"{cfg.nmf_max_rows}, the baseline on all)"
    )
    print(
        f"speedup vs plain GridSearchCV on raw pixels: {speedup:.1f}x"
        + (
            f"; vs the same on our chain output: {estimates['chain'] / ours:.1f}x"
            if "chain" in estimates
            else ""
        )
    )
    if args.json:
        print(
            json.dumps(
                {
                    "seconds": round(ours, 2),
                    "baseline_seconds_estimate": round(base, 1),
                    "speedup": round(speedup, 2),
                    "best_model": res.best.model,
                    "best_components": res.best.components,
                    "best_test_accuracy": res.best.test_accuracy,
                    "baseline_chain_seconds_estimate": estimates.get("chain"),
                    "speedup_vs_2_jobs": round(speedup / 2, 2),
                    "n_spectra": int(ds.X.shape[0]),
                }
            )
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
