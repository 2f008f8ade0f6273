"""Collecting one dataset plan into one session, trial after trial, for an interactive app.

:class:`PlanRun` ties a :class:`~spectrogui.core.grasp.plan.Plan` to the session being recorded and
to a :class:`~spectrogui.core.grasp.sequence.GraspSequence`: which trial is current, progress per
class, an ETA from the trials done so far, the one-time confirmation before the plan's first
motion, retry and skip (with a reason) of a failed trial, and what to tell the operator
after each trial (rotate the object, or swap it for the next class). Qt-free.

The run advances by itself: it listens to its sequence, so a trial that ends (on the
sequence's worker thread) is settled at once, with or without a window. Whoever shows it
pulls :meth:`PlanRun.snapshot`, whose ``version`` moves whenever anything shown changed
(a phase, a trial's status, the prompt...); a headless caller waits with :meth:`PlanRun.wait`.

Progress is in the session file (the plan in its metadata, trials by ``plan_index``, skips),
so a run that was killed resumes at the first unfinished trial: :attr:`PlanRun.resumed_at`.
Writes during recording go through the recorder's writer thread, never from the caller.
"""

from __future__ import annotations

import statistics
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

from spectrogui.core.grasp.plan import _META_SKIPS as META_SKIPS
from spectrogui.core.grasp.plan import Plan, PlanEntry, attach_plan, entry_status, skips
from spectrogui.core.grasp.sequence import (
    GraspSequence,
    SequenceConfig,
    SequenceResult,
    SequenceState,
)

if TYPE_CHECKING:
    from spectrogui.core.session.recorder import Recorder
    from spectrogui.core.session.store import Session

__all__ = [
    "PlanRun",
    "PlanRunError",
    "PlanRunSnapshot",
    "ClassProgress",
    "ResumePoint",
    "RecordingTarget",
]


class RecordingTarget(Protocol):
    """Where a plan run records: the session file and the recorder writing into it. A
    ``RecordingControl`` in the app; ``composition.SessionRecording`` in ``collect``."""

    @property
    def recorder(self) -> Recorder | None:
        """The running recorder (None: not recording)."""

    @property
    def session(self) -> Session | None:
        """The session the recorder writes (None: not recording)."""


#: Used for the ETA before any trial of this run has finished (s per trial).
DEFAULT_TRIAL_S = 20.0


class PlanRunError(RuntimeError):
    """A request the plan run cannot do now; ``str(err)`` is one line for the operator."""


@dataclass(frozen=True)
class ClassProgress:
    """Progress of one class: ``done`` completed (or skipped) of ``total`` trials."""

    label: str
    done: int
    total: int
    failed: int = 0  # trials whose last attempt failed (a device fault, a slip...)
    stopped: int = 0  # trials whose last attempt the operator stopped (aborted)


@dataclass(frozen=True)
class ResumePoint:
    """Where an unfinished plan continues: ``entry``, ``done`` trials before it, and the
    ``last_status`` of its latest attempt ("pending", "interrupted", "failed", ...)."""

    entry: PlanEntry
    done: int
    total: int
    last_status: str


@dataclass(frozen=True)
class PlanRunSnapshot:
    """What the wizard shows of a :class:`PlanRun`, copied out at one moment.

    ``version`` increases with every change of what is below (from any thread).
    ``current``: the trial running or next (None when the plan is complete), with its
    ``current_status``; ``progress``: per class; ``eta_s``: seconds left; ``prompt``: what
    the operator does next (place / rotate / swap); ``state``, ``phase``, ``next_action``:
    the grasp sequence's; ``last_result``: how the last trial ended; ``trials_ended``:
    trials that ended in this run (it moves once per trial: a viewer announces each once).
    """

    version: int
    total: int
    done: int
    current: PlanEntry | None
    current_status: str
    progress: tuple[ClassProgress, ...]
    eta_s: float
    prompt: str
    confirmed: bool
    running: bool
    needs_attention: bool
    needs_confirmation: bool
    state: SequenceState
    phase: str | None
    next_action: str
    last_result: SequenceResult | None
    trials_ended: int
    any_completed: bool

    @property
    def finished(self) -> bool:
        """True when every trial is completed or skipped."""
        return self.current is None


