"""Per-spectrum latency of live classification against the plain scikit-learn way.

Trains an RBF SVM on 10 NMF components (C=100, gamma=0.1, the paper's best family) on
simulated spectra of all 32 classes (2,048 pixels), then times on held-out spectra, one at a
time:

* ours: ``LiveClassifier.predict_proba_one`` (chain + NMF projection + SVM + calibration in
  preallocated NumPy);
* baseline: the same model family fitted the plain way on the same data and settings,
  ``Pipeline([chain (FunctionTransformer), NMF(10), StandardScaler(), SVC(C=100,
  gamma=0.1, probability=True)])`` and ``pipeline.predict_proba(x[None])`` (the
  conservative baseline in the JSON), and the same with
  ``CalibratedClassifierCV(SVC(...), cv=3)`` (calibrated as ours is); almost all of their
  cost is scikit-learn's one-row ``NMF.transform`` (an iterative solve per spectrum);
* fair baseline (the headline ratio): what a competent scikit-learn user would deploy,
  ``Pipeline([chain (FunctionTransformer), fixed linear projection (FunctionTransformer:
  the trained model's own NMF pseudo-inverse/ridge projection matrix, ``Z @ A.T``),
  StandardScaler(), SVC(C=100, gamma=0.1)])`` and ``pipeline.decision_function(x[None])``
  (the SVM decision only: no probabilities, so it does less than ours).

    python bench/inference.py [--json] [--n N] [--repeats R]

Prints p50/p99 in microseconds and the p50 ratios (BLAS limited to one thread for all).
With --json the last line is one JSON object with keys p50_us, p99_us,
fair_baseline_p50_us, fair_baseline_p99_us, speedup_vs_fair (against the fixed-projection
pipeline, timed interleaved with ours), p50_cpu_us, fair_baseline_p50_cpu_us,
speedup_vs_fair_cpu (the same from the thread's CPU time per call: robust to load), baseline_p50_us and speedup (against the SVC(probability=True) NMF pipeline),
calibrated_baseline_p50_us, calibrated_speedup, load_1min (os.getloadavg()).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402


def percentiles(ts):
    a = np.asarray(ts) * 1e6
    return float(np.percentile(a, 50)), float(np.percentile(a, 99))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--n", type=int, default=3200, help="training spectra (default 3200)")
    ap.add_argument("--repeats", type=int, default=5, help="passes over the test spectra")
    args = ap.parse_args()
    from sklearn.exceptions import ConvergenceWarning as _CW

    warnings.simplefilter("ignore", _CW)  # the one-row NMF.transform of the baselines

    from sklearn.calibration import CalibratedClassifierCV
    from sklearn.decomposition import NMF
    from sklearn.exceptions import ConvergenceWarning
    from sklearn.pipeline import Pipeline
    from sklearn.preprocessing import FunctionTransformer, StandardScaler
    from sklearn.svm import SVC

    from spectrogui.core.model import TrainingConfig, train
    from spectrogui.core.model.synthetic import make_sim_dataset

    ds = make_sim_dataset(args.n, trials_per_class=5, seed=0, integration_time_ms=1.0)
    # new spectra from the same simulated spectrometer (same references), as live
    test = make_sim_dataset(
        640, trials_per_class=1, seed=11, detector_seed=0, integration_time_ms=1.0
    )
    cfg = TrainingConfig(
        models=("rbf_svm",),
        components=(10,),
        folds=3,
        grids={"rbf_svm": {"C": [100.0], "gamma": [0.1]}},
        measure_latency=False,
    )
    res = train(ds, cfg)
    model = res.model
    live = model.live_classifier()
    chain = model.chain
    index = {c: i for i, c in enumerate(model.classes)}
    y = np.array([index[c] for c in ds.y])

    def chain_nonneg(X):
        return np.maximum(chain.transform(X), 0.0)  # sklearn's NMF refuses tiny negatives

    pipe = Pipeline(
        [
            ("chain", FunctionTransformer(chain_nonneg)),
            ("nmf", NMF(n_components=10, init="nndsvda", max_iter=200, random_state=0)),
            ("scale", StandardScaler()),
            ("svm", CalibratedClassifierCV(SVC(C=100.0, gamma=0.1), cv=3)),
        ]
    )
    # the lighter plain way (libsvm's own Platt scaling), the conservative baseline
    plain = Pipeline(
        [
            ("chain", FunctionTransformer(chain_nonneg)),
            ("nmf", NMF(n_components=10, init="nndsvda", max_iter=200, random_state=0)),
            ("scale", StandardScaler()),
            ("svm", SVC(C=100.0, gamma=0.1, probability=True, random_state=0)),
        ]
    )
    # the fair baseline: the same chain and the trained model's projection matrix, fixed
    A = model.projection.copy()
    fair = Pipeline(
        [
            ("chain", FunctionTransformer(chain.transform)),
            ("project", FunctionTransformer(lambda Z: Z @ A.T)),
            ("scale", StandardScaler()),
            ("svm", SVC(C=100.0, gamma=0.1, decision_function_shape="ovo")),
        ]
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        pipe.fit(ds.X, y)
        plain.fit(ds.X, y)
        fair.fit(ds.X, y)
    X = test.X
    # BLAS limited to one thread for both sides, as on a live thread: these products are
    # tiny, and idle BLAS workers spinning after the training would steal the 2 cores
    from threadpoolctl import threadpool_limits

    limiter = threadpool_limits(limits=1, user_api="blas")
    for x in X[:50]:  # warm up both
        live.predict_proba_one(x)
        pipe.predict_proba(x[None, :])
    # ours and the fair baseline interleaved spectrum by spectrum, so both meet the same
    # load; wall time (what the live view waits) and the thread's CPU time (what the call
    # costs, robust on a shared, loaded machine)
    ours, fast, ours_cpu, fast_cpu = [], [], [], []
    for x in X[:50]:
        fair.decision_function(x[None, :])
    for _ in range(args.repeats):
        for x in X:
            c0, t0 = time.thread_time(), time.perf_counter()
            live.predict_proba_one(x)
            t1, c1 = time.perf_counter(), time.thread_time()
            fair.decision_function(x[None, :])
            t2, c2 = time.perf_counter(), time.thread_time()
            ours.append(t1 - t0)
            fast.append(t2 - t1)
            ours_cpu.append(c1 - c0)
            fast_cpu.append(c2 - c1)
    base = []
    for x in X:
        t0 = time.perf_counter()
        pipe.predict_proba(x[None, :])
        base.append(time.perf_counter() - t0)
    light = []
    for x in X[:50]:
        plain.predict_proba(x[None, :])
    for x in X:
        t0 = time.perf_counter()
        plain.predict_proba(x[None, :])
        light.append(time.perf_counter() - t0)
    limiter.restore_original_limits()
    p50, p99 = percentiles(ours)
    f50, f99 = percentiles(fast)
    pc50, _ = percentiles(ours_cpu)
    fc50, _ = percentiles(fast_cpu)
    c50, c99 = percentiles(base)  # calibrated (CalibratedClassifierCV) pipeline
    b50, b99 = percentiles(light)
    agree = float(np.mean(model.predict_proba(X).argmax(1) == pipe.predict_proba(X).argmax(1)))
    n_sv = int(model.estimator_arrays["support_vectors"].shape[0])
    print(
        f"model: {model.name}, {n_sv} support vectors, {len(model.classes)} classes, "
        f"test accuracy {res.best.test_accuracy:.3f}"
    )
    print(
        f"ours     LiveClassifier.predict_proba_one: p50 {p50:7.1f} us  p99 {p99:7.1f} us "
        f"({len(ours)} calls)"
    )
    print(
        f"fair     Pipeline(chain, fixed projection, scaler, SVC).decision_function:   "
        f"p50 {f50:7.1f} us  p99 {f99:7.1f} us ({len(fast)} calls)"
    )
    print(
        f"baseline Pipeline(chain, NMF, scaler, SVC(probability=True)).predict_proba: "
        f"p50 {b50:7.1f} us  p99 {b99:7.1f} us ({len(light)} calls)"
    )
    print(
        f"         same with CalibratedClassifierCV(SVC, cv=3):                   "
        f"p50 {c50:7.1f} us  p99 {c99:7.1f} us ({len(base)} calls)"
    )
    fair_agree = float(np.mean(model.predict_proba(X).argmax(1) == fair.predict(X)))
    print(
        f"speedup (p50) vs the fair fixed-projection pipeline: {f50 / p50:.1f}x wall, "
        f"{fc50 / pc50:.1f}x CPU (p50 CPU per call: ours {pc50:.1f} us, fair {fc50:.1f} us; "
        f"it agrees with ours on {100 * fair_agree:.1f} % of test spectra; load "
        f"{os.getloadavg()[0]:.1f})"
    )
    print(
        f"speedup (p50) vs the SVC(probability=True) pipeline: {b50 / p50:.1f}x, vs the "
        f"calibrated one: {c50 / p50:.1f}x; ours and the calibrated pipeline agree on "
        f"{100 * agree:.1f} % of test spectra"
    )
    if args.json:
        print(
            json.dumps(
                {
                    "p50_us": round(p50, 2),
                    "p99_us": round(p99, 2),
                    "fair_baseline_p50_us": round(f50, 2),
                    "fair_baseline_p99_us": round(f99, 2),
                    "speedup_vs_fair": round(f50 / p50, 2),
                    "p50_cpu_us": round(pc50, 2),
                    "fair_baseline_p50_cpu_us": round(fc50, 2),
                    "speedup_vs_fair_cpu": round(fc50 / pc50, 2),
                    "baseline_p50_us": round(b50, 2),
                    "baseline_p99_us": round(b99, 2),
                    "speedup": round(b50 / p50, 2),
                    "calibrated_baseline_p50_us": round(c50, 2),
                    "calibrated_speedup": round(c50 / p50, 2),
                    "n_support_vectors": n_sv,
                    "load_1min": round(os.getloadavg()[0], 2),
                }
            )
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
