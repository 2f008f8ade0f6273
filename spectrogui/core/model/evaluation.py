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

__all__ = ["EvaluationResult", "evaluate", "sequence_accuracy", "shift_warnings"]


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
    #: fraction of spectra the model's open set calls unknown (unlike all training data)
    unknown_rate: float = 0.0
    #: Bayes filter per trial, decided at kappa only (see :func:`~.training.trial_outcomes`)
    confident_wrong_rate: float = 0.0
    decision_accuracy: float | None = None
    #: fraction of trials decided at kappa (None without trials)
    decision_rate: float | None = None
    trials: int = 0
    decided: int = 0
    unknown_trials: int = 0
    ece: float = float("nan")
    reliability: list[dict] = field(default_factory=list)
    #: one line each: data unlike what the model was trained on, or the training data
    warnings: list[str] = field(default_factory=list)
    #: accuracy of known-label spectra the open set accepts
    accepted_accuracy: float | None = None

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
            "unknown_rate": self.unknown_rate,
            "confident_wrong_rate": self.confident_wrong_rate,
            "decision_accuracy": self.decision_accuracy,
            "decision_rate": self.decision_rate,
            "trials": self.trials,
            "decided": self.decided,
            "unknown_trials": self.unknown_trials,
            "ece": None if not np.isfinite(self.ece) else self.ece,
            "reliability": self.reliability,
            "accepted_accuracy": self.accepted_accuracy,
            "warnings": self.warnings,
        }


def _labels(model, dataset: Dataset) -> np.ndarray:
    index = {c: i for i, c in enumerate(model.classes)}
    return np.array([index.get(c, -1) for c in dataset.y.tolist()], dtype=np.int64)


def _sequence_from_proba(
    P: np.ndarray,
    y: np.ndarray,
    groups: np.ndarray,
    max_n: int,
    floor: float,
    prior: np.ndarray | None = None,
) -> list[float] | None:
    logp = np.log(np.maximum(P, floor))
    if prior is not None:  # likelihoods: the training prior divided out (argmax only)
        logp = logp - np.log(prior)[None, :]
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
    return _sequence_from_proba(
        P,
        _labels(model, dataset),
        dataset.groups,
        int(max_n),
        floor,
        getattr(model, "class_prior", None),
    )


#: Below this fraction of the model's wavelength range covered by the data, a warning.
MIN_OVERLAP = 0.9


def shift_warnings(model, dataset: Dataset, source_wavelengths=None) -> list[str]:
    """One line per reason the scores may not mean what they seem: the data covers less
    than :data:`MIN_OVERLAP` of the model's wavelength range (NaN there after loading on
    the model's grid), the data was on another wavelength grid (interpolated: another
    instrument or grid), or some spectra are the model's training spectra."""
    out: list[str] = []
    chain = model.chain
    usable = chain.usable
    wl = model.wavelengths
    X = dataset.X
    covered = np.isfinite(X[:, usable]).mean(axis=0) >= 0.99
    frac = float(covered.mean()) if covered.size else 0.0
    if frac < MIN_OVERLAP:
        have = wl[usable][covered]
        span = f"{have[0]:.0f}-{have[-1]:.0f} nm" if have.size else "none"
        out.append(
            f"the data covers {100 * frac:.0f} % of the model's wavelengths "
            f"({wl[usable][0]:.0f}-{wl[usable][-1]:.0f} nm; data: {span}): missing "
            "wavelengths read as 0, so scores are not comparable."
        )
    if source_wavelengths is not None:
        src = np.asarray(source_wavelengths, dtype=float)
        if src.shape != wl.shape or not np.allclose(src, wl, rtol=0, atol=1e-6):
            out.append(
                f"the data is on another wavelength grid ({src.size} values, "
                f"{src[0]:.1f}-{src[-1]:.1f} nm) than the model ({wl.size} values, "
                f"{wl[0]:.1f}-{wl[-1]:.1f} nm): another instrument or grid, interpolated."
            )
    if getattr(model, "data_sha256", "") and model.data_sha256 == dataset.fingerprint():
        out.append("this is the data the model was trained on (same fingerprint).")
    rows = getattr(model, "train_rows", None)
    if rows is not None and rows.size:
        from spectrogui.core.model.trained import row_hashes

        seen = np.isin(row_hashes(X), rows)
        if seen.any():
            out.append(
                f"{int(seen.sum())} of {len(dataset)} spectra were in the model's training "
                "split: their scores are not held-out figures."
            )
    return out


def evaluate(
    model,
    dataset: Dataset,
    *,
    max_n: int = 10,
    kappa: float = 0.95,
    source_wavelengths=None,
) -> EvaluationResult:
    """Accuracy, macro-F1, confusion, calibration, the open set's unknown rate, the filter's
    sequence accuracy and its decisions per trial (at ``kappa`` only) of ``model`` on
    ``dataset`` (whose spectra must be on the model's grid: use ``load_dataset(...,
    wavelengths=model.wavelengths)``), with :func:`shift_warnings` (``source_wavelengths``:
    the data's own grid before loading, if known)."""
    from spectrogui.core.model.training import _macro_f1, _top_label_ece, trial_outcomes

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
    prior = getattr(model, "class_prior", None)
    seq = _sequence_from_proba(P, y, dataset.groups, max_n, 1e-3, prior)
    unk = model.unknown(dataset.X) if hasattr(model, "unknown") else np.zeros(len(y), bool)
    outcomes = trial_outcomes(
        P,
        y,
        dataset.groups,
        prior=prior,
        temper=float(getattr(model, "temper", 1.0)),
        kappa=kappa,
        unknown=unk,
    )
    ece, reliability = _top_label_ece(P[known], y[known]) if known.any() else (np.nan, [])
    ok = known & ~unk
    return EvaluationResult(
        acc,
        f1,
        int(len(dataset)),
        conf,
        list(model.classes),
        seq,
        unknown,
        unknown_rate=float(unk.mean()),
        confident_wrong_rate=float(outcomes["confident_wrong_rate"]),
        decision_accuracy=outcomes["decision_accuracy"],
        decision_rate=outcomes["decision_rate"] if outcomes["trials"] else None,
        trials=int(outcomes["trials"]),
        decided=int(outcomes["decided"]),
        unknown_trials=int(outcomes["unknown_trials"]),
        ece=float(ece),
        reliability=reliability,
        warnings=shift_warnings(model, dataset, source_wavelengths),
        accepted_accuracy=float(np.mean(pred[ok] == y[ok])) if ok.any() else None,
    )
