"""Table I on the real SLURP data (container material, 11 classes), both split protocols.

Reads ../shared/data/slurp directly (never copied), calibrates the Hamamatsu spectra with
its white/black references aligned by column name (edge pixels with little white signal
masked), then:

* baseline: plain ``NMF(10) + SVC(rbf)`` (scikit-learn defaults) on the calibrated spectra
  (masked columns dropped, negatives clipped), on a stratified random 80/20 split of
  spectra and on an 80/20 split of whole files; also with the dark taken from
  ``hamamatsu_black_ref.csv`` (``load_slurp(dark="reference")``, the old calibration) and
  with the 16 SpectraPod NIR channels (``Channel_1..16``, calibrated with the Mantispectra
  white/black references) appended to the Hamamatsu pixels;
* ours: ``spectrogui.core.model.train`` (chain + grid search) with ``--split spectrum`` and
  ``--split trial`` (a trial = one file).

    python bench/slurp_table.py [--root DIR] [--components 2-20] [--folds 5]
                                [--dark floor|reference] [--normalise mean|max|l2|none]
                                [--json]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402


def slurp_nir(root: Path, ds) -> np.ndarray:
    """The 16 SpectraPod channels of every spectrum of ``ds`` (a ``load_slurp`` dataset, same
    row order) as reflectance ``(S - B) / (W - B)`` with the Mantispectra references, (n, 16).
    """
    from spectrogui.core.session.importers.common import _natural_key, _read_csv, _read_text

    names = [f"Channel_{i}" for i in range(1, 17)]

    def block(path: Path) -> np.ndarray:
        head, rows, _ = _read_csv(path, _read_text(path))
        cols = [head.index(n) for n in names]
        return np.array([[float(r[c]) for c in cols] for r in rows])

    white = block(root / "calibration" / "mantispectra_white_ref.csv").mean(axis=0)
    black = block(root / "calibration" / "mantispectra_black_ref.csv").mean(axis=0)
    stems = list(dict.fromkeys(ds.groups.tolist()))  # file ids in the loader's order
    if stems != sorted(stems, key=_natural_key):
        raise RuntimeError("load_slurp's file order changed: cannot align the NIR channels")
    counts = np.concatenate(
        [block(root / "data" / "container_content" / f"{s}.csv") for s in stems]
    )
    if counts.shape[0] != len(ds):
        raise RuntimeError("NIR rows do not match the Hamamatsu rows")
    return (counts - black) / (white - black)


def plain_baseline(ds, split: str, seed: int = 0, extra: np.ndarray | None = None) -> float:
    """Test accuracy of plain NMF(10) + RBF SVC on the given split protocol (``extra``:
    more non-negative-clipped feature columns (n, m) appended to the spectra)."""
    from sklearn.decomposition import NMF
    from sklearn.exceptions import ConvergenceWarning
    from sklearn.pipeline import make_pipeline
    from sklearn.svm import SVC

    from spectrogui.core.model.splits import split_indices

    index = {c: i for i, c in enumerate(ds.classes)}
    y = np.array([index[c] for c in ds.y])
    tr, te = split_indices(y, ds.groups, split, 0.2, seed)
    cols = np.isfinite(ds.X).all(axis=0)
    X = np.clip(ds.X[:, cols] if extra is None else np.hstack([ds.X[:, cols], extra]), 0, None)
    pipe = make_pipeline(NMF(n_components=10, init="nndsvda", max_iter=500, random_state=0), SVC())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        pipe.fit(X[tr], y[tr])
    return float(np.mean(pipe.predict(X[te]) == y[te]))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", default=str(ROOT.parent / "shared" / "data" / "slurp"))
    ap.add_argument("--components", default="2-20")
    ap.add_argument("--folds", type=int, default=5)
    ap.add_argument("--splits", nargs="+", default=["spectrum", "trial"])
    ap.add_argument(
        "--dark",
        default="floor",
        choices=("floor", "reference"),
        help="load_slurp's dark level (default: its default, the data floor)",
    )
    ap.add_argument(
        "--normalise", default=None, help="chain normalisation (default: the chain's default)"
    )
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()

    from spectrogui.commands.train import parse_components
    from spectrogui.core.model import ChainConfig, TrainingConfig, load_slurp, train

    t_all = time.perf_counter()
    ds = load_slurp(args.root, "container", dark=args.dark)
    old = load_slurp(args.root, "container", dark="reference")
    nir = slurp_nir(Path(args.root), ds)
    chain = None if args.normalise is None else ChainConfig(normalise=args.normalise)
    print(
        f"SLURP container material: {len(ds)} spectra x {ds.X.shape[1]} pixels, "
        f"{len(ds.classes)} classes, {len(set(ds.groups))} files; {ds.notes[-1]}"
    )
    out = {}
    for split in args.splits:
        base = plain_baseline(ds, split)
        base_old = plain_baseline(old, split)
        base_nir = plain_baseline(ds, split, extra=nir)
        t0 = time.perf_counter()
        res = train(
            ds,
            TrainingConfig(
                components=parse_components(args.components),
                folds=args.folds,
                split=split,
                chain=chain,
            ),
        )
        secs = time.perf_counter() - t0
        print(f"\n== split by {split} ==")
        print(res.format_table())
        print(
            f"plain NMF(10) + RBF SVM: test accuracy {100 * base:.2f} % (dark from the black "
            f"reference: {100 * base_old:.2f} %; with the 16 NIR channels: "
            f"{100 * base_nir:.2f} %)"
        )
        print(
            f"ours (best by CV, {res.best.model}, {res.best.components} components, "
            f"{res.best.params}): {100 * res.best.test_accuracy:.2f} % "
            f"({100 * (res.best.test_accuracy - base):+.2f} points), sweep {secs:.0f} s"
        )
        out[split] = {
            "baseline_test_accuracy": base,
            "seconds": secs,
            "baseline_black_reference_dark": base_old,
            "baseline_with_nir": base_nir,
            "table": [r.to_dict() for r in res.table],
            "best_model": res.best.model,
            "best_test_accuracy": res.best.test_accuracy,
        }
    print(f"\ntotal {time.perf_counter() - t_all:.0f} s")
    if args.json:
        print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
