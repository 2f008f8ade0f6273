"""A rig: the set of devices one gripper station has, opened and closed together."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from .base import Arm, Camera, Device, DeviceError, Gripper, Spectrometer

__all__ = ["Rig"]


@dataclass
class Rig:
    """The devices of one station. ``world`` is the simulated table, only on the sim rig.

    ``open_all`` opens every device and collects failures instead of stopping at the first,
    so one unplugged camera does not keep the spectrometer from working.
    """

    spectrometer: Spectrometer
    scene_camera: Camera
    endoscope_camera: Camera
    gripper: Gripper
    arm: Arm
    world: Any = None
    name: str = "rig"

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
        """Close every device, ignoring errors from ones already gone."""
        for dev in reversed(self.devices):
            try:
                dev.close()
            except DeviceError:
                pass
