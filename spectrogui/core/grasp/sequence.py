"""The grasp sequence: one labelled grasp of the paper's data collection, as a state machine.

HOME -> PRE_GRASP (scene snapshot) -> GRASP (endoscope snapshot) -> CLOSE (until contact or
the force threshold) -> LIFT (to PRE_GRASP) -> HOLD (1 s) -> LOWER (to GRASP) -> RELEASE
(open) -> HOME. Every phase boundary is ``recorder.mark_phase(name)`` (None when the run
ends); the trial records from the start of CLOSE to the end of RELEASE by default
(``SequenceConfig.trial_from`` / ``trial_until``), so its spectra carry the phases
CLOSE..RELEASE only.

Moves are asynchronous and polled on the sequence's own worker thread at ``poll_hz`` (>= 50
Hz), so :meth:`GraspSequence.abort`, device faults and per-phase timeouts act at once:

* ``abort()`` calls ``arm.stop()`` on the caller's thread immediately, leaves the grip as it
  is, and the worker stops the trial "aborted" (its data is kept);
* a :class:`~spectrogui.devices.base.DeviceFault` (or a gripper fault code, or an arm
  protective stop) ends the trial "failed" with the device's message as the reason;
* after an abort or a failure the sequence refuses to move until the operator calls
  :meth:`GraspSequence.confirm_after_abort`.

Qt-free: state is observable through :attr:`~GraspSequence.state`, :attr:`~GraspSequence.phase`,
:attr:`~GraspSequence.events` (a queue), the ``on_change(state, message)`` callback (called
on the worker thread, or on the thread calling ``abort``), :attr:`~GraspSequence.result`
and :attr:`~GraspSequence.next_action`.
"""

from __future__ import annotations

import enum
import logging
import math
import queue
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from spectrogui.devices.base import PAPER_GRIP_FORCE_N, Arm, DeviceError, Gripper

log = logging.getLogger(__name__)

__all__ = [
    "PHASES",
    "SequenceState",
    "SequenceConfig",
    "SequenceEvent",
    "SequenceResult",
    "SequenceError",
    "GraspSequence",
    "DEFAULT_TIMEOUTS_S",
    "phase_name",
]

#: The phases in order (HOME appears twice: the start and the return).
_HELD_PHASES = ("LIFT", "HOLD", "LOWER")  # the object must stay in the fingers

# Fingers standing at or below this opening with no object detected closed on nothing (a
# calibrated 2F-85 reads 0 mm fully closed; 1 mm leaves room for a unit calibrated loosely).
_CLOSED_MM = 1.0

PHASES: tuple[str, ...] = (
    "HOME",
    "PRE_GRASP",
    "GRASP",
    "CLOSE",
    "LIFT",
    "HOLD",
    "LOWER",
    "RELEASE",
    "HOME",
)


def phase_name(text: str | None) -> str:
    """A phase (or a message naming phases) as the operator reads it everywhere: the
    identifier ``PRE_GRASP`` written ``PRE-GRASP``; None gives ""."""
    return "" if text is None else str(text).replace("PRE_GRASP", "PRE-GRASP")


#: Default longest duration of each phase, seconds (a phase that takes longer fails).
DEFAULT_TIMEOUTS_S: dict[str, float] = {
    "HOME": 30.0,
    "PRE_GRASP": 30.0,
    "GRASP": 15.0,
    "CLOSE": 10.0,
    "LIFT": 15.0,
    "HOLD": 10.0,
    "LOWER": 15.0,
    "RELEASE": 10.0,
}

#: What the robot does in each phase, as an instruction (for ``next_action``).
_ACTIONS = {
    "HOME": "Move the arm to HOME",
    "PRE_GRASP": "Move above the object (PRE-GRASP) and take the scene snapshot",
    "GRASP": "Lower the fingers around the object (GRASP) and take the endoscope snapshot",
    "CLOSE": "Close the fingers on the object",
    "LIFT": "Lift the object to PRE-GRASP",
    "HOLD": "Hold the object still",
    "LOWER": "Lower the object back onto its spot",
    "RELEASE": "Open the fingers to release the object",
}


class SequenceError(RuntimeError):
    """A request the sequence cannot do now; ``str(err)`` is one line for the operator."""


