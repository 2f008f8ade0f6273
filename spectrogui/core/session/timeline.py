"""The trial timeline: which trial and grasp phase were in force at any instant.

Trials and grasp phases are intervals on the hub's clock (``time.monotonic_ns()`` of sample
arrival, :class:`~spectrogui.core.acquisition.hub.Sample` ``t_ns``). One
:class:`TrialTimeline` holds them; the recorder writes it (trial start and stop, phase
boundaries) and everything that needs "which phase was this spectrum in" asks it with the
sample's own arrival time (:meth:`TrialTimeline.at`, :meth:`TrialTimeline.phase_at`), never
"what is the phase now": a sample processed late on another thread still gets the phase it
arrived in.

A trial holds exactly the instants ``start_ns <= t < stop_ns`` (an open trial: ``stop_ns``
None, up to now). A phase lasts from its boundary to the next one (None clears it); phases
run on across trial boundaries, so a phase set before a trial starts is that trial's phase at
its start, and the phase after a trial stops is still known (e.g. HOME after RELEASE).

Lookups of the past are final. Each boundary is time-stamped inside the timeline's lock
(when no ``t_ns`` is given) and the stamp is published in the same critical section, so a
lookup of any instant before the call already sees every boundary stamped before that
instant. Stamps are strictly increasing. Thread-safe: any thread may write or look up.
"""

from __future__ import annotations

import bisect
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

__all__ = ["TrialTimeline", "TimelineTrial", "Moment", "PhaseLookup"]


class TimelineTrial:
    """One trial on the timeline: ``[start_ns, stop_ns)`` on the hub's clock (``stop_ns``
    None while open); ``id`` is its id in the session file once written (None before)."""

    __slots__ = ("id", "start_ns", "stop_ns", "fields")

    def __init__(self, start_ns: int) -> None:
        self.id: int | None = None
        self.start_ns = int(start_ns)
        self.stop_ns: int | None = None
        #: The trial's label fields as last written (the recorder's writer thread only).
        self.fields: dict[str, Any] = {}

    def __repr__(self) -> str:
        return f"TimelineTrial(id={self.id}, start_ns={self.start_ns}, stop_ns={self.stop_ns})"


@dataclass(frozen=True, slots=True)
class Moment:
    """What was in force at one instant: the ``trial`` (None between trials) and the grasp
    ``phase`` (None when no grasp phase was set)."""

    trial: TimelineTrial | None
    phase: str | None

    @property
    def trial_id(self) -> int | None:
        """The trial's id in the session file (None between trials or before it is written)."""
        return None if self.trial is None else self.trial.id


@runtime_checkable
class PhaseLookup(Protocol):
    """Which grasp phase and trial a sample arrived in, looked up by its own arrival time
    ``t_ns`` (hub clock, monotonic ns). :class:`TrialTimeline` is one."""

    def phase_at(self, t_ns: int) -> str | None:
        """The grasp phase in force at ``t_ns``, None when none was."""
        ...

    def trial_start_at(self, t_ns: int) -> int | None:
        """Start (monotonic ns) of the trial in force at ``t_ns``, None between trials."""
        ...


_NEVER = -(2**63)


