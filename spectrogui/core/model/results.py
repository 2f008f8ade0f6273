"""What training returns: Table I rows, training-history curves, the best model."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from spectrogui.core.model.estimators import MODEL_NAMES

__all__ = ["ResultRow", "TrainingResult"]


@dataclass
class ResultRow:
    """One estimator's best configuration (a row of the paper's Table I + Table II).

    Accuracies are fractions 0..1; ``size_bytes`` is the saved model's size and
    ``inference_us`` the median live latency per spectrum (microseconds).
    """

    model: str
    components: int
    params: dict[str, Any]
    cv_accuracy: float
    train_accuracy: float
    test_accuracy: float
    test_macro_f1: float
    size_bytes: int = 0
    inference_us: float = 0.0
    preprocessing: str = "mean"

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable dict."""
        return asdict(self)


@dataclass
class TrainingResult:
    """Everything a training run produced (see :func:`~.training.train`)."""

    table: list[ResultRow]
    curves: dict[str, dict[int, float]]
    best: ResultRow
    confusion: np.ndarray
    classes: list[str]
    per_class_accuracy: dict[str, float]
    model: Any
    models: dict[str, Any]
    split: str
    n_train: int
    n_test: int
    seconds: float = 0.0
    notes: list[str] = field(default_factory=list)
    #: plain baselines fitted on the same training split: ``{name: test accuracy}``
    baselines: dict[str, float] = field(default_factory=dict)
    #: the best model's top-label expected calibration error on the test split (0..1)
    ece: float = float("nan")
    #: its reliability table: ``[{"confidence", "accuracy", "count"}]`` per bin
    reliability: list[dict] = field(default_factory=list)
    #: Bayes filter on each held-out trial (decided at kappa only): wrong decisions as a
    #: fraction of decided trials, right decisions as a fraction of all trials
    confident_wrong_rate: float = float("nan")
    decision_accuracy: float = float("nan")
    #: fraction of held-out trials the filter decided (at kappa)
    decision_rate: float = float("nan")
    #: fraction of test spectra the open set calls unknown
    unknown_rate: float = float("nan")
    held_out_trials: int = 0
    decided_trials: int = 0

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable summary (no model arrays)."""
        return {
            "table": [r.to_dict() for r in self.table],
            "curves": {m: {str(k): v for k, v in c.items()} for m, c in self.curves.items()},
            "best": self.best.to_dict(),
            "confusion": self.confusion.tolist(),
            "classes": self.classes,
            "per_class_accuracy": self.per_class_accuracy,
            "model_id": self.model.model_id,
            "split": self.split,
            "n_train": self.n_train,
            "n_test": self.n_test,
            "seconds": self.seconds,
            "notes": self.notes,
            "test_accuracy": self.best.test_accuracy,
            "best_model": self.best.model,
            "baselines": self.baselines,
            "ece": self.ece,
            "reliability": self.reliability,
            "confident_wrong_rate": self.confident_wrong_rate,
            "decision_accuracy": self.decision_accuracy,
            "decision_rate": self.decision_rate,
            "unknown_rate": self.unknown_rate,
            "held_out_trials": self.held_out_trials,
            "decided_trials": self.decided_trials,
            "temper": getattr(self.model, "temper", 1.0),
        }

    def format_table(self) -> str:
        """Table I as text: model, NMF components, CV/train/test accuracy, test macro-F1
        (percent), size and inference time."""
        head = (
            f"{'Model':<12} {'Prep':<4} {'NMF':>4} {'CV Acc':>7} {'Train Acc':>9} "
            f"{'Test Acc':>8} {'Test F-1':>8} {'Size':>9} {'Infer':>8}  Params"
        )
        lines = [head, "-" * len(head)]
        for r in self.table:
            mark = " *" if r is self.best else ""
            params = ", ".join(f"{k}={v}" for k, v in r.params.items())
            lines.append(
                f"{MODEL_NAMES.get(r.model, r.model):<12} {r.preprocessing:<4} "
                f"{r.components if r.components else '-':>4} "
                f"{100 * r.cv_accuracy:>7.2f} {100 * r.train_accuracy:>9.2f} "
                f"{100 * r.test_accuracy:>8.2f} {100 * r.test_macro_f1:>8.2f} "
                f"{r.size_bytes / 1024:>7.1f}kB {r.inference_us:>6.1f}us  "
                f"{params}{mark}"
            )
        lines.append(
            f"split: {self.split}, {self.n_train} training / {self.n_test} test "
            f"spectra; * = best by CV accuracy"
        )
        if self.baselines:
            lines.append(
                "baselines (same split): "
                + ", ".join(f"{k} {100 * v:.2f}" for k, v in self.baselines.items())
            )
        if self.held_out_trials:
            lines.append(
                f"best model on held-out trials: ECE {100 * self.ece:.1f} %, unknown "
                f"{100 * self.unknown_rate:.1f} % of spectra; Bayes filter (temper "
                f"{getattr(self.model, 'temper', 1.0):g}) decided {self.decided_trials} of "
                f"{self.held_out_trials} trials ({100 * self.decision_rate:.0f} %), right {100 * self.decision_accuracy:.1f} % "
                f"of trials, confident-wrong {100 * self.confident_wrong_rate:.1f} % of "
                "decided"
            )
        return "\n".join(lines)