class SequenceState(enum.Enum):
    """Where the sequence is. ABORTED and FAILED hold until ``confirm_after_abort()``."""

    READY = "ready"
    RUNNING = "running"
    COMPLETED = "completed"
    ABORTED = "aborted"
    FAILED = "failed"
    CLOSED = "closed"


@dataclass(frozen=True)
class SequenceEvent:
    """One change: ``t_ns`` (monotonic ns), the new ``state``, the ``phase`` (or None) and a
    ``message`` for the operator."""

    t_ns: int
    state: SequenceState
    phase: str | None
    message: str


@dataclass(frozen=True)
class SequenceResult:
    """How one run ended: ``status`` "completed", "aborted" or "failed"; ``reason`` (empty
    when completed); ``phase`` in which it ended; ``trial_id`` of the recorded trial (None
    without a recorder or if it was never written); ``snapshots`` ``{phase: (stream, t_ns)}``
    of the frames marked; ``duration_s`` of the run in seconds; ``trial_status``: the
    status the trial was stored with (None when none was stored). It differs from
    ``status`` after a stop on the way back to HOME: the trial ended "completed" at
    RELEASE, the run "aborted" (the arm stopped; motion waits for a confirmation)."""

    status: str
    reason: str
    phase: str | None
    trial_id: int | None
    snapshots: dict = field(default_factory=dict)
    duration_s: float = 0.0
    trial_status: str | None = None

    @property
    def stored_status(self) -> str:
        """The trial's status as the session stores it (the run's when none was stored)."""
        return self.trial_status or self.status


