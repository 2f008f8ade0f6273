"""``spectrogui evaluate MODEL DATA...``: score a saved model on labelled data.

Prints accuracy, macro-F1, the confusion matrix, the open set's unknown rate, calibration
(ECE and a reliability table), and - where the data has groups of several spectra (trials) -
the Bayes filter's decisions per trial (decided at ``--kappa`` only: decision accuracy,
confident-wrong rate) and its accuracy with 1..10 consecutive spectra. Warnings (one line
each on stderr, and ``warnings`` in the JSON): the data covers < 90 % of the model's
wavelengths, it is on another grid (instrument), or it holds the model's training spectra.
``--json`` ends stdout with one JSON object: ``accuracy``, ``macro_f1``, ``n``,
``sequence_accuracy`` (list, index i = i + 1 spectra; null without groups),
``confident_wrong_rate``, ``decision_rate`` (fraction of trials decided), ``unknown_rate``,
``warnings``, ``confusion``, ``classes``, ... A missing, damaged or modified model, or bad
data, is one line on stderr and exit status 1.
"""

from __future__ import annotations

import json
import sys

NAME = "evaluate"
HELP = "score a saved model on sessions or spectra CSV files (accuracy, F1, confusion)"


def add_arguments(parser) -> None:
    """Arguments: MODEL, DATA..., --label-column, --group-column, --json."""
    parser.add_argument("model", metavar="MODEL", help="model file (.sgmodel)")
    parser.add_argument(
        "data", nargs="+", metavar="DATA", help="session files and/or spectra CSV files"
    )
    parser.add_argument("--label-column", metavar="NAME", help="CSV label column")
    parser.add_argument("--group-column", metavar="NAME", help="CSV group (trial) column")
    parser.add_argument(
        "--kappa", type=float, default=0.95, help="Bayes filter decision belief (default 0.95)"
    )
    parser.add_argument("--json", action="store_true", help="end with one JSON object")


def format_confusion(conf, classes) -> str:
    """The confusion matrix as text (rows true, columns predicted, by class index)."""
    k = len(classes)
    width = max(3, len(str(int(conf.max()) if conf.size else 0)))
    lines = ["confusion (rows: true class, columns: predicted, numbered as listed):"]
    for i, c in enumerate(classes):
        lines.append(f"  {i:>2} {c:<22.22} " + " ".join(f"{int(v):>{width}}" for v in conf[i]))
    lines.append(f"     {'':<22} " + " ".join(f"{j:>{width}}" for j in range(k)))
    return "\n".join(lines)


def run(args) -> int:
    """Load model and data, evaluate, print; 0 on success, 1 on bad input."""
    import numpy as np

    from spectrogui.core.model.dataset import DatasetError, load_dataset
    from spectrogui.core.model.evaluation import evaluate
    from spectrogui.core.model.model_file import ModelFileError, load_model

    def fail(msg: str) -> int:
        sys.stderr.write(f"spectrogui evaluate: {msg}\n")
        return 1

    try:
        model = load_model(args.model)
    except ModelFileError as err:
        return fail(str(err))
    try:
        ds = load_dataset(
            args.data,
            label_column=args.label_column,
            group_column=args.group_column,
            wavelengths=model.wavelengths,
        )
    except (DatasetError, ValueError) as err:
        return fail(str(err))
    for note in ds.notes:
        if "dropped" in note or "left out" in note or "reflectance values" in note:
            sys.stderr.write(f"spectrogui evaluate: warning: {note}\n")
    if not 0.0 < args.kappa <= 1.0:
        return fail(f"--kappa must be in (0, 1], got {args.kappa}.")
    try:
        res = evaluate(model, ds, kappa=args.kappa)
    except ValueError as err:
        return fail(str(err))
    grid = [n for n in ds.notes if "interpolated from" in n]
    if grid:
        res.warnings.append(
            f"the data is on another wavelength grid than the model (another instrument or "
            f"grid): {grid[0]}"
        )
    for w in res.warnings:
        sys.stderr.write(f"spectrogui evaluate: warning: {w}\n")
    print(f"model: {model.name} (id {model.model_id}), {len(model.classes)} classes")
    print(f"spectra: {res.n}")
    print(f"accuracy: {100 * res.accuracy:.2f} %")
    print(f"macro-F1: {100 * res.macro_f1:.2f} %")
    if res.unknown_labels:
        print(f"labels the model does not know (counted as errors): {res.unknown_labels}")
    print(format_confusion(res.confusion, res.classes))
    print(f"unknown (unlike the training data): {100 * res.unknown_rate:.1f} % of spectra")
    if res.trials:
        print(
            f"Bayes filter per trial (kappa {args.kappa:g}): decided {res.decided} of "
            f"{res.trials} ({100 * (res.decision_rate or 0):.0f} %), right {100 * (res.decision_accuracy or 0):.1f} % of trials, "
            f"confident-wrong {100 * res.confident_wrong_rate:.1f} % of decided, "
            f"{res.unknown_trials} unknown"
        )
    if np.isfinite(res.ece):
        print(f"calibration: top-label ECE {100 * res.ece:.1f} %")
        print(format_reliability(res.reliability))
    if res.sequence_accuracy:
        print("Bayes filter decision accuracy by consecutive spectra per trial:")
        print(
            "  "
            + "  ".join(f"{i + 1}: {100 * a:.1f}%" for i, a in enumerate(res.sequence_accuracy))
        )
    if args.json:
        print(json.dumps(res.to_dict()))
    return 0


def format_reliability(table) -> str:
    """The reliability table as text: per confidence bin, mean confidence, accuracy, count."""
    lines = ["reliability (confidence -> accuracy, spectra):"]
    for row in table:
        bar = "#" * int(round(20 * row["accuracy"]))
        lines.append(
            f"  {100 * row['confidence']:5.1f} % -> {100 * row['accuracy']:5.1f} % "
            f"{row['count']:>6}  {bar}"
        )
    return "\n".join(lines)
