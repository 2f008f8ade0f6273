"""A rig: the set of devices one gripper station has, opened and closed together."""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from spectrogui.devices.base import Arm, Camera, Device, DeviceError, Gripper, Spectrometer

__all__ = ["Rig"]

log = logging.getLogger(__name__)


@dataclass
class Rig:
    """The devices of one station. ``world`` is the simulated table, only on the sim rig.

    ``open_all`` opens every device and collects failures instead of stopping at the first,
    so one unplugged camera does not keep the spectrometer from working.

    ``closers`` are extra resources the rig owns (protocol emulators of the emulated rig),
    called by :meth:`close_all` after the devices, last added first. ``extras`` names
    helper objects for tests and demos (e.g. ``{"gripper emulator": ...}``); ``config`` is
    the :class:`~spectrogui.devices.config.RigConfig` the rig was built from, if any.
    """

    spectrometer: Spectrometer
    scene_camera: Camera
    endoscope_camera: Camera
    gripper: Gripper
    arm: Arm
    world: Any = None
    name: str = "rig"
    closers: list[Callable[[], None]] = field(default_factory=list)
    extras: dict[str, Any] = field(default_factory=dict)
    config: Any = None

    @property
    def devices(self) -> list[Device]:
        """Every device of the rig, in a stable order."""
        return [self.spectrometer, self.scene_camera, self.endoscope_camera, self.gripper, self.arm]

    @property
    def is_simulated(self) -> bool:
        """True for the simulated rig (which has a world to place objects in)."""
        return self.world is not None

    def open_all(self) -> dict[str, DeviceError]:
        """Open every device; return ``{device name: error}`` for those that failed."""
        failures: dict[str, DeviceError] = {}
        for dev in self.devices:
            try:
                dev.open()
            except DeviceError as err:
                dev.last_error = err
                failures[dev.name] = err
        return failures

    def close_all(self) -> None:
        """Close every device, ignoring errors from ones already gone, then run the
        ``closers`` (each once: a second call finds none left)."""
        for dev in reversed(self.devices):
            try:
                dev.close()
            except DeviceError:
                pass
        while self.closers:
            closer = self.closers.pop()
            try:
                closer()
            except Exception:  # one emulator failing to stop must not keep the rest running
                log.exception("%s: stopping %r failed", self.name, closer)
