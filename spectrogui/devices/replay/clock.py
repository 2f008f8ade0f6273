"""The replay clock: recorded times mapped onto the hub's clock, at a speed, looping or not.

Recorded time ``t`` (ns, the session's ``t_ns`` clock) of lap ``n`` plays at
``origin + (n * lap_ns + t - t0) / speed`` on ``time.monotonic_ns()``'s clock, where
``origin`` is when the first replay device opened. Every device of a replay rig shares one
clock, so the spectra, frames, gripper and arm stay in step as they were recorded.
"""

from __future__ import annotations

import bisect
import threading
import time
from collections.abc import Callable, Sequence

__all__ = ["ReplayClock"]


class ReplayClock:
    """Shared timing of a replay: ``ReplayClock(t0_ns, t1_ns, *, speed=1.0, loop=False,
    gap_s=0.5, trial_starts_ns=())``.

    ``t0_ns``..``t1_ns``: the recorded span played (ns). ``speed`` > 0 (10 plays ten times
    faster). ``loop``: start again after ``gap_s`` recorded seconds past the end.
    ``trial_starts_ns``: recorded trial starts; :meth:`passed` reports each one once, on the
    hub's clock, to the listeners added with :meth:`on_trial_start` (the live classifier's
    trial hook), so a replayed trial starts a new belief where the recorded one did.
    """

    def __init__(
        self,
        t0_ns: int,
        t1_ns: int,
        *,
        speed: float = 1.0,
        loop: bool = False,
        gap_s: float = 0.5,
        trial_starts_ns: Sequence[int] = (),
    ) -> None:
        if not speed > 0:
            raise ValueError(f"replay speed must be above 0, not {speed!r}")
        self.t0_ns = int(t0_ns)
        self.t1_ns = max(int(t1_ns), self.t0_ns)
        self.speed = float(speed)
        self.loop = bool(loop)
        self.lap_ns = self.t1_ns - self.t0_ns + max(1, int(gap_s * 1e9))
        self._trial_starts = sorted(int(t) for t in trial_starts_ns)
        self._lock = threading.RLock()
        self._origin_ns: int | None = None
        self._next_trial = (0, 0)  # (lap, index) of the next trial start to report
        self._listeners: list[Callable[[int], None]] = []
        self._pass_listeners: list[Callable[[int, int], None]] = []
        self.last_trial_start_ns: int | None = None

    # ------------------------------------------------------------------ clock
    def start(self) -> None:
        """Start the clock now (the first device's open); later calls do nothing."""
        with self._lock:
            if self._origin_ns is None:
                self._origin_ns = time.monotonic_ns()

    @property
    def started(self) -> bool:
        """True once :meth:`start` ran."""
        return self._origin_ns is not None

    def to_hub(self, t_ns: int, lap: int = 0) -> int:
        """When recorded time ``t_ns`` of ``lap`` plays, on the hub's clock (ns)."""
        self.start()
        rel = lap * self.lap_ns + int(t_ns) - self.t0_ns
        return self._origin_ns + int(rel / self.speed)

    def now(self) -> tuple[int, int]:
        """``(lap, recorded t_ns)`` playing now (the last lap's end once a replay without
        loop is over)."""
        self.start()
        rel = int((time.monotonic_ns() - self._origin_ns) * self.speed)
        lap, within = divmod(rel, self.lap_ns)
        if not self.loop and lap > 0:
            return 0, self.t1_ns
        return lap, self.t0_ns + within

    @property
    def finished(self) -> bool:
        """True when a replay without loop has played to its end."""
        if not self.started or self.loop:
            return False
        return time.monotonic_ns() - self._origin_ns >= (self.t1_ns - self.t0_ns) / self.speed

    # ------------------------------------------------------------------ trials
    def on_trial_start(self, listener: Callable[[int], None]) -> None:
        """Call ``listener(t_ns on the hub's clock)`` when the replay passes a trial start."""
        self._listeners.append(listener)

    def on_pass(self, listener: Callable[[int, int], None]) -> None:
        """Call ``listener(lap, recorded t_ns)`` on the spectrometer's thread just before
        each replayed spectrum is delivered (after the trial starts up to it): whatever the
        listener does then (start or stop a trial) is stamped before the spectrum arrives."""
        self._pass_listeners.append(listener)

    def passed(self, lap: int, t_ns: int) -> None:
        """The spectrometer is about to deliver recorded ``t_ns`` of ``lap``: report every
        trial start up to it (once each), before the spectrum reaches anyone."""
        self._report_trial_starts(lap, t_ns)
        for listener in self._pass_listeners:
            listener(lap, int(t_ns))

    def _report_trial_starts(self, lap: int, t_ns: int) -> None:
        due: list[int] = []
        with self._lock:
            n_lap, i = self._next_trial
            if (n_lap, i) > (lap, len(self._trial_starts)):
                return
            if n_lap < lap:
                n_lap, i = lap, 0
            j = bisect.bisect_right(self._trial_starts, int(t_ns))
            due = [self.to_hub(t, lap) for t in self._trial_starts[i:j]]
            self._next_trial = (n_lap, max(i, j))
            if due:
                self.last_trial_start_ns = due[-1]
        for t in due:
            for listener in self._listeners:
                listener(t)
