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
  ``CalibratedClassifierCV(SVC(...), cv=3)`` (calibrated as ours is).

    python bench/inference.py [--json] [--n N] [--repeats R]

Prints p50/p99 in microseconds and the p50 ratio (BLAS limited to one thread for both). With --json the last line is one JSON
object with keys p50_us, p99_us, baseline_p50_us, speedup (and baseline_p99_us).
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


def percentiles(ts):
    a = np.asarray(ts) * 1e6
    return float(np.percentile(a, 50)), float(np.percentile(a, 99))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--n", type=int, default=3200, help="training spectra (default 3200)")
    ap.add_argument("--repeats", type=int, default=5, help="passes over the test spectra")
    args = ap.parse_args()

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
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        pipe.fit(ds.X, y)
        plain.fit(ds.X, y)
    X = test.X
    # BLAS limited to one thread for both sides, as on a live thread: these products are
    # tiny, and idle BLAS workers spinning after the training would steal the 2 cores
    from threadpoolctl import threadpool_limits

    limiter = threadpool_limits(limits=1, user_api="blas")
    for x in X[:50]:  # warm up both
        live.predict_proba_one(x)
        pipe.predict_proba(x[None, :])
    ours, base = [], []
    for _ in range(args.repeats):
        for x in X:
            t0 = time.perf_counter()
            live.predict_proba_one(x)
            ours.append(time.perf_counter() - t0)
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
        f"baseline Pipeline(chain, NMF, scaler, SVC(probability=True)).predict_proba: "
        f"p50 {b50:7.1f} us  p99 {b99:7.1f} us ({len(light)} calls)"
    )
    print(
        f"         same with CalibratedClassifierCV(SVC, cv=3):                   "
        f"p50 {c50:7.1f} us  p99 {c99:7.1f} us ({len(base)} calls)"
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
                    "baseline_p50_us": round(b50, 2),
                    "baseline_p99_us": round(b99, 2),
                    "speedup": round(b50 / p50, 2),
                    "calibrated_baseline_p50_us": round(c50, 2),
                    "calibrated_speedup": round(c50 / p50, 2),
                    "n_support_vectors": n_sv,
                }
            )
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
