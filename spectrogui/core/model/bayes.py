"""The discrete Bayes (histogram) filter that turns per-spectrum probabilities into a decision.

At trial start the belief is the training class prior (:meth:`BayesFilter.reset`; uniform
without one). Each spectrum's class probabilities ``p`` (the calibrated classifier output, a
*posterior* under the training class frequencies) update it::

    belief <- belief * (max(p, floor) / prior) ** temper,   normalised

so the prior is counted once, at the start, and after one untempered spectrum the belief is
the classifier's own posterior ``p``:

* ``p / prior`` is the likelihood ``p(z | x)`` up to a constant (Bayes' rule backwards):
  without the division the training prior (SLURP is 45:1 imbalanced) would be multiplied
  in again at every update; starting from a uniform belief instead would drop it altogether
  (on SLURP's trial split that made the filter's trial verdict worse than the classifier's);
* ``temper`` (0 < t <= 1) discounts evidence: consecutive spectra of one grasp are nearly the
  same measurement, not independent ones, so ``n`` of them carry far less than ``n`` times
  the evidence of one. Training fits it on held-out trials (:func:`fit_temper`: the value
  that decides the most trials at ``kappa`` with at most 10 % of the decisions wrong), so a
  belief of 0.95 is not reached after three spectra whatever they say;
* the floor keeps one bad spectrum from zeroing a class for good.

There is no motion step: the material does not change during a grasp. A decision is made
once the largest belief reaches ``kappa`` (or, if ``max_samples`` is set, after that many
updates). Spectra the model's open set calls *unknown* (:mod:`.openset`) are not evidence
for any known class: :meth:`BayesFilter.update` with ``unknown=True`` only counts them, and
a trial whose in-view spectra are mostly unknown is an unknown object
(:attr:`BayesFilter.is_unknown`).

The filter does not know whether an object is in view: the caller (the live engine) must call
:meth:`update` only while one is (e.g. the gripper is closing on or holding an object, or
the spectrum is brighter than the empty-gripper signature) and :meth:`reset` at the start
of every trial.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "BayesFilter",
    "PresenceGate",
    "fit_temper",
    "run_filter",
    "TEMPERS",
    "MAX_CONFIDENT_WRONG",
]

#: Temper exponents :func:`fit_temper` chooses from (log-spaced, 1 = independent spectra).
TEMPERS = tuple(float(f"{t:.3g}") for t in np.logspace(0.0, -3.0, 31))
#: Largest share of decided held-out trials :func:`fit_temper` lets be wrong.
MAX_CONFIDENT_WRONG = 0.10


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
    prior : (n_classes,) or None
        Training class frequencies the probabilities were computed under (divided out);
        None = uniform.
    temper : float in (0, 1]
        Evidence exponent per spectrum (1 = independent spectra).
    unknown_fraction : float
        A trial is unknown once more than this fraction of its spectra (at least 3) are.
    """

    def __init__(
        self,
        n_classes: int,
        *,
        floor: float = 1e-3,
        kappa: float = 0.95,
        max_samples: int | None = 30,
        prior=None,
        temper: float = 1.0,
        unknown_fraction: float = 0.5,
    ) -> None:
        if int(n_classes) < 1:
            raise ValueError(f"a filter needs at least one class, got {n_classes}.")
        if not 0.0 < float(floor) < 1.0:
            raise ValueError(f"floor must be between 0 and 1, got {floor}.")
        if not 0.0 < float(kappa) <= 1.0:
            raise ValueError(f"kappa must be in (0, 1], got {kappa}.")
        if max_samples is not None and int(max_samples) < 1:
            raise ValueError(f"max_samples must be at least 1 or None, got {max_samples}.")
        if not 0.0 < float(temper) <= 1.0:
            raise ValueError(f"temper must be in (0, 1], got {temper}.")
        self.n_classes = int(n_classes)
        self.temper = float(temper)
        self.unknown_fraction = float(unknown_fraction)
        pr = np.full(self.n_classes, 1.0) if prior is None else np.asarray(prior, float).ravel()
        if pr.shape != (self.n_classes,) or not np.all(pr > 0):
            raise ValueError("prior must be positive, one value per class.")
        self.prior = pr / pr.sum()
        self.floor = float(floor)
        self.kappa = float(kappa)
        self.max_samples = None if max_samples is None else int(max_samples)
        self._belief = np.empty(self.n_classes)
        self.reset()

    def reset(self) -> None:
        """Belief = the training prior, no updates, no decision (call at the start of every
        trial)."""
        self._belief[:] = self.prior
        self.n_updates = 0
        self.n_unknown = 0
        self._decision: int | None = None

    @property
    def belief(self) -> np.ndarray:
        """Current posterior (n_classes,), sums to 1 (a copy)."""
        return self._belief.copy()

    @property
    def is_unknown(self) -> bool:
        """True when most of the trial's spectra (at least 3) were unknown to the model."""
        seen = self.n_updates + self.n_unknown
        return self.n_unknown >= 3 and self.n_unknown > self.unknown_fraction * seen

    def update(self, probabilities, unknown: bool = False) -> np.ndarray:
        """Fold in one observation's class probabilities (n_classes,); returns the belief.

        Non-finite or negative entries count as the floor. Updates after a decision still
        refine the belief but do not change the decision. ``unknown=True`` (the open set
        knows nothing like the spectrum): counted, the belief is left as it is.
        """
        p = np.asarray(probabilities, dtype=np.float64).ravel()
        if p.shape[0] != self.n_classes:
            raise ValueError(f"got {p.shape[0]} probabilities for {self.n_classes} classes.")
        if unknown:
            self.n_unknown += 1
            return self.belief
        p = np.where(np.isfinite(p), p, 0.0)
        like = np.maximum(p, self.floor) / self.prior
        if self.temper != 1.0:
            like = like**self.temper
        post = self._belief * like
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


