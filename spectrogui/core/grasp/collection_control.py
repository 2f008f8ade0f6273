"""Dataset collection from the interactive app: one plan into one session at a time.

:class:`CollectionControl` is what the grasp wizard is handed. It opens (or resumes) a
session with a plan, starts recording into it, and builds the
:class:`~spectrogui.core.grasp.plan_run.PlanRun` whose grasp sequence uses the taught waypoints and
the motion settings. It also finds an unfinished plan left by a crash or a restart
(:func:`find_unfinished`), so the wizard can offer to resume it. Qt-free.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

from spectrogui.core.grasp.plan import Plan, PlanError, entry_status, stored_plan
from spectrogui.core.grasp.plan_run import PlanRun, PlanRunError
from spectrogui.core.grasp.sequence import SequenceConfig
from spectrogui.core.session import SESSION_SUFFIX, Session, SessionError

if TYPE_CHECKING:
    from spectrogui.core.spectra.calibration_procedure import CalibrationSource
    from spectrogui.core.taxonomy.classes import Taxonomy

log = logging.getLogger(__name__)

__all__ = [
    "CollectionControl",
    "UnfinishedPlan",
    "find_unfinished",
    "TaxonomySource",
    "MotionSource",
    "FixedMotion",
]


@runtime_checkable
class TaxonomySource(Protocol):
    """Where the taxonomy in force is read each time it is needed (it changes while the
    app runs: a variety renamed during a plan is named anew). The app's
    :class:`~spectrogui.core.taxonomy.editing.TaxonomyStore` is one."""

    @property
    def taxonomy(self) -> Taxonomy:
        """The current taxonomy."""
        ...


class MotionSource(Protocol):
    """The grasp motion settings in force, read before each run: keyword arguments of
    :class:`SequenceConfig` (``speed_m_s`` in m/s, ``hold_s`` in s, ``grip_speed`` 0..1,
    ``force_threshold_n`` in N, limits...), without the waypoints."""

    def sequence_kwargs(self) -> dict[str, Any]:
        """The current settings, a new dict each call."""
        ...


@dataclass(frozen=True)
class FixedMotion:
    """A :class:`MotionSource` that never changes (headless callers, tests)."""

    kwargs: tuple[tuple[str, Any], ...] = ()

    @classmethod
    def of(cls, **kwargs: Any) -> FixedMotion:
        """``FixedMotion.of(speed_m_s=0.5, hold_s=0.2)``."""
        return cls(tuple(kwargs.items()))

    def sequence_kwargs(self) -> dict[str, Any]:
        """A copy of the fixed settings."""
        return dict(self.kwargs)


#: Seconds a plan's recording keeps before each trial's start and after its stop; the time
#: between trials (the operator placing the next object) and after the plan is not stored.
PLAN_ROLL_S = 0.5


@dataclass(frozen=True)
class UnfinishedPlan:
    """A session holding a plan that is not done: where it would resume."""

    path: Path
    plan: Plan
    next_index: int  # 0-based plan index of the first unfinished trial
    done: int
    total: int
    last_status: str  # of that trial's latest attempt ("pending", "interrupted", ...)


def find_unfinished(path: str | Path | None, taxonomy=None) -> UnfinishedPlan | None:
    """The unfinished plan stored in the session ``path`` (read-only), else None.

    Any problem with the file (missing, damaged, no plan) gives None: this only serves an
    offer to resume, never an error.
    """
    if not path:
        return None
    path = Path(path)
    if not path.is_file():
        return None
    try:
        session = Session.open(path, read_only=True)
    except SessionError:
        return None
    try:
        plan = stored_plan(session, taxonomy)
        if plan is None:
            return None
        status = entry_status(session, plan)
    except (PlanError, SessionError) as err:
        log.info("no plan to resume in %s: %s", path, err)
        return None
    finally:
        session.close()
    todo = [e for e in plan.entries if status[e.index] not in ("completed", "skipped")]
    if not todo:
        return None
    done = len(plan) - len(todo)
    return UnfinishedPlan(path, plan, todo[0].index, done, len(plan), status[todo[0].index])


class CollectionControl:
    """Starts and ends plan runs on the rig for the wizard.

    ``recording``: the app's :class:`~spectrogui.core.session.recording.RecordingControl`;
    ``waypoints``: the :class:`~spectrogui.core.grasp.waypoints.WaypointBook`; ``motion``
    (a :class:`MotionSource`) gives the current :class:`SequenceConfig` settings (speeds,
    hold, force...; None: the defaults); ``taxonomy`` (a :class:`TaxonomySource`) names
    classes in the prompts; ``calibration`` holds the calibration in force (a
    ``CalibrationFlow``; stored with the session when recording starts); ``place`` puts a
    class's object on the simulated table (None on a real rig).
    """

    def __init__(
        self,
        rig,
        hub,
        recording,
        waypoints,
        *,
        taxonomy: TaxonomySource | None = None,
        motion: MotionSource | None = None,
        calibration: CalibrationSource | None = None,
        place: Callable[[str], None] | None = None,
    ) -> None:
        self.rig = rig
        self.hub = hub
        self.recording = recording
        self.waypoints = waypoints
        self.taxonomy = taxonomy
        self.motion: MotionSource = motion if motion is not None else FixedMotion()
        self.calibration = calibration
        self.place = place
        self.run: PlanRun | None = None
        #: Seconds recorded before and after each trial of a plan (nothing in between).
        self.trial_roll_s: float = PLAN_ROLL_S
        #: ``decision(since_ns)`` of the live classifier, asked by adaptive grasps.
        self.decision: Callable[[int], tuple[str, float] | None] | None = None

    @property
    def simulated(self) -> bool:
        """True on the simulated rig (a dry run: nothing real moves)."""
        return bool(getattr(self.rig, "is_simulated", False))

    def sequence_config(self) -> SequenceConfig:
        """The grasp settings for the next run: waypoints + motion settings, checked."""
        kwargs = self.motion.sequence_kwargs()
        return SequenceConfig(waypoints=self.waypoints.poses(), **kwargs).checked()

    def begin(self, plan: Plan, path: str | Path) -> PlanRun:
        """Record into ``path`` (created, or resumed if it holds ``plan``) and return the run.

        Raises :class:`SessionError` for a file that cannot be used, :class:`PlanError` if
        it holds another plan, :class:`PlanRunError` while another run is open or another
        file is being recorded.
        """
        if self.run is not None:
            raise PlanRunError("a plan is already open; close it first.")
        path = Path(path)
        if path.suffix != SESSION_SUFFIX:
            path = path.with_name(path.name + SESSION_SUFFIX)
        rec = self.recording
        started_here = False
        if rec.recording and rec.path != path:
            raise PlanRunError(f"already recording into {rec.path}; stop that recording first.")
        config = self.sequence_config()
        if not rec.recording:
            cal = self.calibration.calibration if self.calibration is not None else None
            rec.start(
                path,
                metadata={
                    "rig": getattr(self.rig, "name", "rig"),
                    "created_by": "spectrogui grasp wizard",
                },
                calibration=cal.to_dict() if cal is not None else None,
                trial_roll_s=self.trial_roll_s,  # a plan records its trials, not idle time
            )
            started_here = True
        try:
            self.run = PlanRun(
                plan,
                rec,
                self.rig.arm,
                self.rig.gripper,
                self.hub,
                config=config,
                taxonomy=self.taxonomy,
                place=self.place,
                config_source=self.sequence_config,
            )
            self.run.sequence.decision = self.decision
        except Exception:
            if started_here:
                rec.stop()
            raise
        return self.run

    def stop_arm(self) -> None:
        """Stop the arm now, with or without a run (a jog may be moving it)."""
        if self.run is not None:
            self.run.abort("stopped by the operator")
            return
        try:
            self.rig.arm.stop()
        except Exception as err:  # DeviceError: the arm is gone; nothing more to stop
            log.warning("stop: %s", err)

    def end(self) -> None:
        """Close the run (aborting a grasp in progress) and stop recording. Safe twice."""
        run, self.run = self.run, None
        if run is not None:
            run.close()
            if self.recording.recording:
                self.recording.stop()

    def shutdown(self) -> None:
        """Stop everything this owns (the app is quitting)."""
        self.end()
