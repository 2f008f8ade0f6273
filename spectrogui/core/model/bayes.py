"""The discrete Bayes (histogram) filter that turns per-spectrum probabilities into a decision.

At trial start the belief is uniform (:meth:`BayesFilter.reset`). Each spectrum's class
probabilities ``p`` (the calibrated classifier output, used as the observation likelihood
``p(z | x)``) update it: ``belief <- belief * max(p, floor)``, normalised. The floor keeps
one bad spectrum from zeroing a class for good. There is no motion step: the material does
not change during a grasp. A decision is made once the largest belief reaches ``kappa`` or
after ``max_samples`` updates.

The filter does not know whether an object is in view: the caller (the live engine) must call
:meth:`update` only while one is (e.g. the gripper is closing on or holding an object, or
the spectrum is brighter than the empty-gripper signature) and :meth:`reset` at the start
of every trial.
"""

from __future__ import annotations

import numpy as np

__all__ = ["BayesFilter"]


class BayesFilter:
    """Recursive class belief over ``n_classes`` classes (see the module docstring).

    Parameters
    ----------
    n_classes : int (>= 1)
    floor : float in (0, 1)
        Smallest likelihood an observation can give a class.
    kappa : float in (0, 1]
        Belief at which the filter decides.
    max_samples : int or None
        Decide (the current argmax) after this many updates; None = only at ``kappa``.
    """

    def __init__(
        self,
        n_classes: int,
        *,
        floor: float = 1e-3,
        kappa: float = 0.95,
        max_samples: int | None = 30,
    ) -> None:
        if int(n_classes) < 1:
            raise ValueError(f"a filter needs at least one class, got {n_classes}.")
        if not 0.0 < float(floor) < 1.0:
            raise ValueError(f"floor must be between 0 and 1, got {floor}.")
        if not 0.0 < float(kappa) <= 1.0:
            raise ValueError(f"kappa must be in (0, 1], got {kappa}.")
        if max_samples is not None and int(max_samples) < 1:
            raise ValueError(f"max_samples must be at least 1 or None, got {max_samples}.")
        self.n_classes = int(n_classes)
        self.floor = float(floor)
        self.kappa = float(kappa)
        self.max_samples = None if max_samples is None else int(max_samples)
        self._belief = np.empty(self.n_classes)
        self.reset()

    def reset(self) -> None:
        """Uniform prior, no updates, no decision (call at the start of every trial)."""
        self._belief.fill(1.0 / self.n_classes)
        self.n_updates = 0
        self._decision: int | None = None

    @property
    def belief(self) -> np.ndarray:
        """Current posterior (n_classes,), sums to 1 (a copy)."""
        return self._belief.copy()

    def update(self, probabilities) -> np.ndarray:
        """Fold in one observation's class probabilities (n_classes,); returns the belief.

        Non-finite or negative entries count as the floor. Updates after a decision still
        refine the belief but do not change the decision.
        """
        p = np.asarray(probabilities, dtype=np.float64).ravel()
        if p.shape[0] != self.n_classes:
            raise ValueError(f"got {p.shape[0]} probabilities for {self.n_classes} classes.")
        p = np.where(np.isfinite(p), p, 0.0)
        post = self._belief * np.maximum(p, self.floor)
        total = post.sum()
        if not np.isfinite(total) or total <= 0:
            post = np.full(self.n_classes, 1.0 / self.n_classes)
            total = 1.0
        post /= total
        # keep every class reachable despite long runs of floors (no underflow to 0)
        np.maximum(post, 1e-300, out=post)
        post /= post.sum()
        self._belief[:] = post
        self.n_updates += 1
        if self._decision is None:
            top = int(np.argmax(post))
            if post[top] >= self.kappa or (
                self.max_samples is not None and self.n_updates >= self.max_samples
            ):
                self._decision = top
        return self.belief

    @property
    def decision(self) -> int | None:
        """Index of the decided class, or None while undecided."""
        return self._decision

    @property
    def decided(self) -> bool:
        """True once a decision has been made (until :meth:`reset`)."""
        return self._decision is not None
