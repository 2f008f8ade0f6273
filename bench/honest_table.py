"""Issue 14's figures: Table I with the plain baselines in the same run, on the harder
("field") simulator and/or SLURP, for each split protocol asked for.

For every (data, split): our grid search (``spectrogui.core.model.train``) and, fitted on
the same training split and scored on the same test split, the plain baselines NMF(10) +
RBF SVM, SNV + logistic and PLS-DA; then the best model's ECE, unknown rate and the Bayes
filter on each held-out trial (confident-wrong rate at kappa 0.95).

    python bench/honest_table.py [--data sim|slurp|both] [--split object trial spectrum]
                                 [--components 10] [--preprocessing mean snv sg1]
                                 [--models rbf_svm logistic] [--json]

The SLURP figures of the CLI path come from ``spectrogui import slurp`` + ``spectrogui
train`` (same reflectance: see the README); this script reads ``load_slurp`` directly.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", choices=("sim", "slurp", "both"), default="sim")
    parser.add_argument("--split", nargs="+", default=["trial"])
    parser.add_argument("--components", default="10")
    parser.add_argument("--preprocessing", nargs="+", default=["mean"])
    parser.add_argument("--models", nargs="+", default=["rbf_svm"])
    parser.add_argument("--folds", type=int, default=3)
    parser.add_argument("--n", type=int, default=1600, help="simulated spectra")
    parser.add_argument("--root", default=str(ROOT.parent / "shared" / "data" / "slurp"))
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()

    from spectrogui.commands.train import parse_components
    from spectrogui.core.model import TrainingConfig, load_slurp, train
    from spectrogui.core.model.synthetic import make_sim_dataset

    sets = []
    if args.data in ("sim", "both"):
        sets.append(
            (
                "field simulator",
                make_sim_dataset(
                    args.n, trials_per_class=5, objects_per_class=5, seed=0, variability="field"
                ),
            )
        )
    if args.data in ("slurp", "both"):
        sets.append(("SLURP", load_slurp(args.root)))
    out = []
    for name, ds in sets:
        for split in args.split:
            t0 = time.perf_counter()
            cfg = TrainingConfig(
                models=tuple(args.models),
                components=parse_components(args.components),
                folds=args.folds,
                split=split,
                preprocessings=tuple(args.preprocessing),
                baselines=True,
                measure_latency=False,
            )
            res = train(ds, cfg)
            print(f"== {name}, {res.split} split ({time.perf_counter() - t0:.0f} s)")
            print(res.format_table())
            beats = all(res.best.test_accuracy > v for v in res.baselines.values())
            print(f"best beats every baseline: {beats}")
            out.append(
                {
                    "data": name,
                    "split": res.split,
                    "test_accuracy": res.best.test_accuracy,
                    "baselines": res.baselines,
                    "ece": res.ece,
                    "confident_wrong_rate": res.confident_wrong_rate,
                    "unknown_rate": res.unknown_rate,
                    "beats_baselines": beats,
                }
            )
    if args.json:
        print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
