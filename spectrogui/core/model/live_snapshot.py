"""What the live engine (:mod:`.live_engine`) shows: the snapshot the live panel pulls on
its timer, and the latency figures in it. Plain frozen data, copied out under the engine's
lock; Qt-free."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["LatencyStats", "LiveSnapshot"]


@dataclass(frozen=True)
class LatencyStats:
    """Latency of the live path over the last ``n`` classified spectra, ms (NaN before any).

    ``p50_ms``/``p99_ms``: from the spectrum's arrival at the hub to the belief updated
    (includes waiting in the queue); ``compute_p50_ms``/``compute_p99_ms``: reflectance,
    model and filter only.
    """

    p50_ms: float = float("nan")
    p99_ms: float = float("nan")
    compute_p50_ms: float = float("nan")
    compute_p99_ms: float = float("nan")
    n: int = 0


@dataclass(frozen=True)
class LiveSnapshot:
    """What the live panel shows, copied out under the engine's lock.

    ``version`` increases with every change worth a redraw (the counters below may change
    without it). ``state`` is one of :data:`~.live_engine.STATES`,
    ``message`` one line for the operator. ``classes``: the model's class ids (empty without
    a model); ``probabilities``/``belief``: (k,) float arrays (None before the first update
    since the reset). ``decision``: class id or None; ``confidence``: the belief of the
    decided class when it was decided; ``decided_by``: "kappa" or "samples";
    ``decided_at_s``: seconds from the trial start (reset) to the decision,
    ``decided_after``: the spectra it took.
    ``n_updates``: filter updates since the reset. ``history_t``: (m,) seconds since the
    reset, starting with the uniform prior at 0 s; ``history``: (m, len(history_classes))
    belief of the top classes (by current belief). ``processed``/``dropped``/``out_of_view``: spectra classified, dropped by the
    full queue, and skipped because nothing was in view, since :meth:`start`.
    """

    version: int
    state: str
    message: str
    model_name: str = ""
    model_id: str = ""
    classes: tuple[str, ...] = ()
    probabilities: np.ndarray | None = None
    belief: np.ndarray | None = None
    decision: str | None = None
    confidence: float | None = None
    decided_by: str | None = None
    decided_at_s: float | None = None
    decided_after: int = 0
    n_updates: int = 0
    kappa: float = 0.95
    max_samples: int = 30
    in_view: bool = False
    history_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    history_classes: tuple[str, ...] = ()
    history: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    latency: LatencyStats = field(default_factory=LatencyStats)
    processed: int = 0
    dropped: int = 0
    out_of_view: int = 0
    #: most of this trial's spectra are unlike anything the model was trained on
    unknown: bool = False
    #: spectra of this trial the open set rejected
    n_unknown: int = 0
    #: the object left since the belief started (the fingers let go, or out of view for
    #: ``rearm_s``): the decision (if any) is the last object's; after a release nothing
    #: is classified until a new approach or grasp
    released: bool = False
    #: mean NIR reflectance of the newest spectrum (default gate only; NaN before one)
    level: float = float("nan")
    #: the in-view level of the default gate (NaN with another gate)
    min_level: float = float("nan")