class TrialTimeline:
    """Trials and grasp phases as intervals on the hub's clock.

    Write with :meth:`start_trial`, :meth:`stop_trial` and :meth:`set_phase` (each returns
    the time stamp it used: ``t_ns`` when given, else ``clock()`` taken under the lock, made
    strictly later than the previous boundary). Read with :meth:`at`, :meth:`phase_at`,
    :meth:`trial_at`, :meth:`trials`. ``clock``: monotonic ns, the hub's
    (``time.monotonic_ns``) by default.
    """

    def __init__(self, clock: Callable[[], int] = time.monotonic_ns) -> None:
        self._clock = clock
        self._lock = threading.Lock()
        # Boundaries: _t[i] is when state _state[i] came into force (sorted, unique).
        self._t: list[int] = [_NEVER]
        self._state: list[Moment | None] = [None]
        self._trials: list[TimelineTrial] = []

    # -- writing -------------------------------------------------------------------------------
    def _stamp(self, t_ns: int | None) -> int:
        last = self._t[-1]
        if t_ns is None:
            return max(int(self._clock()), last + 1)
        t = int(t_ns)
        if t < last:
            raise ValueError(
                f"timeline boundaries must come in time order: {t} is before the last one, {last}"
            )
        return t

    def _push(self, t: int, trial: TimelineTrial | None, phase: str | None) -> None:
        state = None if trial is None and phase is None else Moment(trial, phase)
        if t == self._t[-1]:  # two boundaries at one instant: the later one holds
            self._state[-1] = state
        else:
            self._t.append(t)
            self._state.append(state)

    def _now(self) -> tuple[TimelineTrial | None, str | None]:
        m = self._state[-1]
        return (None, None) if m is None else (m.trial, m.phase)

    def start_trial(self, t_ns: int | None = None) -> TimelineTrial:
        """Start a trial at ``t_ns`` (now when None) and return it; the phase in force goes
        on. ValueError if a trial is open or ``t_ns`` is before the last boundary."""
        with self._lock:
            trial, phase = self._now()
            if trial is not None:
                raise ValueError("a trial is already open on the timeline; stop it first.")
            t = self._stamp(t_ns)
            new = TimelineTrial(t)
            self._trials.append(new)
            self._push(t, new, phase)
            return new

    def stop_trial(self, t_ns: int | None = None) -> TimelineTrial:
        """Stop the open trial at ``t_ns`` (now when None) and return it; the phase in force
        goes on. ValueError if no trial is open."""
        with self._lock:
            trial, phase = self._now()
            if trial is None:
                raise ValueError("no trial is open on the timeline.")
            t = self._stamp(t_ns)
            trial.stop_ns = t
            self._push(t, None, phase)
            return trial

    def set_phase(self, name: str | None, t_ns: int | None = None) -> int:
        """Enter grasp phase ``name`` (None clears it) at ``t_ns`` (now when None); returns
        the time stamp used."""
        with self._lock:
            trial, _ = self._now()
            t = self._stamp(t_ns)
            self._push(t, trial, None if name is None else str(name))
            return t

    # -- reading -------------------------------------------------------------------------------
    def at(self, t_ns: int) -> Moment | None:
        """The trial and phase in force at ``t_ns`` (monotonic ns); None when neither was."""
        with self._lock:
            return self._state[bisect.bisect_right(self._t, int(t_ns)) - 1]

    def phase_at(self, t_ns: int) -> str | None:
        """The grasp phase in force at ``t_ns``, None when none was."""
        m = self.at(t_ns)
        return None if m is None else m.phase

    def trial_at(self, t_ns: int) -> TimelineTrial | None:
        """The trial in force at ``t_ns``, None between trials."""
        m = self.at(t_ns)
        return None if m is None else m.trial

    def trial_start_at(self, t_ns: int) -> int | None:
        """Start (monotonic ns) of the trial in force at ``t_ns``, None between trials."""
        trial = self.trial_at(t_ns)
        return None if trial is None else trial.start_ns

    @property
    def current(self) -> Moment | None:
        """What is in force after the latest boundary (None: no trial, no phase)."""
        with self._lock:
            return self._state[-1]

    @property
    def open_trial(self) -> TimelineTrial | None:
        """The trial started and not stopped yet, or None."""
        m = self.current
        return None if m is None else m.trial

    @property
    def phase(self) -> str | None:
        """The phase set by the latest boundary, or None."""
        m = self.current
        return None if m is None else m.phase

    @property
    def last_trial_start_ns(self) -> int | None:
        """Start of the latest trial started, None before the first."""
        with self._lock:
            return self._trials[-1].start_ns if self._trials else None

    def trials(self) -> list[TimelineTrial]:
        """Every trial so far, oldest first (the open one last)."""
        with self._lock:
            return list(self._trials)

    def phases(self, trial: TimelineTrial) -> list[tuple[str, int]]:
        """``(name, t_ns)`` of each phase entered inside ``trial``, in time order (the phase
        in force at its start first, at the start time, when there was one)."""
        with self._lock:
            i = bisect.bisect_left(self._t, trial.start_ns)
            out: list[tuple[str, int]] = []
            for t, m in zip(self._t[i:], self._state[i:]):
                if m is None or m.trial is not trial:
                    break
                if m.phase is not None:
                    out.append((m.phase, t))
            return out