class PlanRun:
    """Run ``plan`` into the session ``recording`` is recording (a :class:`RecordingTarget`:
    a :class:`~spectrogui.core.session.recording.RecordingControl` already started).

    ``arm``, ``gripper``, ``hub``: the rig's devices and acquisition hub; ``config`` the
    motion settings, or ``config_source()`` returns them afresh before each trial (settings
    changed between trials apply to the next one); ``place(label)`` is called before each
    trial on the simulated rig (puts the class's object on the simulated table);
    ``taxonomy`` (a ``Taxonomy``, or a source with a ``taxonomy`` property such as the
    app's ``TaxonomyStore``, read each time so a variety renamed during a run is named
    anew) names classes in prompts.
    The owner calls :meth:`close`. Thread-safe: the sequence's worker settles trials.
    """

    def __init__(
        self,
        plan: Plan,
        recording: RecordingTarget,
        arm,
        gripper,
        hub,
        *,
        config: SequenceConfig | None = None,
        taxonomy=None,
        place: Callable[[str], None] | None = None,
        config_source: Callable[[], SequenceConfig] | None = None,
    ) -> None:
        if recording.recorder is None or recording.session is None:
            raise PlanRunError("not recording: open a session file first.")
        self.plan = plan
        self.recording = recording
        self.taxonomy = taxonomy
        self.place = place
        self.config_source = config_source
        if config is None and config_source is not None:
            config = config_source()
        session = recording.session
        attach_plan(session, plan)  # raises PlanError for a session holding another plan
        self.status: dict[int, str] = entry_status(session, plan)
        self.skipped: dict[int, str] = skips(session)
        had_trials = any(s not in ("pending", "skipped") for s in self.status.values())
        self.sequence = GraspSequence(
            arm, gripper, recorder=recording.recorder, hub=hub, config=config
        )
        self.durations: list[float] = []
        self.confirmed = False
        self.last_result: SequenceResult | None = None
        self._running_entry: PlanEntry | None = None
        self._overrides: dict[str, object] = {}
        self._lock = threading.RLock()
        self._changed = threading.Condition(self._lock)
        self._version = 0
        self._trials_ended = 0
        self._settled: SequenceResult | None = None  # the sequence result last applied
        self._unlisten = self.sequence.add_listener(self._sequence_changed)
        cur = self.current
        self.resumed_at: ResumePoint | None = None
        if had_trials and cur is not None:
            self.resumed_at = ResumePoint(cur, self.done, len(plan), self.status[cur.index])

    # -- where the plan is -------------------------------------------------------------------
    @property
    def entries(self) -> list[PlanEntry]:
        """Every planned trial, in order."""
        return self.plan.entries

    @property
    def current(self) -> PlanEntry | None:
        """The trial to run now (running, or next): the first neither completed nor
        skipped; None when the plan is done."""
        if self._running_entry is not None:
            return self._running_entry
        for e in self.plan.entries:
            if self.status[e.index] not in ("completed", "skipped"):
                return e
        return None

    @property
    def done(self) -> int:
        """Trials completed or skipped."""
        return sum(1 for s in self.status.values() if s in ("completed", "skipped"))

    @property
    def total(self) -> int:
        """Trials in the plan."""
        return len(self.plan)

    @property
    def finished(self) -> bool:
        """True when every trial is completed or skipped."""
        return self.current is None

    @property
    def running(self) -> bool:
        """True while a grasp is in progress."""
        return self.sequence.running

    @property
    def needs_attention(self) -> bool:
        """True after an aborted or failed trial: confirm, then retry or skip."""
        return self.sequence.needs_confirmation or (
            self.current is not None
            and self.status[self.current.index] in ("failed", "aborted")
            and not self.running
        )

    def progress_by_class(self) -> list[ClassProgress]:
        """Per class in plan order: trials done (completed or skipped) of its total."""
        out = []
        for label in self.plan.classes:
            mine = [e for e in self.plan.entries if e.label == label]
            done = sum(1 for e in mine if self.status[e.index] in ("completed", "skipped"))
            failed = sum(1 for e in mine if self.status[e.index] == "failed")
            stopped = sum(1 for e in mine if self.status[e.index] == "aborted")
            out.append(ClassProgress(label, done, len(mine), failed, stopped))
        return out

    def eta_s(self) -> float:
        """Seconds left for the remaining trials: the median duration of this run's
        completed trials (or :data:`DEFAULT_TRIAL_S`) times the trials left."""
        per = statistics.median(self.durations) if self.durations else DEFAULT_TRIAL_S
        return per * (self.total - self.done)

    def name(self, label: str | None) -> str:
        """Display name of a class."""
        taxonomy = self.taxonomy
        if taxonomy is not None and not hasattr(taxonomy, "display_name"):
            taxonomy = taxonomy.taxonomy  # a TaxonomySource: the one in force now
        return taxonomy.display_name(label) if taxonomy is not None else str(label)

    def describe(self, entry: PlanEntry) -> str:
        """``"Kiwi (real), rotated 20°, object kiwi-1"``."""
        text = f"{self.name(entry.label)}, rotated {entry.rotation_deg:g}°"
        return text + (f", object {entry.object_id}" if entry.object_id else "")

    def prompt(self) -> str:
        """What the operator does before the next trial: place, rotate or swap."""
        cur = self.current
        if cur is None:
            return "The plan is complete."
        prev = None
        if self.last_result is not None and self.last_result.status == "completed":
            before = [e for e in self.plan.entries if e.index < cur.index]
            prev = before[-1] if before else None
        if prev is not None and prev.label == cur.label:
            step = cur.rotation_deg - prev.rotation_deg
            return (
                f"Rotate the {self.name(cur.label)} by {step:g}° (to {cur.rotation_deg:g}°)"
                ", then start the next trial."
            )
        if prev is not None:
            return (
                f"Swap the object: take away the {self.name(prev.label)} and place the "
                f"{self.describe(cur)}."
            )
        return f"Place the {self.describe(cur)} between the fingers' GRASP position."

    # -- control ------------------------------------------------------------------------------
    def confirm_first_motion(self) -> None:
        """The operator has checked the workspace: the plan's first motion may start."""
        with self._lock:
            self.confirmed = True
            self._bump()

    def override(self, field: str, value) -> None:
        """Change ``field`` ("label", "object_id", "rotation_deg") of the trial in progress
        (a label event once it is recording) or of the next trial started."""
        if self.running:
            self.sequence.relabel(value, field=field)  # its event moves the version
        else:
            with self._lock:
                self._overrides[field] = value
                self._bump()

    def start_current(self) -> PlanEntry:
        """Start the current trial's grasp (returns at once); returns its entry.

        Raises :class:`PlanRunError` before the first motion is confirmed, when the plan is
        done, while a grasp runs, or after an abort/failure not yet confirmed.
        """
        self._settle()  # a trial that just ended is counted before the next starts
        if not self.confirmed:
            raise PlanRunError("confirm that the workspace is clear before the robot moves.")
        if self.running:
            raise PlanRunError("a trial is already running.")
        if self.sequence.needs_confirmation:
            raise PlanRunError("the last trial stopped: confirm that motion is safe first.")
        entry = self.current
        if entry is None:
            raise PlanRunError("the plan is complete.")
        if self.config_source is not None:
            try:
                self.sequence.configure(self.config_source())
            except ValueError as err:
                raise PlanRunError(f"bad motion setting: {err}.") from None
        with self._lock:
            fields = {
                "label": entry.label,
                "object_id": entry.object_id,
                "rotation_deg": entry.rotation_deg,
                **self._overrides,
            }
            self._overrides = {}
            previous_status = self.status[entry.index]
            # Set before the sequence starts: its end may be settled on its worker at once.
            self._running_entry = entry
            self.status[entry.index] = "running"
            self._bump()
        if self.place is not None:
            self.place(str(fields["label"]))
        try:  # not under the lock: start() joins the last worker, which may be settling
            self.sequence.start(
                fields["label"],
                object_id=fields["object_id"],
                rotation_deg=fields["rotation_deg"],
                plan_index=entry.index,
            )
        except Exception:
            with self._lock:
                self._running_entry = None
                self.status[entry.index] = previous_status
                self._bump()
            raise
        return entry

    def abort(self, reason: str = "stopped by the operator") -> bool:
        """Stop now (the arm at once, the grip kept, the trial "aborted" with its data)."""
        return self.sequence.abort(reason)

    def wait(self, timeout_s: float | None = None) -> SequenceResult | None:
        """Wait up to ``timeout_s`` seconds (None: forever) until no trial runs; returns
        how the last trial ended, or None on a timeout (or before any trial ended). For
        headless callers; a window pulls :meth:`snapshot` instead."""
        with self._changed:
            if not self._changed.wait_for(lambda: self._running_entry is None, timeout_s):
                return None
            return self.last_result

    def snapshot(self) -> PlanRunSnapshot:
        """What the run shows now, consistent with its ``version`` (a grasp whose result
        is there shows as ended, even before its worker's change callback ran)."""
        self._settle()
        with self._lock:
            seq = self.sequence
            cur = self.current
            return PlanRunSnapshot(
                version=self._version,
                total=self.total,
                done=self.done,
                current=cur,
                current_status=self.status[cur.index] if cur is not None else "",
                progress=tuple(self.progress_by_class()),
                eta_s=self.eta_s(),
                prompt=self.prompt(),
                confirmed=self.confirmed,
                running=self.running,
                needs_attention=self.needs_attention,
                needs_confirmation=seq.needs_confirmation,
                state=seq.state,
                phase=seq.phase,
                next_action=seq.next_action,
                last_result=self.last_result,
                trials_ended=self._trials_ended,
                any_completed=bool(self.durations),
            )

    @property
    def version(self) -> int:
        """Increases whenever anything :meth:`snapshot` shows changed."""
        return self._version

    def _bump(self) -> None:
        with self._changed:
            self._version += 1
            self._changed.notify_all()

    def _sequence_changed(self, _state: SequenceState, _message: str) -> None:
        """Every change of the sequence (phase, state, relabel), on its thread."""
        self._settle()
        self._bump()

    def _settle(self) -> None:
        """Count the running trial's end once its sequence result is there (idempotent:
        the sequence's listener and :meth:`start_current` may both get here)."""
        with self._lock:
            entry = self._running_entry
            result = self.sequence.result
            if entry is None or result is None or result is self._settled:
                return
            self._settled = result
            self._running_entry = None
            self.last_result = result
            # What the session stored: a stop on the way back to HOME leaves the trial
            # completed (it was, at RELEASE); only motion waits for a confirmation.
            self.status[entry.index] = result.stored_status
            if result.stored_status == "completed":
                self.durations.append(result.duration_s)
            self._trials_ended += 1
            self._bump()

    def confirm_safe(self) -> None:
        """After an abort or failure: the operator allows motion again."""
        self.sequence.confirm_after_abort()  # its event moves the version

    def retry(self) -> PlanEntry:
        """Run the current (failed or aborted) trial again; implies :meth:`confirm_safe`."""
        self.confirm_safe()
        return self.start_current()

    def skip(self, reason: str) -> None:
        """Skip the current trial with ``reason`` (required); stored in the session."""
        reason = str(reason).strip()
        if not reason:
            raise PlanRunError("say why the trial is skipped.")
        self._settle()
        if self.running:
            raise PlanRunError("stop the running trial before skipping it.")
        entry = self.current
        if entry is None:
            raise PlanRunError("the plan is complete.")
        self.confirm_safe()
        with self._lock:
            self.skipped[entry.index] = reason
            items = [{"index": i, "reason": r, "at": time.time()} for i, r in self.skipped.items()]
            self.recording.recorder.set_meta(META_SKIPS, items)
            self.status[entry.index] = "skipped"
            self._bump()

    def close(self, timeout_s: float = 10.0) -> None:
        """Abort a trial in progress and stop the sequence's worker (its end is settled
        on the way). Safe twice."""
        self.sequence.close(timeout_s)
        self._settle()
        self._unlisten()
