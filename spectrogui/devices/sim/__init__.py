"""The simulated rig: every device of a gripper station, acting on one shared world.

``build_sim_rig()`` is what the app starts on without a rig config. Nothing here imports Qt,
pyqtgraph or ``spectrogui.core``.
"""

from __future__ import annotations

import math
import os

from spectrogui.devices.rig import Rig
from spectrogui.devices.sim.arm import SimArm
from spectrogui.devices.sim.camera import SimCamera
from spectrogui.devices.sim.gripper import SimGripper
from spectrogui.devices.sim.materials import (
    CALIBRATION_TARGETS,
    DARK_CAP,
    MATERIALS,
    WHITE_TILE,
    CalibrationTarget,
    Material,
    get_target,
    material_ids,
)
from spectrogui.devices.sim.spectrometer import SimSpectrometer
from spectrogui.devices.sim.world import SimWorld

__all__ = [
    "build_sim_rig",
    "SimWorld",
    "SimSpectrometer",
    "SimCamera",
    "SimGripper",
    "SimArm",
    "Material",
    "CalibrationTarget",
    "MATERIALS",
    "CALIBRATION_TARGETS",
    "WHITE_TILE",
    "DARK_CAP",
    "material_ids",
    "get_target",
    "TIME_SCALE_ENV",
    "default_time_scale",
]

#: Environment variable naming the default ``time_scale`` of :func:`build_sim_rig` (1 when
#: unset): the test suite sets it so every simulated grasp, in the test process and in the
#: ``spectrogui`` processes it starts, runs faster than real time.
TIME_SCALE_ENV = "SPECTROGUI_SIM_TIME_SCALE"


def default_time_scale() -> float:
    """The simulated rig's default time scale: ``$SPECTROGUI_SIM_TIME_SCALE``, else 1.0.

    Raises ValueError (one line, naming the variable) when it is not a positive number."""
    text = os.environ.get(TIME_SCALE_ENV, "").strip()
    if not text:
        return 1.0
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"${TIME_SCALE_ENV} must be a positive number, not {text!r}")
    return value


def build_sim_rig(
    *,
    seed: int = 0,
    spectrometer_rate_hz: float = 100.0,
    camera_fps: float = 30.0,
    initial_target: str | None = "green apple/real",
    gripper_activation_s: float = 0.5,
    spectrometer_buffer_s: float = 0.25,
    time_scale: float | None = None,
) -> Rig:
    """A :class:`~spectrogui.devices.rig.Rig` of simulated devices sharing one world.

    The world (``rig.world``, a :class:`SimWorld` seeded with ``seed``) starts with
    ``initial_target`` on the table (None = empty), the arm at GRASP and the fingers open
    (85 mm), so the spectrometer shows the object's signal as soon as it is opened.
    Devices: "spectrometer" (free-running at ``spectrometer_rate_hz``, 10 ms, 1 scan),
    "scene camera" and "endoscope camera" (640x480 at ``camera_fps``), "gripper" (not yet
    activated; activation takes ``gripper_activation_s``) and "arm". Every device's seed
    derives from ``seed``. The devices are not opened: call ``rig.open_all()``.

    The spectrometer buffers ``spectrometer_buffer_s`` of scans (at least 64), as fast
    spectrometers with an on-board buffer do, so that a host that stalls briefly (virtual
    machines here pause a process for 30-150 ms several times a minute) catches up instead of
    losing scans; a reader that falls further behind loses them, and the hub counts them.

    ``time_scale`` > 1 runs the arm's moves and the fingers that many times faster than
    commanded, so tests run simulated grasps faster than real time; the spectrometer and the
    cameras keep their real rates, and every timestamp stays on ``time.monotonic_ns``.
    None (the default) takes :func:`default_time_scale` (``$SPECTROGUI_SIM_TIME_SCALE`` or 1).
    """
    if time_scale is None:
        time_scale = default_time_scale()
    fifo_depth = max(64, math.ceil(spectrometer_buffer_s * spectrometer_rate_hz))
    world = SimWorld(seed=seed, target=initial_target)
    spectrometer = SimSpectrometer(
        world,
        seed=world.derive_seed("spectrometer"),
        rate_hz=spectrometer_rate_hz,
        name="spectrometer",
        fifo_depth=fifo_depth,
    )
    scene = SimCamera(
        world, "scene", fps=camera_fps, seed=world.derive_seed("scene camera"), name="scene camera"
    )
    endoscope = SimCamera(
        world,
        "endoscope",
        fps=camera_fps,
        seed=world.derive_seed("endoscope camera"),
        name="endoscope camera",
    )
    gripper = SimGripper(
        world,
        name="gripper",
        seed=world.derive_seed("gripper"),
        activation_s=gripper_activation_s,
        time_scale=time_scale,
    )
    arm = SimArm(world, name="arm", seed=world.derive_seed("arm"), time_scale=time_scale)
    return Rig(
        spectrometer=spectrometer,
        scene_camera=scene,
        endoscope_camera=endoscope,
        gripper=gripper,
        arm=arm,
        world=world,
        name="simulated rig",
    )