@dataclass
class SequenceConfig:
    """Settings of a grasp sequence.

    ``waypoints``: ``{"HOME", "PRE_GRASP", "GRASP"}`` (6,) poses, metres and axis-angle
    radians (default: the simulated world's poses). ``lower_to``: waypoint LOWER goes to
    ("GRASP"). ``speed_m_s`` / ``acceleration_m_s2``: arm moves, capped by
    ``max_speed_m_s`` / ``max_acceleration_m_s2``. ``grip_speed``: 0..1 of the gripper's
    maximum. ``force_threshold_n``: CLOSE ends at contact or this grip force, in N on the
    2F-85's 20-235 N scale (default the paper's "2.5 %": force register 6, about 25 N). ``hold_s``: HOLD duration (s). ``poll_hz``: polling rate
    of moves (>= 50 Hz). ``timeouts_s``: per-phase limits (s) overriding
    :data:`DEFAULT_TIMEOUTS_S`. ``trial_from`` / ``trial_until``: the trial starts when
    ``trial_from`` begins and stops when ``trial_until`` ends. ``snapshot_wait_s``: how long
    a snapshot waits for a frame newer than the arrival (s). ``settle_s``: pause after a
    move before its snapshot (s). ``check_held``: when CLOSE ended on the object, LIFT,
    HOLD and LOWER fail the trial as soon as the gripper no longer reports it held (a
    slipped or dropped object).

    Adaptive mode (``adaptive``): CLOSE starts at ``approach_speed`` with the gentlest
    profile's force of ``profiles`` (a ``GraspProfiles``; None: the shipped default) while
    the live classifier decides; a decision before contact closes the rest with that
    class's profile (force, finger speed; LIFT and HOLD use its lift speed and hold time),
    contact first keeps the gentlest. ``force_cap_n`` is the plan's cap: a profile above it
    is refused (by :meth:`checked`, and at a decision the gentlest is kept).
    """

    waypoints: Mapping[str, object] | None = None
    lower_to: str = "GRASP"
    speed_m_s: float = 0.1
    acceleration_m_s2: float = 0.5
    max_speed_m_s: float = 1.0
    max_acceleration_m_s2: float = 2.0
    grip_speed: float = 0.5
    force_threshold_n: float = PAPER_GRIP_FORCE_N
    hold_s: float = 1.0
    poll_hz: float = 100.0
    timeouts_s: Mapping[str, float] = field(default_factory=dict)
    trial_from: str = "CLOSE"
    trial_until: str = "RELEASE"
    snapshot_wait_s: float = 0.2
    settle_s: float = 0.0
    check_held: bool = True
    adaptive: bool = False
    approach_speed: float = 0.05
    profiles: object = None
    force_cap_n: float = 235.0

    def checked(self) -> SequenceConfig:
        """Validate; raises ValueError naming the setting. Returns self."""

        def positive(name, value, hi=math.inf):
            try:
                ok = math.isfinite(float(value)) and 0.0 < float(value) <= hi
            except (TypeError, ValueError):
                ok = False
            if not ok:
                raise ValueError(f"{name} must be a number in (0, {hi:g}], not {value!r}")

        positive("speed_m_s", self.speed_m_s, self.max_speed_m_s)
        positive("acceleration_m_s2", self.acceleration_m_s2, self.max_acceleration_m_s2)
        positive("grip_speed", self.grip_speed, 1.0)
        positive("force_threshold_n", self.force_threshold_n, Gripper.max_force_n)
        if float(self.force_threshold_n) < Gripper.min_force_n:
            raise ValueError(
                f"force_threshold_n must be at least {Gripper.min_force_n:g} N (the gripper's "
                f"minimum force), not {self.force_threshold_n!r}"
            )
        positive("poll_hz", self.poll_hz)
        if self.poll_hz < 50:
            raise ValueError(f"poll_hz must be at least 50 Hz, not {self.poll_hz!r}")
        if not (math.isfinite(float(self.hold_s)) and self.hold_s >= 0):
            raise ValueError(f"hold_s must be 0 or more seconds, not {self.hold_s!r}")
        for name, t in self.timeouts_s.items():
            if name not in DEFAULT_TIMEOUTS_S:
                raise ValueError(
                    f"timeouts_s: unknown phase {name!r}; phases: {', '.join(DEFAULT_TIMEOUTS_S)}"
                )
            positive(f"timeouts_s[{name!r}]", t)
        inner = PHASES[1:-1]
        for name in ("trial_from", "trial_until"):
            if getattr(self, name) not in inner:
                raise ValueError(
                    f"{name} must be one of {', '.join(inner)}, not {getattr(self, name)!r}"
                )
        if inner.index(self.trial_from) > inner.index(self.trial_until):
            raise ValueError(
                f"trial_from {self.trial_from} comes after trial_until {self.trial_until}"
            )
        if self.adaptive:
            positive("approach_speed", self.approach_speed, 1.0)
            positive("force_cap_n", self.force_cap_n, Gripper.max_force_n)
            profiles = self.grasp_profiles()
            for cid, p in [("default", profiles.default), *profiles.classes.items()]:
                if p.grip_force_n > self.force_cap_n:
                    raise ValueError(
                        f"the grasp profile of {cid} grips with {p.grip_force_n:g} N, above "
                        f"the plan's cap of {self.force_cap_n:g} N: lower it or raise the cap"
                    )
        wps = self.poses()
        if self.lower_to not in wps:
            raise ValueError(f"lower_to {self.lower_to!r} is not a waypoint ({', '.join(wps)})")
        return self

    def poses(self) -> dict[str, np.ndarray]:
        """The waypoints as (6,) float arrays; ValueError naming a missing or bad one."""
        if self.waypoints is None:
            from spectrogui.devices.sim.world import SimWorld

            src = {
                "HOME": SimWorld.HOME,
                "PRE_GRASP": SimWorld.PRE_GRASP,
                "GRASP": SimWorld.GRASP,
                "RELEASE": SimWorld.RELEASE,
            }
        else:
            src = dict(self.waypoints)
        out = {}
        for name in ("HOME", "PRE_GRASP", "GRASP"):
            if name not in src:
                raise ValueError(f"waypoints: {name} is missing")
        for name, pose in src.items():
            arr = np.array(pose, dtype=np.float64)
            if arr.shape != (6,) or not np.all(np.isfinite(arr)):
                raise ValueError(
                    f"waypoints: {name} must be 6 finite numbers (x, y, z m, "
                    f"rx, ry, rz rad), not {pose!r}"
                )
            out[name] = arr
        return out

    def grasp_profiles(self):
        """The ``GraspProfiles`` of adaptive mode (the shipped default when None)."""
        from spectrogui.core.taxonomy.grasp_profiles import GraspProfiles

        return self.profiles if self.profiles is not None else GraspProfiles()

    def timeout(self, phase: str) -> float:
        """Longest duration of ``phase`` in seconds (HOLD: at least ``hold_s`` + 5 s)."""
        t = float(self.timeouts_s.get(phase, DEFAULT_TIMEOUTS_S[phase]))
        if phase == "HOLD" and "HOLD" not in self.timeouts_s:
            t = max(t, self.hold_s + 5.0)
        return t


class _Abort(Exception):
    """Raised inside the worker when the operator aborted."""


