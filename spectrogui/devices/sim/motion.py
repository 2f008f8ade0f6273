"""Time-parameterised straight-line motion, shared by the simulated arm and gripper.

A motion is evaluated from the clock (``time.monotonic_ns``), so no thread has to step it:
whoever asks where the fingers or the TCP are computes it from the elapsed time.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

__all__ = ["Motion"]


@dataclass(frozen=True)
class Motion:
    """Constant-velocity interpolation from ``start`` to ``end``.

    ``start`` and ``end``: float arrays of equal shape (e.g. (6,) for a pose in metres and
    radians, (1,) for a finger opening in mm). The motion begins at ``t0_ns`` (on
    ``time.monotonic_ns``'s clock) and takes ``duration_ns`` (0 for a motion that is already
    at rest). Before ``t0_ns`` it is at ``start``; after the end at ``end``.
    """

    start: np.ndarray
    end: np.ndarray
    t0_ns: int
    duration_ns: int

    @staticmethod
    def still(value, t_ns: int | None = None) -> Motion:
        """A motion that stays at ``value`` (array-like) from ``t_ns`` (default now) on."""
        v = np.array(value, dtype=np.float64, ndmin=1)
        v.setflags(write=False)
        return Motion(v, v, time.monotonic_ns() if t_ns is None else int(t_ns), 0)

    @staticmethod
    def linear(start, end, speed: float, t0_ns: int | None = None, metric=None) -> Motion:
        """A motion from ``start`` to ``end`` at ``speed`` (units of ``metric`` per second).

        ``metric(start, end)`` gives the path length (default: Euclidean norm of the
        difference); ``speed`` must be > 0.
        """
        a = np.array(start, dtype=np.float64, ndmin=1)
        b = np.array(end, dtype=np.float64, ndmin=1)
        a.setflags(write=False)
        b.setflags(write=False)
        length = float(np.linalg.norm(b - a)) if metric is None else float(metric(a, b))
        duration_ns = int(round(length / speed * 1e9)) if length > 0 else 0
        t0 = time.monotonic_ns() if t0_ns is None else int(t0_ns)
        return Motion(a, b, t0, duration_ns)

    @property
    def end_ns(self) -> int:
        """When the motion arrives at ``end`` (monotonic ns)."""
        return self.t0_ns + self.duration_ns

    def fraction(self, t_ns: int) -> float:
        """Progress in [0, 1] at ``t_ns``."""
        if self.duration_ns <= 0 or t_ns >= self.t0_ns + self.duration_ns:
            return 1.0
        if t_ns <= self.t0_ns:
            return 0.0
        return (t_ns - self.t0_ns) / self.duration_ns

    def at(self, t_ns: int) -> np.ndarray:
        """Position at ``t_ns``, same shape as ``start`` (a new array)."""
        f = self.fraction(t_ns)
        if f >= 1.0:
            return self.end.copy()
        return self.start + (self.end - self.start) * f

    def moving(self, t_ns: int) -> bool:
        """True while ``t_ns`` lies before the end of a motion of non-zero length."""
        return self.duration_ns > 0 and t_ns < self.end_ns

    def time_to_reach(self, value: float, index: int = 0) -> int | None:
        """When component ``index`` passes ``value`` (monotonic ns), or None if it never does."""
        a = float(self.start[index])
        b = float(self.end[index])
        if a == b:
            return self.t0_ns if a == value else None
        f = (value - a) / (b - a)
        if not 0.0 <= f <= 1.0:
            return None
        return self.t0_ns + int(round(f * self.duration_ns))
