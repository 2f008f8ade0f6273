"""The GUI's context: the station of :mod:`spectrogui.composition` plus what the window adds.

:func:`build_context` builds the rig, hub and calibration through
:func:`~spectrogui.composition.build_station` (the same code the headless commands use) and
adds the settings, jog control, recording, waypoints, the grasp wizard's control and the live
classifier. The main window receives an :class:`AppContext` and never constructs devices.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass, field
from pathlib import Path

from spectrogui.composition import (  # app_home, make_settings: re-exported for callers
    Station,
    app_home,
    build_station,
    make_settings,
    sim_prepare_step,
)
from spectrogui.core.acquisition.hub import AcquisitionHub
from spectrogui.core.grasp.collection_control import CollectionControl
from spectrogui.core.grasp.manual_control import ManualControl
from spectrogui.core.grasp.waypoints import WaypointBook
from spectrogui.core.model.live_engine import LiveClassification
from spectrogui.core.session.recording import RecordingControl
from spectrogui.core.settings import SettingsStore
from spectrogui.core.spectra.calibration_procedure import CalibrationFlow
from spectrogui.core.taxonomy.editing import TAXONOMY_FILE, TaxonomyStore
from spectrogui.devices.rig import Rig

log = logging.getLogger(__name__)

__all__ = ["AppContext", "app_home", "make_settings", "build_context"]


@dataclass
class AppContext:
    """Everything the main window is handed: rig, hub, settings, calibration, jog control."""

    rig: Rig
    hub: AcquisitionHub
    settings: SettingsStore
    calibration: CalibrationFlow
    manual: ManualControl
    home: Path
    recording: RecordingControl
    taxonomy: TaxonomyStore | None = None
    waypoints: WaypointBook | None = None
    collection: CollectionControl | None = None
    live: LiveClassification | None = None  # built by build_context
    station: Station | None = None  # what build_context built the rig, hub and calibration as
    _unlisten: list = field(default_factory=list)

    @property
    def world(self):
        """The simulated table (objects to place) on the sim rig, else None."""
        return self.rig.world

    def current_taxonomy(self):
        """The class taxonomy as edited in the app (``taxonomy.toml``), else the default."""
        if self.taxonomy is not None:
            return self.taxonomy.taxonomy
        from spectrogui.core.taxonomy.classes import default_taxonomy

        return default_taxonomy()

    def start(self) -> None:
        """Apply the stored spectrometer settings and start acquisition."""
        s = self.settings
        self.hub.configure_spectrometer(
            integration_time_ms=s["spectrometer.integration_time_ms"].value,
            scans_to_average=s["spectrometer.scans_to_average"].value,
        )
        self._unlisten.append(
            s["spectrometer.integration_time_ms"].add_listener(
                lambda v: self.hub.configure_spectrometer(integration_time_ms=v)
            )
        )
        self._unlisten.append(
            s["spectrometer.scans_to_average"].add_listener(
                lambda v: self.hub.configure_spectrometer(scans_to_average=v)
            )
        )
        self.calibration.n_scans = s["calibration.n_scans"].value
        self._unlisten.append(
            s["calibration.n_scans"].add_listener(lambda v: setattr(self.calibration, "n_scans", v))
        )
        self.hub.start()
        if self.live is not None:
            self.live.start()

    def shutdown(self) -> None:
        """Stop every thread and close every device. Safe to call twice."""
        for unlisten in self._unlisten:
            unlisten()
        self._unlisten.clear()
        self.calibration.cancel()
        if self.collection is not None:
            self.collection.shutdown()  # a grasp in progress stops; its trial is kept
        if self.live is not None:
            self.live.stop()  # before the recorder: its last predictions are stored
        self.recording.shutdown()  # before the hub: every sample it received is written
        self.manual.stop()
        self.hub.stop()
        self.rig.close_all()  # also when the hub never started: emulators must stop


#: Kept for callers of the old name (tests, bench scripts): see ``composition.sim_prepare_step``.
_sim_prepare_step = sim_prepare_step


def build_context(
    *,
    rig: str = "sim",
    home: str | os.PathLike | None = None,
    seed: int = 0,
    spectrometer_rate_hz: float = 100.0,
    camera_fps: float = 30.0,
    replay_speed: float = 1.0,
    replay_loop: bool = False,
    model_path: str | os.PathLike | None = None,
    demo: bool = False,
) -> AppContext:
    """Build the app for ``rig``: "sim" (the simulated rig), "emulated" (real gripper and arm
    drivers against protocol emulators), "replay:SESSION" (a recorded session played at
    ``replay_speed``, looping with ``replay_loop``) or the path of a rig file. Nothing is
    started yet. ``model_path``: a model file the live classifier uses from the start;
    ``demo``: the window opens as the demo workspace (live belief and banner large).

    Raises ValueError (``RigConfigError``) for a bad rig file and ``DeviceError`` when the
    emulated rig cannot start; both carry a one-line message.
    """
    home_dir = app_home(home)
    home_dir.mkdir(parents=True, exist_ok=True)
    settings = make_settings(home_dir / "settings.json")
    station = build_station(
        rig,
        seed=seed,
        spectrometer_rate_hz=spectrometer_rate_hz,
        camera_fps=camera_fps,
        n_scans=settings["calibration.n_scans"].value,
        calibration_path=home_dir / "calibration.json",
        replay_speed=replay_speed,
        replay_loop=replay_loop,
    )
    the_rig, hub = station.rig, station.hub
    manual = ManualControl(the_rig.gripper, the_rig.arm)
    recording = RecordingControl(hub)
    ctx = AppContext(the_rig, hub, settings, station.calibration, manual, home_dir, recording)
    ctx.station = station
    _add_collection(ctx, **_rig_config_collection(the_rig))
    ctx.live = _live_classification(ctx)
    station.follow_replayed_trials(ctx.live)  # a replayed trial starts a new belief
    ctx.collection.decision = ctx.live.decision_since  # what an adaptive grasp asks
    ctx.demo = bool(demo)
    if model_path is not None:
        from spectrogui.core.model.model_file import load_model

        try:
            ctx.live.set_model(load_model(model_path))
        except BaseException:
            station.close()
            raise
    return ctx


def _live_classification(ctx: AppContext) -> LiveClassification:
    """The live classifier: spectra of the hub, reflectance with the current calibration,
    gated by the recorded grasp phase each spectrum arrived in (the recording's trial
    timeline: updates only from CLOSE to RELEASE of a grasp, by the spectrum alone
    otherwise), predictions into the running recording (no model until the user picks
    one)."""
    return LiveClassification(
        ctx.hub,
        ctx.calibration,
        taxonomy=ctx.current_taxonomy(),
        phases=ctx.recording.timeline,
        predictions=ctx.recording,
    )


def _rig_config_collection(rig: Rig) -> dict:
    """Waypoint defaults, workspace check, saver and limits from a rig file (none on the
    sim rig): taught waypoints are written back into the rig file. The emulated rig checks
    waypoints against the box its arm driver enforces."""
    config = rig.config
    if config is None:
        box = rig.extras.get("workspace")
        return {"check": box.check} if box is not None else {}
    from spectrogui.devices.sim.world import SimWorld

    # Waypoints the file does not set yet start at the simulated poses, to be taught.
    defaults = {"HOME": SimWorld.HOME, "PRE_GRASP": SimWorld.PRE_GRASP, "GRASP": SimWorld.GRASP}
    defaults.update({k: list(v) for k, v in config.waypoints.items() if k in defaults})
    settings = config.sequence_settings()
    settings.pop("waypoints")
    return {
        "waypoint_defaults": defaults,
        "stored_waypoints": {},
        "check": config.workspace.box().check if config.workspace is not None else None,
        "save": config.waypoint_saver() if config.path is not None else None,
        "limits": settings,
    }


class SettingsMotion:
    """The grasp settings in force (a
    :class:`~spectrogui.core.grasp.collection_control.MotionSource`): speed, hold, finger
    speed and the held check from ``settings``, capped by the rig's ``limits`` (a rig
    file's speed/force limits); adaptive grasps get the force cap and the grasp
    ``profiles`` of the taxonomy in force (a
    :class:`~spectrogui.core.grasp.collection_control.TaxonomySource`)."""

    def __init__(self, settings: SettingsStore, limits: dict | None = None, profiles=None):
        self.settings, self.limits, self.profiles = settings, dict(limits or {}), profiles

    def sequence_kwargs(self) -> dict:
        """SequenceConfig keyword arguments from the settings now (a new dict)."""
        settings = self.settings
        kw = {
            "speed_m_s": settings["sequence.speed_m_s"].value,
            "hold_s": settings["sequence.hold_s"].value,
            "grip_speed": settings["sequence.grip_speed"].value,
            "check_held": settings["sequence.check_held"].value,
        }
        if settings["sequence.adaptive"].value:
            kw["adaptive"] = True
            kw["force_cap_n"] = settings["sequence.force_cap_n"].value
            source = self.profiles
            kw["profiles"] = source.taxonomy.profiles if source is not None else None
        kw.update(self.limits)
        if "max_speed_m_s" in kw:
            kw["speed_m_s"] = min(kw["speed_m_s"], kw["max_speed_m_s"])
        return kw


def _add_collection(
    ctx: AppContext,
    *,
    waypoint_defaults=None,
    stored_waypoints=None,
    check=None,
    save=None,
    limits: dict | None = None,
) -> None:
    """Give ``ctx`` the taxonomy store, the waypoints and the grasp wizard's control.

    On the simulated rig waypoints default to the simulated world's poses and are saved in
    ``home/waypoints_sim.json``; a rig config passes its own defaults, check and saver.
    """
    from spectrogui.core.grasp.waypoints import json_saver, load_json

    ctx.taxonomy = TaxonomyStore(ctx.home / TAXONOMY_FILE)
    if waypoint_defaults is None:
        from spectrogui.devices.sim.world import SimWorld

        waypoint_defaults = {
            "HOME": SimWorld.HOME,
            "PRE_GRASP": SimWorld.PRE_GRASP,
            "GRASP": SimWorld.GRASP,
        }
        if check is None:
            from spectrogui.devices.workspace import WorkspaceBox

            # The simulated table: in front of the base, above the table top.
            check = WorkspaceBox((-0.1, -0.4, 0.0), (0.5, 0.4, 0.32)).check
        path = ctx.home / "waypoints_sim.json"
        stored_waypoints = load_json(path) if stored_waypoints is None else stored_waypoints
        save = save or json_saver(path)
    ctx.waypoints = WaypointBook(waypoint_defaults, stored=stored_waypoints, check=check, save=save)
    # The emulated rig's spectrometer and cameras are simulated: its table gets the object.
    station = ctx.station if ctx.station is not None else Station(ctx.rig, ctx.hub, ctx.calibration)
    ctx.collection = CollectionControl(
        ctx.rig,
        ctx.hub,
        ctx.recording,
        ctx.waypoints,
        taxonomy=ctx.taxonomy,
        motion=SettingsMotion(ctx.settings, limits, profiles=ctx.taxonomy),
        calibration=ctx.calibration,
        place=station.place,
    )
