"""The one composition root: rig, acquisition hub, calibration and grasp runs, built once.

The GUI (:func:`spectrogui.app.build_context`) and every headless command (``record``,
``collect``, ``calibrate``) build their objects here, from the same code: which backend a
``--rig`` names, the hub over it, the calibration procedure (which on a simulated table
places the probe cap and the white tile itself), the table objects are placed on, the
recording a plan run writes into and the plan run with its grasp sequence.

Nothing here is started: the caller starts the hub (and a recorder) and owns them; the
:class:`Station` closes what it built.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from spectrogui.core.acquisition.hub import AcquisitionHub
from spectrogui.core.settings import Setting, SettingsStore
from spectrogui.core.spectra.calibration_procedure import CalibrationFlow, CalibrationStep
from spectrogui.core.spectra.display import DisplayMode
from spectrogui.devices.rig import Rig

if TYPE_CHECKING:  # only for annotations: a command imports the grasp modules it uses
    from spectrogui.core.grasp.plan import Plan
    from spectrogui.core.grasp.plan_run import PlanRun
    from spectrogui.core.grasp.sequence import SequenceConfig
    from spectrogui.core.session.recorder import Recorder
    from spectrogui.core.session.store import Session
    from spectrogui.devices.config import RigConfig

__all__ = [
    "Station",
    "SessionRecording",
    "app_home",
    "make_settings",
    "build_rig_for",
    "build_station",
    "sim_prepare_step",
    "REPLAY_PREFIX",
    "replay_path",
    "build_replay_rig_for",
]

#: ``--rig replay:SESSION`` plays a recorded session as the rig.
REPLAY_PREFIX = "replay:"


def replay_path(rig) -> Path | None:
    """The session a ``replay:SESSION`` rig spec names, else None."""
    if isinstance(rig, str) and rig.startswith(REPLAY_PREFIX):
        return Path(rig[len(REPLAY_PREFIX) :])
    return None


def build_replay_rig_for(path: str | os.PathLike, *, speed: float = 1.0, loop: bool = False):
    """A replay rig of the session at ``path``: the session is read here (core) and its
    streams handed to the replay devices as plain arrays. Returns the rig; its
    ``extras["replay source"]`` is the :class:`~spectrogui.core.session.replay_source.
    ReplaySource` (its recorded calibration), closed with the rig.

    Raises ``SessionError`` for a file that cannot be replayed, ValueError for a bad speed.
    """
    from spectrogui.core.session.replay_source import read_replay_source
    from spectrogui.devices.replay import ReplayFrames, ReplaySpectra, build_replay_rig

    source = read_replay_source(path)
    try:
        sp = source.spectra
        spectra = ReplaySpectra(
            sp["t_ns"],
            sp["counts"],
            sp["integration_ms"],
            sp["scans"],
            sp["seq"],
            source.wavelengths,
        )
        frames = {cam: ReplayFrames(f.t_ns, f.image, f.size) for cam, f in source.frames.items()}
        rig = build_replay_rig(
            spectra,
            scene=frames.get("scene"),
            endoscope=frames.get("endoscope"),
            gripper=source.gripper,
            arm=source.arm,
            trial_starts_ns=source.trial_starts_ns,
            identities=source.identities,
            speed=speed,
            loop=loop,
            name=f"replay of {Path(path).name}",
        )
    except BaseException:
        source.close()
        raise
    rig.extras["replay source"] = source
    rig.closers.append(source.close)
    return rig


def app_home(override: str | os.PathLike | None = None) -> Path:
    """Folder for settings, window layout and calibration.

    ``override``, else ``$SPECTROGUI_HOME``, else ``$XDG_DATA_HOME/spectrogui`` (default
    ``~/.local/share/spectrogui``).
    """
    if override:
        return Path(override)
    if os.environ.get("SPECTROGUI_HOME"):
        return Path(os.environ["SPECTROGUI_HOME"])
    base = os.environ.get("XDG_DATA_HOME") or Path.home() / ".local" / "share"
    return Path(base) / "spectrogui"


def make_settings(path: Path | None) -> SettingsStore:
    """The app's persistent settings, loaded from ``path`` when it exists."""
    store = SettingsStore(
        path,
        [
            Setting(
                "spectrometer.integration_time_ms",
                10.0,
                minimum=0.1,
                maximum=65535.0,
                unit="ms",
                label="Integration time",
                description="Exposure of one scan. Longer: more signal, risk of saturation.",
            ),
            Setting(
                "spectrometer.scans_to_average",
                1,
                minimum=1,
                maximum=1000,
                label="Scans to average",
                description="Scans averaged into one spectrum: noise falls as 1/sqrt(N).",
            ),
            Setting(
                "display.mode",
                DisplayMode.RAW.value,
                choices=[m.value for m in DisplayMode],
                label="Display",
            ),
            Setting(
                "display.smooth_window",
                0,
                minimum=0,
                maximum=201,
                label="Smoothing",
                description="Savitzky-Golay window in pixels (order 5); 0 is off.",
            ),
            Setting("display.show_references", True, label="Show references"),
            Setting(
                "calibration.n_scans", 20, minimum=1, maximum=1000, label="Scans per reference"
            ),
            Setting(
                "calibration.max_age_min",
                30.0,
                minimum=1.0,
                maximum=24 * 60.0,
                unit="min",
                label="References valid for",
            ),
            Setting(
                "recording.folder",
                str((path.parent if path else Path.cwd()) / "sessions"),
                label="Session folder",
            ),
            Setting("recording.label", "", label="Trial label"),
            Setting("wizard.session_path", "", label="Session of the plan in progress"),
            Setting(
                "sequence.speed_m_s",
                0.1,
                minimum=0.005,
                maximum=1.0,
                unit="m/s",
                label="Arm speed",
                description="Speed of the arm's moves in the grasp.",
            ),
            Setting(
                "sequence.hold_s",
                1.0,
                minimum=0.0,
                maximum=60.0,
                unit="s",
                label="Hold",
                description="How long the object is held lifted (paper: 1 s).",
            ),
            Setting(
                "sequence.grip_speed",
                0.5,
                minimum=0.01,
                maximum=1.0,
                label="Finger speed",
                description="Closing speed, 0-1 of the gripper's maximum.",
            ),
            Setting(
                "sequence.adaptive",
                False,
                label="Adaptive grasp",
                description="Close slowly while the live classifier decides; a decision "
                "before contact grips with that class's grasp profile, else the gentlest.",
            ),
            Setting(
                "sequence.force_cap_n",
                235.0,
                minimum=20.0,
                maximum=235.0,
                unit="N",
                label="Grip force cap",
                description="The highest grip force an adaptive grasp may use; a grasp "
                "profile above it is refused.",
            ),
            Setting(
                "sequence.check_held",
                True,
                label="Fail if the object slips",
                description="LIFT, HOLD and LOWER fail the trial as soon as the gripper no "
                "longer holds the object.",
            ),
        ],
    )
    store.load()
    return store