def _log_likelihood(P: np.ndarray, prior: np.ndarray, floor: float) -> np.ndarray:
    return np.log(np.maximum(P, floor)) - np.log(prior)[None, :]


def run_filter(
    P: np.ndarray,
    *,
    prior=None,
    temper: float = 1.0,
    floor: float = 1e-3,
    kappa: float = 0.95,
    unknown: np.ndarray | None = None,
    unknown_fraction: float = 0.5,
) -> tuple[int | None, float, int, bool]:
    """The filter over one trial's consecutive probabilities ``P`` (n, k), in order:
    ``(decision or None, belief of the decided/top class, updates until the decision (or
    all), unknown object?)``. Decisions only at ``kappa``; ``unknown`` (n,) bool marks
    spectra the open set rejects (skipped; the trial is unknown when they are the majority,
    as :attr:`BayesFilter.is_unknown`)."""
    P = np.asarray(P, dtype=np.float64)
    k = P.shape[1]
    pr = np.full(k, 1.0 / k) if prior is None else np.asarray(prior, float) / np.sum(prior)
    mask = np.zeros(P.shape[0], bool) if unknown is None else np.asarray(unknown, bool)
    n_unk = int(mask.sum())
    is_unknown = n_unk >= 3 and n_unk > unknown_fraction * P.shape[0]
    L = temper * _log_likelihood(P[~mask], pr, floor)
    if is_unknown or L.shape[0] == 0:
        return None, float("nan"), 0, is_unknown
    C = np.log(pr)[None, :] + np.cumsum(L, axis=0)  # the prior once, at the start
    C -= C.max(axis=1, keepdims=True)
    B = np.exp(C)
    B /= B.sum(axis=1, keepdims=True)
    top = B.max(axis=1)
    hit = np.flatnonzero(top >= kappa)
    if hit.size:
        i = int(hit[0])
        return int(B[i].argmax()), float(top[i]), i + 1, False
    return None, float(top[-1]), int(B.shape[0]), False


def fit_temper(
    sequences: list[tuple[np.ndarray, np.ndarray]],
    prior=None,
    *,
    floor: float = 1e-3,
    kappa: float = 0.95,
    max_wrong: float = MAX_CONFIDENT_WRONG,
    tempers=TEMPERS,
    unknown: list[np.ndarray] | None = None,
) -> float:
    """The temper that decides the most held-out trials while keeping the belief honest.

    ``sequences``: per held-out trial ``(P (n, k) consecutive probabilities, y (n,) true
    class indices)``; ``unknown``: per trial the (n,) open-set flags (skipped spectra, as
    live). For every candidate temper the filter runs over each trial, deciding at
    ``kappa`` only; among the tempers whose wrong decisions are at most ``max_wrong`` of the
    decided trials, the one deciding the most trials wins (ties: the largest, which decides
    soonest). Without data 1.0; when none qualifies, the smallest candidate (the fewest
    decisions)."""
    seqs = [(np.asarray(P, float), np.asarray(y)) for P, y in sequences if len(y)]
    masks = (
        [None] * len(seqs)
        if unknown is None
        else [np.asarray(u, bool) for (u, (_P, y)) in zip(unknown, sequences) if len(y)]
    )
    if not seqs:
        return 1.0
    k = seqs[0][0].shape[1]
    pr = np.full(k, 1.0 / k) if prior is None else np.asarray(prior, float) / np.sum(prior)
    ordered = sorted((float(t) for t in tempers), reverse=True)
    best, best_decided = ordered[-1], 0
    for t in ordered:
        decided = wrong = 0
        for (P, y), u in zip(seqs, masks):
            dec, _b, _n, _u = run_filter(P, prior=pr, temper=t, floor=floor, kappa=kappa, unknown=u)
            if dec is not None:
                decided += 1
                wrong += int(dec != np.bincount(y).argmax())
        if decided > best_decided and wrong <= max_wrong * decided + 1e-9:
            best, best_decided = t, decided
    return best


