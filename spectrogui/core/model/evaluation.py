"""Scoring a trained model on labelled data, per spectrum and with the Bayes filter.

:func:`sequence_accuracy` answers "how often is the filter right after n consecutive
spectra of one trial": for every group (trial) and every run of ``n`` consecutive spectra in
it, the filter starts from a uniform prior, takes the ``n`` probability vectors, and its
decision is the class of largest belief; the accuracy is averaged over all runs. (Computed
in log space with the same floor as :class:`~.bayes.BayesFilter`: the product of
``max(p, floor)`` over the run, whose argmax is the filter's.)
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from spectrogui.core.model.dataset import Dataset

__all__ = ["EvaluationResult", "evaluate", "sequence_accuracy"]


@dataclass
class EvaluationResult:
    """Scores of a model on a dataset.

    ``accuracy``, ``macro_f1``: fractions over the ``n`` spectra (labels the model does not
    know count as errors). ``confusion``: (k, k) counts, rows true class, columns predicted,
    in ``classes`` order (the model's). ``sequence_accuracy[i]``: filter decision accuracy
    with ``i + 1`` consecutive spectra per group (None without multi-spectrum groups).
    """

    accuracy: float
    macro_f1: float
    n: int
    confusion: np.ndarray
    classes: list[str]
    sequence_accuracy: list[float] | None
    unknown_labels: dict[str, int] = field(default_factory=dict)

    def to_dict(self) -> dict:
        """JSON-serialisable dict."""
        return {
            "accuracy": self.accuracy,
            "macro_f1": self.macro_f1,
            "n": self.n,
            "confusion": self.confusion.tolist(),
            "classes": self.classes,
            "sequence_accuracy": self.sequence_accuracy,
            "unknown_labels": self.unknown_labels,
        }


def _labels(model, dataset: Dataset) -> np.ndarray:
    index = {c: i for i, c in enumerate(model.classes)}
    return np.array([index.get(c, -1) for c in dataset.y.tolist()], dtype=np.int64)


def _sequence_from_proba(
    P: np.ndarray, y: np.ndarray, groups: np.ndarray, max_n: int, floor: float
) -> list[float] | None:
    logp = np.log(np.maximum(P, floor))
    order_groups: dict[str, list[int]] = {}
    for i, g in enumerate(groups.tolist()):
        order_groups.setdefault(g, []).append(i)
    if max(len(v) for v in order_groups.values()) < 2:
        return None
    out: list[float] = []
    for n in range(1, max_n + 1):
        right = total = 0
        for rows in order_groups.values():
            if len(rows) < n:
                continue
            L = logp[rows]
            c = np.vstack([np.zeros((1, L.shape[1])), np.cumsum(L, axis=0)])
            win = c[n:] - c[:-n]  # (len - n + 1, k) log belief of each run
            dec = win.argmax(axis=1)
            truth = y[rows][n - 1 :]  # a run's label: that of its last spectrum
            right += int(np.sum(dec == truth))
            total += win.shape[0]
        if total == 0:
            break
        out.append(right / total)
    return out


def sequence_accuracy(
    model,
    dataset: Dataset,
    max_n: int = 10,
    *,
    floor: float = 1e-3,
    probabilities: np.ndarray | None = None,
) -> list[float] | None:
    """Filter decision accuracy with 1..``max_n`` consecutive spectra of each group (see the
    module docstring); None if no group has two spectra. ``probabilities`` (n, k) may be
    given to reuse :meth:`predict_proba` output."""
    P = model.predict_proba(dataset.X) if probabilities is None else probabilities
    return _sequence_from_proba(P, _labels(model, dataset), dataset.groups, int(max_n), floor)


def evaluate(model, dataset: Dataset, *, max_n: int = 10) -> EvaluationResult:
    """Accuracy, macro-F1, confusion and the filter's sequence accuracy of ``model`` on
    ``dataset`` (whose spectra must be on the model's grid: use ``load_dataset(...,
    wavelengths=model.wavelengths)``)."""
    from spectrogui.core.model.training import _macro_f1

    if len(dataset) == 0:
        raise ValueError("no spectra to evaluate.")
    if dataset.X.shape[1] != model.wavelengths.shape[0]:
        raise ValueError(
            f"spectra have {dataset.X.shape[1]} wavelengths but the model "
            f"expects {model.wavelengths.shape[0]}."
        )
    P = model.predict_proba(dataset.X)
    y = _labels(model, dataset)
    pred = P.argmax(axis=1)
    k = len(model.classes)
    known = y >= 0
    conf = np.zeros((k, k), dtype=np.int64)
    np.add.at(conf, (y[known], pred[known]), 1)
    unknown: dict[str, int] = {}
    for lab in dataset.y[~known].tolist():
        unknown[lab] = unknown.get(lab, 0) + 1
    acc = float(np.mean(pred == y))
    f1 = _macro_f1(y, pred, k)
    seq = _sequence_from_proba(P, y, dataset.groups, max_n, 1e-3)
    return EvaluationResult(acc, f1, int(len(dataset)), conf, list(model.classes), seq, unknown)
