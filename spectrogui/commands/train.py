"""``spectrogui train DATA... --out MODEL``: grid-search, train and save a classifier.

DATA are session files, spectra CSV files and/or Parquet dataset folders (see
:func:`spectrogui.core.model.dataset.load_dataset`; a folder is streamed and at most
``--max-train-spectra`` of its spectra, a stratified sample, are trained on). Progress
goes to stderr as a text bar; Table I (per estimator: NMF components, CV/train/test
accuracy, test macro-F1, size, latency) to stdout, then the saved model's path. ``--json`` ends stdout with one JSON object (the training summary:
``split``, ``test_accuracy``, ``baselines``, ``ece``, ``confident_wrong_rate``,
``unknown_rate``, ``table``, ..., and ``protocols`` with the same figures per split).
Bad input is one line on stderr and exit status 1 (2 for a Parquet folder that cannot be
read: empty, unfinished, truncated, not our layout).
"""

from __future__ import annotations

import json
import sys
import threading

NAME = "train"
HELP = "train a spectrum classifier (NMF + logistic/SVM/MLP, PLS-DA grid search) and save it"

#: The estimator keys of :data:`spectrogui.core.model.estimators.MODELS` and ``NMF_MODELS``
#: (the default), spelled out so that building the argument parser does not import the ML
#: stack (scipy, scikit-learn) into every ``spectrogui`` process; a test checks they agree.
MODEL_CHOICES: tuple[str, ...] = (
    "logistic",
    "linear_svm",
    "rbf_svm",
    "mlp",
    "plsda",
    "snv_logistic",
)
NMF_MODEL_CHOICES: tuple[str, ...] = ("logistic", "linear_svm", "rbf_svm", "mlp")


def parse_components(text: str) -> tuple[int, ...]:
    """``"2-20"``, ``"5,10,15"`` or ``"2-6,10"`` -> sorted tuple of ints (ValueError)."""
    out: set[int] = set()
    for part in text.split(","):
        part = part.strip()
        if not part:
            continue
        if "-" in part:
            a, b = part.split("-", 1)
            lo, hi = int(a), int(b)
            if lo > hi:
                raise ValueError(f"range {part!r} goes backwards")
            out.update(range(lo, hi + 1))
        else:
            out.add(int(part))
    if not out or min(out) < 1:
        raise ValueError(f"{text!r} is not a list of NMF sizes like 2-20")
    return tuple(sorted(out))


def add_arguments(parser) -> None:
    """Arguments: DATA..., --out, --models, --split, --preprocessing, --label-column,
    --group-column, --object-column, --components, --folds, --seed, --search, --cluster,
    --json."""
    parser.add_argument(
        "data",
        nargs="+",
        metavar="DATA",
        help="session files (.sgsession), spectra CSV files and/or Parquet dataset folders "
        "(spectrogui export --format parquet)",
    )
    parser.add_argument(
        "--out", required=True, metavar="MODEL", help="model file to write (.sgmodel)"
    )
    parser.add_argument(
        "--models",
        nargs="+",
        choices=MODEL_CHOICES,
        default=list(MODEL_CHOICES),
        help="estimators to try (default: all: the four on NMF features, PLS-DA and SNV + "
        "logistic on the spectra; the best by grouped CV on the training part is saved; "
        "the plain baselines are measured on every run)",
    )
    parser.add_argument(
        "--split",
        nargs="+",
        choices=("auto", "object", "trial", "spectrum"),
        default=["auto"],
        help="test protocol(s): hold out whole objects, whole trials, or random spectra "
        "(the paper's); auto (default) = object when the data names objects, else trial. "
        "Several: one Table I each; the model of the first is saved",
    )
    parser.add_argument(
        "--preprocessing",
        nargs="+",
        choices=("mean", "snv", "msc", "sg1", "sg2"),
        default=None,
        help="chain variants the grid searches (default: all: mean normalisation, SNV, "
        "MSC, Savitzky-Golay 1st and 2nd derivative)",
    )
    parser.add_argument("--label-column", metavar="NAME", help="CSV label column")
    parser.add_argument("--group-column", metavar="NAME", help="CSV group (trial) column")
    parser.add_argument(
        "--object-column", metavar="NAME", help="CSV column naming the physical object"
    )
    parser.add_argument(
        "--components",
        default="2-20",
        metavar="LIST",
        help="NMF sizes, e.g. 2-20 or 5,10,15 (default 2-20)",
    )
    parser.add_argument("--folds", type=int, default=5, help="CV folds (default 5)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument(
        "--max-train-spectra",
        type=int,
        default=20_000,  # = parquet_dataset.DEFAULT_MAX_SPECTRA (a test checks)
        metavar="N",
        help="Parquet folders: read at most N spectra (default 20000), a stratified sample "
        "that keeps every class and trial and thins long trials evenly, so memory stays "
        "flat however large the folder; 0 = all",
    )
    parser.add_argument(
        "--search",
        choices=("halving", "exhaustive"),
        default="halving",
        help="grid search: successive halving (default: drops hopeless settings after small "
        "fits) or exhaustive (every setting on every fold)",
    )
    parser.add_argument(
        "--cluster",
        metavar="ADDRESS",
        default=None,
        help="run the grid search on Dask: a scheduler address (tcp://host:8786) or 'local' "
        "(worker processes on this machine); needs pip install 'spectrogui[cluster]'",
    )
    parser.add_argument(
        "--json", action="store_true", help="end with one JSON object summarising the run"
    )