def sim_prepare_step(world) -> Callable[[CalibrationStep], None]:
    """On a simulated table, act out what the calibration prompts ask a technician to do:
    the probe cap for the dark reference, the white tile for the white one, and the object
    that was on the table back afterwards."""
    state = {"before": world.target}

    def prepare(step: CalibrationStep) -> None:
        if step is CalibrationStep.DARK_PROMPT:
            if world.target not in ("dark_cap", "white_tile"):
                state["before"] = world.target
            world.place("dark_cap")
        elif step is CalibrationStep.WHITE_PROMPT:
            world.place("white_tile")
        elif step in (CalibrationStep.DONE, CalibrationStep.IDLE):
            if world.target in ("dark_cap", "white_tile"):
                world.place(state["before"])

    return prepare


def build_rig_for(
    rig: str | os.PathLike | RigConfig,
    *,
    seed: int = 0,
    spectrometer_rate_hz: float = 100.0,
    camera_fps: float = 30.0,
    replay_speed: float = 1.0,
    replay_loop: bool = False,
    time_scale: float | None = None,
) -> Rig:
    """The rig ``--rig`` names ("sim", "emulated", "replay:SESSION", a rig file path) or a
    loaded :class:`~spectrogui.devices.config.RigConfig`; devices built, not opened.
    A replay plays at ``replay_speed`` times real time, in a loop with ``replay_loop``;
    the simulated rig's arm and fingers move ``time_scale`` times faster than commanded
    (None: the sim rig's default, 1 or ``$SPECTROGUI_SIM_TIME_SCALE``).

    Raises ``RigConfigError`` (a ValueError) for a bad rig file and ``DeviceError`` when the
    emulated rig cannot start; both carry a one-line message.
    """
    from spectrogui.devices.config import RigConfig
    from spectrogui.devices.factory import build_rig, rig_from_spec

    session = replay_path(rig)
    if session is not None:
        return build_replay_rig_for(session, speed=replay_speed, loop=replay_loop)
    if isinstance(rig, RigConfig):
        return build_rig(rig, spectrometer_rate_hz=spectrometer_rate_hz, camera_fps=camera_fps)
    return rig_from_spec(
        str(rig),
        seed=seed,
        spectrometer_rate_hz=spectrometer_rate_hz,
        camera_fps=camera_fps,
        time_scale=time_scale,
    )


@dataclass(frozen=True)
class SessionRecording:
    """A recorder writing into an open session: what a
    :class:`~spectrogui.core.grasp.plan_run.PlanRun` records into when no
    :class:`~spectrogui.core.session.recording.RecordingControl` owns them (headless)."""

    recorder: Recorder
    session: Session


