"""Composition root: builds the rig, the acquisition hub, settings and calibration.

The only module that knows which backend is real. The main window receives an
:class:`AppContext` and never constructs devices itself.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass, field
from pathlib import Path

from .core.acquisition import AcquisitionHub
from .core.calibration_flow import CalibrationFlow, CalibrationStep
from .core.manual_control import ManualControl
from .core.session.recording import RecordingControl
from .core.settings import Setting, SettingsStore
from .core.spectrum_display import DisplayMode
from .devices.rig import Rig

log = logging.getLogger(__name__)

__all__ = ["AppContext", "app_home", "make_settings", "build_context"]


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
    store = SettingsStore(path, [
        Setting("spectrometer.integration_time_ms", 10.0, minimum=0.1, maximum=65535.0,
                unit="ms", label="Integration time",
                description="Exposure of one scan. Longer: more signal, risk of saturation."),
        Setting("spectrometer.scans_to_average", 1, minimum=1, maximum=1000,
                label="Scans to average",
                description="Scans averaged into one spectrum: noise falls as 1/sqrt(N)."),
        Setting("display.mode", DisplayMode.RAW.value,
                choices=[m.value for m in DisplayMode], label="Display"),
        Setting("display.smooth_window", 0, minimum=0, maximum=201, label="Smoothing",
                description="Savitzky-Golay window in pixels (order 5); 0 is off."),
        Setting("display.show_references", True, label="Show references"),
        Setting("calibration.n_scans", 20, minimum=1, maximum=1000,
                label="Scans per reference"),
        Setting("calibration.max_age_min", 30.0, minimum=1.0, maximum=24 * 60.0, unit="min",
                label="References valid for"),
        Setting("recording.folder", str((path.parent if path else Path.cwd()) / "sessions"),
                label="Session folder"),
        Setting("recording.label", "", label="Trial label"),
    ])
    store.load()
    return store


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
    _unlisten: list = field(default_factory=list)

    @property
    def world(self):
        """The simulated table (objects to place) on the sim rig, else None."""
        return self.rig.world

    def start(self) -> None:
        """Apply the stored spectrometer settings and start acquisition."""
        s = self.settings
        self.hub.configure_spectrometer(
            integration_time_ms=s["spectrometer.integration_time_ms"].value,
            scans_to_average=s["spectrometer.scans_to_average"].value)
        self._unlisten.append(s["spectrometer.integration_time_ms"].add_listener(
            lambda v: self.hub.configure_spectrometer(integration_time_ms=v)))
        self._unlisten.append(s["spectrometer.scans_to_average"].add_listener(
            lambda v: self.hub.configure_spectrometer(scans_to_average=v)))
        self.calibration.n_scans = s["calibration.n_scans"].value
        self._unlisten.append(s["calibration.n_scans"].add_listener(
            lambda v: setattr(self.calibration, "n_scans", v)))
        self.hub.start()

    def shutdown(self) -> None:
        """Stop every thread and close every device. Safe to call twice."""
        for unlisten in self._unlisten:
            unlisten()
        self._unlisten.clear()
        self.calibration.cancel()
        self.recording.shutdown()  # before the hub: every sample it received is written
        self.manual.stop()
        self.hub.stop()


def _sim_prepare_step(world):
    """On the simulated rig, act out what the calibration prompts ask a technician to do."""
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


def build_context(*, rig: str = "sim", home: str | os.PathLike | None = None, seed: int = 0,
                  spectrometer_rate_hz: float = 100.0, camera_fps: float = 30.0) -> AppContext:
    """Build the app for ``rig`` ("sim" for the simulated rig). Nothing is started yet."""
    home_dir = app_home(home)
    home_dir.mkdir(parents=True, exist_ok=True)
    if rig != "sim":
        raise ValueError(f"unknown rig {rig!r}: only 'sim' is available in this version")
    from .devices.sim import build_sim_rig

    the_rig = build_sim_rig(seed=seed, spectrometer_rate_hz=spectrometer_rate_hz,
                            camera_fps=camera_fps)
    hub = AcquisitionHub(the_rig)
    settings = make_settings(home_dir / "settings.json")
    prepare = _sim_prepare_step(the_rig.world) if the_rig.world is not None else None
    calibration = CalibrationFlow(hub, n_scans=settings["calibration.n_scans"].value,
                                  path=home_dir / "calibration.json", prepare_step=prepare)
    manual = ManualControl(the_rig.gripper, the_rig.arm)
    recording = RecordingControl(hub)
    return AppContext(the_rig, hub, settings, calibration, manual, home_dir, recording)