class _Fail(Exception):
    """Raised inside the worker when a device failed or a phase timed out."""


class GraspSequence:
    """Runs grasps on ``arm`` and ``gripper``, recording through ``recorder`` (optional).

    ``hub`` (optional, an :class:`~spectrogui.core.acquisition.hub.AcquisitionHub`) supplies the
    scene and endoscope frames that the snapshots mark. ``config``: a
    :class:`SequenceConfig`. ``on_change(state, message)`` is called at every change.

    One run at a time: :meth:`start` launches it on the worker thread and returns at once;
    :meth:`join` waits for it; :meth:`abort` stops it; :meth:`close` aborts a run in progress
    and joins (the owner calls it). Thread-safe.
    """

    def __init__(
        self,
        arm: Arm,
        gripper: Gripper,
        *,
        recorder=None,
        hub=None,
        config: SequenceConfig | None = None,
        on_change: Callable[[SequenceState, str], None] | None = None,
        scene_stream: str = "scene",
        endoscope_stream: str = "endoscope",
        decision: Callable[[int], tuple[str, float] | None] | None = None,
    ) -> None:
        self.arm = arm
        self.gripper = gripper
        self.recorder = recorder
        self.hub = hub
        self.config = (config or SequenceConfig()).checked()
        self._poses = self.config.poses()
        self.on_change = on_change
        self._listeners: tuple[Callable[[SequenceState, str], None], ...] = ()
        self.scene_stream = scene_stream
        self.endoscope_stream = endoscope_stream
        #: Every :class:`SequenceEvent`, oldest first (drain it from any thread).
        self.events: queue.SimpleQueue[SequenceEvent] = queue.SimpleQueue()
        self._lock = threading.RLock()
        self._state = SequenceState.READY
        self._phase: str | None = None
        self._phase_index = -1
        self._result: SequenceResult | None = None
        self._abort = threading.Event()
        self._thread: threading.Thread | None = None
        self._trial_future = None
        self._trial_open = False
        self._trial_status: str | None = None  # how the running trial was stored
        self._trial: dict = {}
        self._reason = ""
        self._gripped = False  # CLOSE ended on the object: LIFT..LOWER check it stays held
        #: Adaptive mode: ``decision(since_ns)`` -> (class id, belief) once the live filter
        #: decided on a belief started at or after ``since_ns``, else None.
        self.decision = decision
        self._trial_started_ns = 0
        self._profile = None  # the profile of the grasp in progress (adaptive mode)
        #: Adaptive mode: what the last CLOSE decided (the trial's attributes).
        self.last_decision: dict | None = None
        self.abort_ns: int | None = None  # when the last abort() was called (monotonic ns)

    # -- observable state -------------------------------------------------------------------
    @property
    def state(self) -> SequenceState:
        """The current :class:`SequenceState`."""
        return self._state

    @property
    def phase(self) -> str | None:
        """The phase in progress ("CLOSE", ...) or the one the last run ended in."""
        return self._phase

    @property
    def phase_index(self) -> int:
        """Index of :attr:`phase` in :data:`PHASES` (the return to HOME is the last; -1
        before the first run)."""
        return self._phase_index

    @property
    def result(self) -> SequenceResult | None:
        """How the last run ended (None before the first ends)."""
        return self._result

    @property
    def running(self) -> bool:
        """True while a run is in progress."""
        return self._state is SequenceState.RUNNING

    @property
    def needs_confirmation(self) -> bool:
        """True after an abort or a failure: nothing moves until :meth:`confirm_after_abort`."""
        return self._state in (SequenceState.ABORTED, SequenceState.FAILED)

    @property
    def next_action(self) -> str:
        """What the robot will do next, as one line for the operator."""
        st = self._state
        if st is SequenceState.RUNNING:
            i = self._phase_index
            if i + 1 < len(PHASES) - 1:
                return _ACTIONS[PHASES[i + 1]]
            if i + 1 == len(PHASES) - 1:
                return "Return to HOME"
            return "Nothing more: the grasp ends at HOME"
        if st in (SequenceState.ABORTED, SequenceState.FAILED):
            return "Check the rig and the object, then confirm to allow motion again" + (
                f" ({self._reason})" if self._reason else ""
            )
        if st is SequenceState.CLOSED:
            return "Nothing: the sequence is closed"
        return "Start the grasp: " + _ACTIONS["HOME"]

    def add_listener(self, fn: Callable[[SequenceState, str], None]) -> Callable[[], None]:
        """Also call ``fn(state, message)`` at every change, like ``on_change`` (on the
        worker thread, or the thread calling ``start``/``abort``/``relabel``/
        ``confirm_after_abort``); returns a function that removes it. For owners such as
        the plan run, so ``on_change`` stays free for whoever shows the events."""
        with self._lock:
            self._listeners = self._listeners + (fn,)

        def remove() -> None:
            with self._lock:
                self._listeners = tuple(f for f in self._listeners if f is not fn)

        return remove

    def _emit(self, state: SequenceState, message: str) -> None:
        self.events.put(SequenceEvent(time.monotonic_ns(), state, self._phase, message))
        for fn in (*self._listeners, self.on_change):
            if fn is None:
                continue
            try:
                fn(state, message)
            except Exception:  # a UI bug must not stop the arm logic
                log.exception("grasp sequence: a change callback failed")

    # -- control ------------------------------------------------------------------------------
    def configure(self, config: SequenceConfig) -> None:
        """Use ``config`` from the next run on (the operator changed a setting between
        trials). Raises ``ValueError`` naming a bad setting, :class:`SequenceError` while a
        run is in progress."""
        config = config.checked()
        poses = config.poses()
        with self._lock:
            if self._state is SequenceState.RUNNING:
                raise SequenceError("the settings cannot change while a grasp runs.")
            self.config, self._poses = config, poses

    def start(
        self,
        label: str | None = None,
        *,
        object_id: str | None = None,
        rotation_deg: float | None = None,
        plan_index: int | None = None,
    ) -> None:
        """Start one grasp of ``label`` (class id) on the worker thread; returns at once.

        Raises :class:`SequenceError` while a run is in progress, after an abort or failure
        not yet confirmed, or after :meth:`close`.
        """
        with self._lock:
            if self._state is SequenceState.RUNNING:
                raise SequenceError("a grasp is already running.")
            if self.needs_confirmation:
                raise SequenceError(
                    f"the last grasp {self._state.value}"
                    f"{': ' + self._reason if self._reason else ''}; the "
                    "operator must confirm before the arm moves again."
                )
            if self._state is SequenceState.CLOSED:
                raise SequenceError("the grasp sequence is closed.")
            if self._thread is not None:
                self._thread.join()
            self._abort.clear()
            self._reason = ""
            self._result = None
            self._trial_future = None
            self._trial_open = False
            self._phase = None
            self._phase_index = -1
            self._state = SequenceState.RUNNING
            trial = {
                "label": label,
                "object_id": object_id,
                "rotation_deg": rotation_deg,
                "plan_index": plan_index,
            }
            self._trial = trial
            self._thread = threading.Thread(
                target=self._run, args=(trial,), name="grasp-sequence", daemon=False
            )
        self._emit(SequenceState.RUNNING, f"grasp of {label or 'unlabelled object'} started")
        self._thread.start()

    def abort(self, reason: str = "stopped by the operator") -> bool:
        """Stop now: ``arm.stop()`` at once on this thread, the grip left as it is; the trial
        is stopped "aborted" (data kept). Returns True if a run was in progress. The arm is
        stopped even when no run is in progress."""
        self.abort_ns = time.monotonic_ns()
        try:
            self.arm.stop()
        except DeviceError as err:
            log.warning("grasp sequence: arm stop failed: %s", err)
        with self._lock:
            if self._state is not SequenceState.RUNNING or self._abort.is_set():
                return False
            self._reason = reason
            self._abort.set()
        self._emit(SequenceState.RUNNING, f"Stop: the arm is stopped ({reason})")
        return True

    def relabel(
        self, value, *, field: str = "label", reason: str = "", author: str | None = None
    ) -> None:
        """Change ``field`` ("label", "object_id", "rotation_deg") of the grasp in progress.

        Before its trial starts (HOME..GRASP) the trial is simply recorded with the new
        value; once it is recording, the change is a label event (old -> new, ``reason``).
        Raises :class:`SequenceError` when no grasp is running.
        """
        if field not in ("label", "object_id", "rotation_deg"):
            raise ValueError(f"field must be label, object_id or rotation_deg, not {field!r}")
        with self._lock:
            if self._state is not SequenceState.RUNNING:
                raise SequenceError("no grasp is running: set the label before starting.")
            recording = self._trial_open
            if not recording:
                self._trial[field] = value
        if recording:
            self.recorder.relabel_trial(
                value, field=field, reason=reason or "relabelled during the trial", author=author
            )
        with self._lock:
            self._trial[field] = value
        self._emit(SequenceState.RUNNING, f"{field} set to {value}")

    def confirm_after_abort(self) -> None:
        """The operator allows motion again after an abort or a failure."""
        with self._lock:
            if not self.needs_confirmation:
                return
            self._state = SequenceState.READY
            self._reason = ""
        self._emit(SequenceState.READY, "operator confirmed: motion allowed again")

    def join(self, timeout_s: float | None = None) -> SequenceResult | None:
        """Wait up to ``timeout_s`` seconds (None: forever) for the run; returns its result."""
        t = self._thread
        if t is not None:
            t.join(timeout_s)
        return self._result

    def wait(self, timeout_s: float | None = None) -> SequenceResult | None:
        """Same as :meth:`join`."""
        return self.join(timeout_s)

    def close(self, timeout_s: float = 10.0) -> None:
        """Abort a run in progress, join the worker; further starts raise. Safe twice."""
        if self.running:
            self.abort("the grasp sequence was closed")
        self.join(timeout_s)
        with self._lock:
            self._state = SequenceState.CLOSED

    def __enter__(self) -> GraspSequence:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- the worker --------------------------------------------------------------------------
    def _run(self, trial: dict) -> None:
        t0 = time.monotonic()
        self._gripped = False
        self._profile = None
        self.last_decision = None
        self._trial_status = None
        snapshots: dict = {}
        status, reason = "completed", ""
        try:
            for i, phase in enumerate(PHASES):
                self._enter(i, phase, trial)
                self._do_phase(phase, snapshots, trial)
                if phase == self.config.trial_until:
                    self._stop_trial("completed", "")
        except _Abort:
            status, reason = "aborted", self._reason or "stopped by the operator"
        except _Fail as err:
            status, reason = "failed", str(err)
            try:
                self.arm.stop()
            except DeviceError:
                pass
        except Exception as err:  # a bug: stop the arm, fail the trial, keep the data
            log.exception("grasp sequence: unexpected error")
            status, reason = "failed", f"internal error: {err}"
            try:
                self.arm.stop()
            except DeviceError:
                pass
        if status != "completed":
            self._stop_trial(status, reason)
        if self.recorder is not None:
            try:  # spectra from now on belong to no grasp phase
                self.recorder.mark_phase(None)
            except Exception:  # RecorderError: the recording ended meanwhile
                pass
        trial_id = None
        if self._trial_future is not None:
            try:
                trial_id = self._trial_future.result(5.0)
            except Exception:
                trial_id = None
        result = SequenceResult(
            status,
            reason,
            self._phase,
            trial_id,
            snapshots,
            time.monotonic() - t0,
            self._trial_status,
        )
        with self._lock:
            self._result = result
            self._reason = reason
            self._state = {
                "completed": SequenceState.COMPLETED,
                "aborted": SequenceState.ABORTED,
                "failed": SequenceState.FAILED,
            }[status]
        self._emit(self._state, f"grasp {status}" + (f": {reason}" if reason else ""))

    def _enter(self, index: int, phase: str, trial: dict) -> None:
        self._check()
        with self._lock:
            self._phase = phase
            self._phase_index = index
        rec = self.recorder
        if rec is not None:
            try:
                rec.mark_phase(phase)
                if phase == self.config.trial_from and 0 < index < len(PHASES) - 1:
                    self._trial_started_ns = time.monotonic_ns()
                    with self._lock:  # relabel() sees either the pending or the open trial
                        self._trial_future = rec.start_trial_nowait(**trial)
                        self._trial_open = True
            except Exception as err:  # RecorderError: not recording
                raise _Fail(f"{phase}: recording refused the phase ({err})") from None
        self._emit(SequenceState.RUNNING, phase)

    def _stop_trial(self, status: str, reason: str) -> None:
        with self._lock:
            if not self._trial_open:
                return
            self._trial_open = False
            self._trial_status = status
        try:
            self.recorder.stop_trial(status, reason)
        except Exception as err:
            log.warning("grasp sequence: could not stop the trial: %s", err)

    def _check(self) -> None:
        """Raise _Abort / _Fail for an abort, a gripper fault or an arm protective stop."""
        if self._abort.is_set():
            raise _Abort()
        try:
            st = self.arm.state()
        except DeviceError as err:
            raise _Fail(str(err)) from None
        if st.stop_reason:  # a safeguard stop, a safety fault, a move that ended short...
            raise _Fail(f"{self.arm.name}: {st.stop_reason}")
        if st.protective_stop or st.emergency_stop:
            what = "emergency stop" if st.emergency_stop else "protective stop"
            raise _Fail(
                f"{self.arm.name}: {what} ({st.mode}). Check the arm's "
                "surroundings, then release it on the teach pendant."
            )
        try:
            gs = self.gripper.status()
        except DeviceError as err:
            raise _Fail(str(err)) from None
        if gs.fault:
            raise _Fail(
                f"{self.gripper.name}: fault 0x{gs.fault:02X}: {gs.fault_message or 'fault'}."
            )
        if (
            self._gripped
            and self.config.check_held
            and self._phase in _HELD_PHASES
            and not gs.object_held
        ):
            raise _Fail(
                f"{self._phase}: the object slipped out of the fingers (they are at "
                f"{gs.position_mm:.1f} mm). Put it back in place, then retry."
            )

    def _sleep(self) -> None:
        self._abort.wait(1.0 / self.config.poll_hz)

    def _wait(self, phase: str, done: Callable[[], bool], what: str) -> None:
        deadline = time.monotonic() + self.config.timeout(phase)
        while True:
            self._check()
            if done():
                return
            if time.monotonic() > deadline:
                raise _Fail(f"{phase}: {what} within {self.config.timeout(phase):g} s.")
            self._sleep()

    def _call(self, fn, *args, **kw):
        try:
            return fn(*args, **kw)
        except DeviceError as err:
            raise _Fail(str(err)) from None

    def _move(self, phase: str, waypoint: str, speed: float | None = None) -> None:
        c = self.config
        target = self._poses[waypoint]
        speed = c.speed_m_s if speed is None else min(float(speed), c.max_speed_m_s)
        self._call(self.arm.move_linear, target, speed=speed, acceleration=c.acceleration_m_s2)

        def arrived() -> bool:
            st = self._call(self.arm.state)
            return not st.moving and float(np.linalg.norm(st.tcp_pose[:3] - target[:3])) < 2e-3

        deadline = time.monotonic() + c.timeout(phase)
        while True:
            self._check()
            if arrived():
                return
            if time.monotonic() > deadline:
                raise _Fail(
                    f"{phase}: the arm did not reach {waypoint} within {c.timeout(phase):g} s."
                )
            self._sleep()

    def _snapshot(self, phase: str, stream: str, snapshots: dict) -> None:
        if self.config.settle_s > 0:
            end = time.monotonic() + self.config.settle_s
            while time.monotonic() < end:
                self._check()
                self._sleep()
        arrival = time.monotonic_ns()
        sample = None
        if self.hub is not None:
            end = time.monotonic() + self.config.snapshot_wait_s
            while True:
                sample = self.hub.latest(stream)
                if sample is not None and sample.t_ns >= arrival:
                    break
                if time.monotonic() >= end:
                    break
                self._check()
                self._sleep()
        if sample is None:
            msg = f"{phase}: no {stream} frame to mark (the camera sends none)."
            if self.recorder is not None:
                self.recorder.add_event("warning", msg, stream)
            return
        snapshots[phase] = (stream, int(sample.t_ns))
        if self.recorder is not None:
            keep = getattr(self.recorder, "keep_frame", None)
            if keep is not None:
                keep(stream, sample.seq)  # stored whatever the recorder's frame rate
            self.recorder.add_event(
                "snapshot", f"{phase} {stream} frame t_ns={sample.t_ns} seq={sample.seq}", stream
            )

    def _adaptive_close(self) -> None:
        """CLOSE in adaptive mode (see :class:`SequenceConfig`); stores the decision as the
        trial's attributes."""
        from spectrogui.core.taxonomy.grasp_profiles import GraspProfileError

        c, g = self.config, self.gripper
        profiles = c.grasp_profiles()
        gentle = profiles.default
        profile, profile_of = gentle, "default"
        t0 = time.monotonic_ns()
        self._call(g.move, 0.0, speed=c.approach_speed, force_n=gentle.grip_force_n)
        decided = None
        before_contact = False
        deadline = time.monotonic() + c.timeout("CLOSE")
        while True:
            self._check()
            s = self._call(g.status)
            contact = s.object_held
            if decided is None and self.decision is not None:
                d = self.decision(self._trial_started_ns)
                if d is not None:
                    decided = (str(d[0]), float(d[1]), float(s.position_mm), time.monotonic_ns())
                    if not contact:
                        before_contact = True
                        try:
                            wanted = profiles.for_class(decided[0])
                            profile = profiles.within(wanted, c.force_cap_n, decided[0])
                            profile_of = decided[0] if decided[0] in profiles.classes else "default"
                        except GraspProfileError as err:
                            if self.recorder is not None:
                                self.recorder.add_event("warning", f"CLOSE: {err}", "gripper")
                        if profile is not gentle:
                            self._call(
                                g.move,
                                0.0,
                                speed=profile.finger_speed,
                                force_n=profile.grip_force_n,
                            )
            if contact:
                break
            if not s.moving and s.position_mm <= 0.5:
                raise _Fail(
                    "CLOSE: the fingers closed fully without touching an object (is it in place?)."
                )
            if time.monotonic() > deadline:
                raise _Fail(
                    f"CLOSE: the fingers did not reach the object within {c.timeout('CLOSE'):g} s."
                )
            self._sleep()
        self._gripped = True
        self._profile = profile
        attrs = {
            "adaptive": True,
            "decided_class": None if decided is None else decided[0],
            "decision_belief": None if decided is None else round(decided[1], 6),
            "decision_opening_mm": None if decided is None else round(decided[2], 3),
            "decision_time_s": None if decided is None else round((decided[3] - t0) / 1e9, 4),
            "decision_t_ns": None if decided is None else int(decided[3]),
            "decided_before_contact": before_contact,
            "grip_force_n": profile.grip_force_n,
            "profile": profile_of,
            "profile_finger_speed": profile.finger_speed,
            "profile_lift_speed_m_s": profile.lift_speed_m_s,
            "profile_hold_s": profile.hold_s,
        }
        self.last_decision = attrs
        if self.recorder is not None and self._trial_open:
            try:
                self.recorder.set_trial_attributes(attrs)
            except Exception as err:  # RecorderError: the recording ended meanwhile
                log.warning("grasp sequence: could not store the decision: %s", err)

    def _do_phase(self, phase: str, snapshots: dict, trial: dict) -> None:
        c = self.config
        g = self.gripper
        if phase == "HOME":
            if self._phase_index == 0:
                if not self._call(g.status).activated:
                    self._call(g.activate)
                self._call(g.open_fingers)
            self._move(phase, "HOME")
            if self._phase_index == 0:
                self._wait(phase, lambda: not g.status().moving, "the fingers did not open")
        elif phase == "PRE_GRASP":
            self._move(phase, "PRE_GRASP")
            self._snapshot(phase, self.scene_stream, snapshots)
        elif phase == "GRASP":
            self._move(phase, "GRASP")
            self._snapshot(phase, self.endoscope_stream, snapshots)
        elif phase == "CLOSE" and c.adaptive:
            self._adaptive_close()
        elif phase == "CLOSE":
            self._call(g.close_fingers, speed=c.grip_speed, force_n=c.force_threshold_n)

            def closed() -> bool:
                s = g.status()
                if s.object_held or s.force_n >= c.force_threshold_n:
                    return True
                if not s.moving and s.position_mm <= _CLOSED_MM:
                    raise _Fail(
                        "CLOSE: the fingers closed fully without touching an object "
                        "(is it in place?)."
                    )
                return False

            self._wait(phase, closed, "the fingers did not reach the object")
            self._gripped = self._call(g.status).object_held
        elif phase == "LIFT":
            speed = None if self._profile is None else self._profile.lift_speed_m_s
            self._move(phase, "PRE_GRASP", speed=speed)
        elif phase == "HOLD":
            hold = c.hold_s if self._profile is None else self._profile.hold_s
            end = time.monotonic() + hold
            while time.monotonic() < end:
                self._check()
                self._sleep()
        elif phase == "LOWER":
            self._move(phase, c.lower_to)
        elif phase == "RELEASE":
            self._call(g.open_fingers)
            self._wait(phase, lambda: not g.status().moving, "the fingers did not open")