class PresenceGate:
    """Is an object in front of the probe? For every material: metal, glass, clear plastic.

    The NIR level alone (:class:`~.live_engine.SignalGate`, mean 780-1000 nm >= 0.1) misses
    what reflects little diffusely: bare aluminium and steel read ~0.01-0.02 in SLURP, glass
    and PET ~0.02-0.04, as dim as the empty probe. What every object does is *change* the
    reading from the empty probe's (room light only): it reflects the probe's lamp
    (diffusely or as a glint), shadows the room light, or both. So the gate keeps the empty
    probe's reflectance as its signature (:meth:`learn_empty`: a reading with nothing in
    view, e.g. at HOME or PRE-GRASP with the fingers open; one signature per ``key``, so the
    room seen from HOME and from 100 mm above an object are both "empty") and calls an
    object in view when the reading departs from *every* signature by ``min_change``
    (median absolute difference over ``band_nm``, reflectance units) or its level changes
    by more than ``min_ratio`` either way. Without a signature it falls back to the level
    rule: median reflectance over ``band_nm`` >= ``min_level``. Called as ``gate(wavelengths
    (n,), reflectance (n,)) ->
    bool``; NaN pixels are ignored.
    """

    def __init__(
        self,
        band_nm: tuple[float, float] = (450.0, 1000.0),
        min_level: float = 0.03,
        min_change: float = 0.004,
        min_ratio: float = 0.25,
    ) -> None:
        lo, hi = float(band_nm[0]), float(band_nm[1])
        if not hi > lo:
            raise ValueError(f"gate band must be (low, high) nm with high > low, got {band_nm}")
        self.band_nm = (lo, hi)
        self.min_level = float(min_level)
        self.min_change = float(min_change)
        self.min_ratio = float(min_ratio)
        self.signatures: dict[str, np.ndarray] = {}
        self._cache: tuple[int, np.ndarray] | None = None

    def _mask(self, wavelengths: np.ndarray) -> np.ndarray:
        key = id(wavelengths)
        if self._cache is None or self._cache[0] != key:
            wl = np.asarray(wavelengths, dtype=float)
            self._cache = (key, (wl >= self.band_nm[0]) & (wl <= self.band_nm[1]))
        return self._cache[1]

    def learn_empty(
        self, wavelengths: np.ndarray, reflectance: np.ndarray, key: str = "empty"
    ) -> None:
        """Remember ``reflectance`` (n,) as the empty probe's (nothing in view) under ``key``
        (e.g. the grasp phase it was read in; a new reading replaces the key's old one)."""
        self.signatures[str(key)] = np.array(reflectance, dtype=np.float64)[self._mask(wavelengths)]

    @property
    def empty(self) -> np.ndarray | None:
        """The last learnt empty signature (band pixels), None before any."""
        return next(reversed(self.signatures.values())) if self.signatures else None

    def _departs(self, vals: np.ndarray, empty: np.ndarray) -> bool:
        ok = np.isfinite(vals) & np.isfinite(empty)
        if ok.sum() < 4:
            return False
        diff = float(np.median(np.abs(vals[ok] - empty[ok])))
        e, v = float(np.mean(empty[ok])), float(np.mean(vals[ok]))
        ratio = abs(v - e) / max(abs(e), 1e-6)
        return diff >= self.min_change or ratio >= self.min_ratio

    def level(self, wavelengths: np.ndarray, reflectance: np.ndarray) -> float:
        """Median reflectance in the band (NaN when no pixel there is usable)."""
        vals = np.asarray(reflectance)[self._mask(wavelengths)]
        vals = vals[np.isfinite(vals)]
        return float(np.median(vals)) if vals.size else float("nan")

    def __call__(self, wavelengths: np.ndarray, reflectance: np.ndarray) -> bool:
        vals = np.asarray(reflectance, dtype=np.float64)[self._mask(wavelengths)]
        sigs = [e for e in self.signatures.values() if e.shape == vals.shape]
        if not sigs:
            level = vals[np.isfinite(vals)]
            return bool(level.size >= 4 and np.median(level) >= self.min_level)
        return all(self._departs(vals, e) for e in sigs)