def _every_spectrum(wavelengths, reflectance) -> bool:
    """The in-view gate of a replay of imported spectra: every spectrum is of an object."""
    return True


@dataclass
class Station:
    """One gripper station as built for the GUI or a command: the ``rig``, its ``hub`` and
    the ``calibration`` procedure against that hub.

    ``table`` is the simulated table objects are placed on: the sim rig's world, or the
    emulated rig's (its spectrometer and cameras are simulated); None on a real rig.
    """

    rig: Rig
    hub: AcquisitionHub
    calibration: CalibrationFlow

    @property
    def table(self) -> Any:
        """The simulated table (``place(object_id)``, ``target``), or None on a real rig."""
        if self.rig.world is not None:
            return self.rig.world
        return self.rig.extras.get("sim world")

    @property
    def place(self) -> Callable[[str], None] | None:
        """Puts a class's object on the simulated table; None on a real rig."""
        table = self.table
        return table.place if table is not None else None

    @property
    def replay(self):
        """The replay's :class:`~spectrogui.devices.replay.ReplayClock` (trial starts, end
        of the replay), or None when the rig is not a replay."""
        return self.rig.extras.get("replay clock")

    def follow_replayed_trials(self, live) -> None:
        """On a replay, start a new belief of ``live`` (a ``LiveClassification``) wherever
        a recorded trial started, as the recording's did; nothing on other rigs. A replay
        of imported spectra (no gripper states: SLURP, CSV) classifies every spectrum."""
        if self.replay is None:
            return
        self.replay.on_trial_start(live.trial_starts_at)
        source = self.rig.extras.get("replay source")
        if source is not None and source.gripper is None and source.trial_starts_ns:
            # Imported spectra (SLURP, CSV): every one was taken of an object, and nothing
            # recorded tells an empty probe apart, so the in-view gate (tuned to the
            # probe's lamp) is not applied.
            live.gate = _every_spectrum

    @property
    def places_references(self) -> bool:
        """True when the calibration places the probe cap and the white tile itself."""
        return self.calibration.prepare_step is not None

    def plan_run(
        self,
        plan: Plan,
        recording,
        *,
        config: SequenceConfig | None = None,
        taxonomy=None,
        config_source: Callable[[], SequenceConfig] | None = None,
    ) -> PlanRun:
        """A :class:`~spectrogui.core.grasp.plan_run.PlanRun` of ``plan`` on this station's
        arm and gripper, recording into ``recording`` (a ``RecordingControl`` or a
        :class:`SessionRecording`), objects placed on the simulated table if there is one."""
        from spectrogui.core.grasp.plan_run import PlanRun

        return PlanRun(
            plan,
            recording,
            self.rig.arm,
            self.rig.gripper,
            self.hub,
            config=config,
            taxonomy=taxonomy,
            place=self.place,
            config_source=config_source,
        )

    def close(self) -> None:
        """Stop the hub and close every device (the emulated rig's emulators too); safe twice."""
        self.calibration.cancel()
        self.hub.stop()
        self.rig.close_all()


def build_station(
    rig: str | os.PathLike | RigConfig = "sim",
    *,
    seed: int = 0,
    spectrometer_rate_hz: float = 100.0,
    camera_fps: float = 30.0,
    n_scans: int = 20,
    calibration_path: Path | None = None,
    replay_speed: float = 1.0,
    replay_loop: bool = False,
    time_scale: float | None = None,
) -> Station:
    """The :class:`Station` for ``rig`` (see :func:`build_rig_for`); nothing started.

    ``n_scans`` readings are averaged per reference; ``calibration_path`` is where the
    procedure keeps its references (the app's ``calibration.json``; None: not saved). On
    a rig with a simulated table (sim, emulated) the procedure places the probe cap and the
    white tile itself. A replay (``"replay:SESSION"``) calibrates with the session's own
    references (and never saves them to ``calibration_path``).
    """
    the_rig = build_rig_for(
        rig,
        seed=seed,
        spectrometer_rate_hz=spectrometer_rate_hz,
        camera_fps=camera_fps,
        replay_speed=replay_speed,
        replay_loop=replay_loop,
        time_scale=time_scale,
    )
    source = the_rig.extras.get("replay source")
    if source is not None:
        calibration_path = None
    try:
        hub = AcquisitionHub(the_rig)
        table = the_rig.world if the_rig.world is not None else the_rig.extras.get("sim world")
        prepare = sim_prepare_step(table) if table is not None else None
        flow = CalibrationFlow(hub, n_scans=n_scans, path=calibration_path, prepare_step=prepare)
        if source is not None and source.calibration is not None:
            from spectrogui.core.spectra.calibration import Calibration

            flow.calibration = Calibration.from_dict(source.calibration)
    except BaseException:
        the_rig.close_all()
        raise
    return Station(the_rig, hub, flow)
