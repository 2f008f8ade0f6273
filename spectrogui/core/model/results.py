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
        }

    def format_table(self) -> str:
        """Table I as text: model, NMF components, CV/train/test accuracy, test macro-F1
        (percent), size and inference time."""
        head = (
            f"{'Model':<11} {'NMF':>4} {'CV Acc':>7} {'Train Acc':>9} {'Test Acc':>8} "
            f"{'Test F-1':>8} {'Size':>9} {'Infer':>8}  Params"
        )
        lines = [head, "-" * len(head)]
        for r in self.table:
            mark = " *" if r is self.best else ""
            params = ", ".join(f"{k}={v}" for k, v in r.params.items())
            lines.append(
                f"{MODEL_NAMES.get(r.model, r.model):<11} {r.components:>4} "
                f"{100 * r.cv_accuracy:>7.2f} {100 * r.train_accuracy:>9.2f} "
                f"{100 * r.test_accuracy:>8.2f} {100 * r.test_macro_f1:>8.2f} "
                f"{r.size_bytes / 1024:>7.1f}kB {r.inference_us:>6.1f}us  "
                f"{params}{mark}"
            )
        lines.append(
            f"split: {self.split}, {self.n_train} training / {self.n_test} test "
            f"spectra; * = best by CV accuracy"
        )
        return "\n".join(lines)