class _Bar:
    """A one-line text progress bar on stderr."""

    def __init__(self, stream) -> None:
        self.stream = stream
        self.lock = threading.Lock()
        self.last = -1

    def __call__(self, fraction: float, message: str) -> None:
        pct = int(100 * fraction)
        with self.lock:
            if pct == self.last and fraction < 1.0:
                return
            self.last = pct
            n = pct // 4
            self.stream.write(f"\r[{'#' * n}{'.' * (25 - n)}] {pct:3d}% {message[:40]:<40}")
            if fraction >= 1.0:
                self.stream.write("\n")
            self.stream.flush()


def _out_problem(out) -> str | None:
    """What stops the model being saved at ``out``, or None (checked before training)."""
    from pathlib import Path

    from spectrogui.core.session.file_access import folder_problem

    out = Path(out)
    if out.is_dir():
        return f"--out {out} is a folder: name the model file (e.g. {out}/model.sgmodel)."
    problem = folder_problem(out)
    return f"--out {out} cannot be written: {problem}" if problem else None


def run(args) -> int:
    """Load, train, save, print; 0 on success, 1 on bad input. With ``--cluster`` the
    Dask client is connected first (a wrong address fails in seconds, before any data is
    read) and closed at the end."""
    if not getattr(args, "cluster", None):
        return _run(args, None)
    from spectrogui.core.model.cluster import ClusterError, connect

    try:
        client, local = connect(args.cluster)
    except ClusterError as err:
        sys.stderr.write(f"spectrogui train: {err}\n")
        return 1
    try:
        workers = len(client.scheduler_info().get("workers", {}))
        sys.stderr.write(
            f"spectrogui train: grid search on the Dask cluster at "
            f"{client.scheduler.address} ({workers} workers)\n"
        )
        return _run(args, client)
    finally:
        client.close()
        if local is not None:
            local.close()


def _run(args, client) -> int:
    import numpy as np

    from spectrogui.core.model.dataset import DatasetError, load_dataset
    from spectrogui.core.model.model_file import save_model
    from spectrogui.core.model.parquet_dataset import ParquetDatasetError
    from spectrogui.core.model.training import TrainingConfig, TrainingError, train

    def fail(msg: str, code: int = 1) -> int:
        sys.stderr.write(
            f"\nspectrogui train: {msg}\n" if bar.last >= 0 else f"spectrogui train: {msg}\n"
        )
        return code

    bar = _Bar(sys.stderr)
    problem = _out_problem(args.out)
    if problem:  # before training, not after minutes of it
        return fail(problem)
    try:
        comps = parse_components(args.components)
    except ValueError as err:
        return fail(f"--components: {err}.")
    if args.max_train_spectra < 0:
        return fail("--max-train-spectra must be 0 (all) or a number of spectra.", 2)
    from pathlib import Path

    try:
        ds = load_dataset(
            args.data,
            label_column=args.label_column,
            group_column=args.group_column,
            object_column=args.object_column,
            max_spectra=args.max_train_spectra or None,
            # a Parquet folder may take minutes to stream: show it (files are quick)
            progress=bar if any(Path(d).is_dir() for d in args.data) else None,
        )
    except ParquetDatasetError as err:
        return fail(str(err), 2)
    except (DatasetError, ValueError) as err:
        return fail(str(err))
    for note in ds.notes:
        if "dropped" in note or "left out" in note or "reflectance values" in note:
            sys.stderr.write(f"spectrogui train: warning: {note}\n")
        elif "--max-train-spectra" in note:  # a Parquet folder was sampled: say how much
            sys.stderr.write(f"spectrogui train: note: {note}\n")
    from spectrogui.core.model.chain import PREPROCESSINGS

    preps = tuple(args.preprocessing) if args.preprocessing else tuple(PREPROCESSINGS)
    extra = {
        "preprocessings": preps,
        "baselines": True,
        "search": getattr(args, "search", "halving"),
        "cluster": client,
    }
    results = []
    for split in dict.fromkeys(args.split):
        config = TrainingConfig(
            models=tuple(args.models),
            components=comps,
            folds=args.folds,
            split=split,
            seed=args.seed,
            **extra,
        )
        bar.last = -1
        try:
            results.append(train(ds, config, progress=bar))
        except (TrainingError, ValueError) as err:
            return fail(str(err))
    result = results[0]
    try:
        path = save_model(result.model, args.out)
    except OSError as err:
        return fail(f"{args.out}: cannot write the model ({err.strerror or err}).")
    for r in results:
        print(f"Table I, {r.split} split:")
        print(r.format_table())
        for note in r.notes:
            if note.startswith("object split"):
                print(f"note: {note}")
    print(f"best: {result.model.name}, test accuracy {100 * result.best.test_accuracy:.2f} %")
    print(f"saved {path} (model id {result.model.model_id})")
    if args.json:
        d = result.to_dict()
        d["model_file"] = str(path)
        d["protocols"] = {
            r.split: {
                key: r.to_dict()[key]
                for key in (
                    "test_accuracy",
                    "best_model",
                    "baselines",
                    "ece",
                    "reliability",
                    "confident_wrong_rate",
                    "decision_accuracy",
                    "decision_rate",
                    "unknown_rate",
                    "table",
                )
            }
            for r in results
        }
        print(
            json.dumps(
                _jsonable(d),
                default=lambda o: o.tolist() if isinstance(o, np.ndarray) else str(o),
            )
        )
    return 0


def _jsonable(obj):
    """NaN/inf -> None, so the JSON line is standard JSON."""
    import math

    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj
