"""Time left of a training, from the fraction of its work done and the time elapsed.

The training reports ``fraction`` (0..1 of its fits, refits and tests) as work completes;
the remaining time is estimated as ``elapsed * (1 - fraction) / fraction`` once enough
work is done to judge (the first fits include start-up costs). Qt-free: the tab feeds it
the progress signal and a clock.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

__all__ = ["Eta", "format_duration"]


def format_duration(seconds: float) -> str:
    """Seconds as "45 s", "3 min 05 s" or "1 h 02 min"."""
    if not math.isfinite(seconds) or seconds < 0:
        return "-"
    s = int(round(seconds))
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s // 3600} h {(s % 3600) // 60:02d} min"


class Eta:
    """Estimate of the time left. ``clock`` returns seconds (default ``time.monotonic``).

    :meth:`start` at the beginning, :meth:`update` with each progress fraction;
    :meth:`remaining` is None until ``min_fraction`` of the work is done and ``min_seconds``
    have passed.
    """

    def __init__(
        self,
        clock: Callable[[], float] = time.monotonic,
        *,
        min_fraction: float = 0.01,
        min_seconds: float = 1.0,
    ) -> None:
        self.clock = clock
        self.min_fraction = min_fraction
        self.min_seconds = min_seconds
        self.t0 = clock()
        self.fraction = 0.0

    def start(self) -> None:
        """Begin timing a new training."""
        self.t0 = self.clock()
        self.fraction = 0.0

    def update(self, fraction: float) -> None:
        """Record the fraction (0..1) of the work done now; never goes back."""
        self.fraction = max(self.fraction, min(1.0, max(0.0, float(fraction))))

    @property
    def elapsed(self) -> float:
        """Seconds since :meth:`start`."""
        return max(0.0, self.clock() - self.t0)

    def remaining(self) -> float | None:
        """Estimated seconds left, or None while too little is done to judge."""
        f, t = self.fraction, self.elapsed
        if f >= 1.0:
            return 0.0
        if f < self.min_fraction or t < self.min_seconds:
            return None
        return t * (1.0 - f) / f

    def text(self) -> str:
        """What the tab shows: "about 42 s left (1 min 05 s elapsed)" or "estimating the
        time left… (3 s elapsed)"."""
        left = self.remaining()
        elapsed = format_duration(self.elapsed)
        if left is None:
            return f"estimating the time left… ({elapsed} elapsed)"
        return f"about {format_duration(left)} left ({elapsed} elapsed)"
