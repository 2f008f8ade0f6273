"""Build a :class:`~spectrogui.devices.rig.Rig` from a :class:`RigConfig`.

Each backend's module is imported only when a device uses it, so a library that is missing
(ur_rtde on aarch64, seabreeze not installed) only matters for that device: it becomes a
placeholder whose ``open`` raises :class:`DeviceNotFound` saying what to install, and the
rest of the rig works.
"""

from __future__ import annotations

import importlib
from typing import Any

from spectrogui.devices.base import (
    Arm,
    Camera,
    DeviceDisconnected,
    DeviceIdentity,
    DeviceNotFound,
    Gripper,
    Spectrometer,
)
from spectrogui.devices.config import DEVICE_SECTIONS, DeviceConfig, RigConfig, RigConfigError
from spectrogui.devices.rig import Rig

__all__ = ["build_rig", "build_device", "rig_from_spec", "DEVICE_NAMES", "BACKEND_CLASSES"]

#: Human names of the devices (as the status bar and the hub's streams show them).
DEVICE_NAMES = {
    "spectrometer": "spectrometer",
    "scene_camera": "scene camera",
    "endoscope_camera": "endoscope camera",
    "gripper": "gripper",
    "arm": "arm",
}

#: (section, backend) -> (module, class, pip package that module needs).
BACKEND_CLASSES: dict[tuple[str, str], tuple[str, str, str]] = {
    ("spectrometer", "stellarnet-usb"): (
        "spectrogui.devices.stellarnet.usb",
        "StellarNetUSB",
        "pyusb",
    ),
    ("spectrometer", "stellarnet-vendor"): (
        "spectrogui.devices.stellarnet.vendor",
        "StellarNetVendor",
        "stellarnet_driver3",
    ),
    ("spectrometer", "ocean"): (
        "spectrogui.devices.seabreeze_spectrometer",
        "OceanSpectrometer",
        "seabreeze",
    ),
    ("scene_camera", "opencv"): (
        "spectrogui.devices.opencv_camera",
        "OpenCVCamera",
        "opencv-python-headless",
    ),
    ("endoscope_camera", "opencv"): (
        "spectrogui.devices.opencv_camera",
        "OpenCVCamera",
        "opencv-python-headless",
    ),
    ("gripper", "robotiq-modbus"): (
        "spectrogui.devices.robotiq.modbus",
        "RobotiqModbusGripper",
        "pymodbus",
    ),
    ("gripper", "robotiq-socket"): ("spectrogui.devices.robotiq.urcap", "RobotiqSocketGripper", ""),
    ("arm", "ur-rtde"): ("spectrogui.devices.ur.rtde_arm", "URArm", "ur-rtde"),
}

_KIND_BASES = {
    "spectrometer": Spectrometer,
    "scene_camera": Camera,
    "endoscope_camera": Camera,
    "gripper": Gripper,
    "arm": Arm,
}


def _unavailable(section: str, backend: str, name: str, error: DeviceNotFound):
    """A device of ``section``'s kind that cannot open: every call raises ``error``."""
    base = _KIND_BASES[section]

    def fail(self, *args, **kwargs):
        raise DeviceDisconnected("is not available.", device=self.name, hint=str(error))

    def open_(self):
        self.last_error = error
        raise error

    def close(self):
        return None

    namespace: dict[str, Any] = {name_: fail for name_ in base.__abstractmethods__}
    namespace.update(
        open=open_,
        close=close,
        identity=property(
            lambda self: DeviceIdentity(base.kind, f"{backend} (unavailable)", "", backend)
        ),
        __doc__=f"Placeholder for a {backend} {base.kind} whose library is missing.",
    )
    # Values a window lays itself out with before the devices open: nominal ones.
    nominal = {
        "integration_limits_ms": (2.0, 65535.0),
        "integration_time_ms": 10.0,
        "scans_to_average": 1,
        "frame_size": (640, 480),
        "fps": 30.0,
    }
    for prop, value in nominal.items():
        if prop in namespace:
            namespace[prop] = property(lambda self, v=value: v)
    if "wavelengths" in namespace:
        from spectrogui.devices.stellarnet.protocol import nominal_wavelengths

        namespace["wavelengths"] = property(lambda self: nominal_wavelengths())
    cls = type(f"Unavailable{base.__name__}", (base,), namespace)
    return cls(name)


def _constructor(section: str, backend: str, name: str):
    """The backend's class, or (None, DeviceNotFound) when its module cannot be imported."""
    module, cls_name, package = BACKEND_CLASSES[(section, backend)]
    try:
        return getattr(importlib.import_module(module), cls_name), None
    except ImportError as err:
        missing = getattr(err, "name", "") or ""
        if missing.startswith("spectrogui"):
            msg = f'backend "{backend}" is not part of this SpectroGUI installation ({err}).'
            hint = "Update SpectroGUI, or choose another backend in the rig file."
        else:
            msg = f'backend "{backend}" needs the Python package {package or missing!r} ({err}).'
            hint = (
                f"pip install {package}"
                if package and package != "stellarnet_driver3"
                else "Install it, or choose another backend in the rig file."
            )
        return None, DeviceNotFound(msg, device=name, hint=hint)


def _arguments(config: RigConfig, dev: DeviceConfig, name: str) -> tuple[tuple, dict]:
    """Positional and keyword arguments of the backend's constructor."""
    p = dict(dev.params)
    key = (dev.section, dev.backend)
    if key == ("spectrometer", "stellarnet-usb"):
        return (), {
            "serial": p["serial"],
            "firmware_path": p["firmware"],
            "x_timing": p["x_timing"],
            "name": name,
        }
    if key == ("spectrometer", "stellarnet-vendor"):
        return (), {
            "index": p["index"],
            "x_timing": p["x_timing"],
            "smooth": p["smooth"],
            "name": name,
        }
    if key == ("spectrometer", "ocean"):
        return (), {
            "serial": p["serial"],
            "correct_dark_counts": p["correct_dark_counts"],
            "correct_nonlinearity": p["correct_nonlinearity"],
            "name": name,
        }
    if dev.backend == "opencv":
        source = p.pop("source")
        return (source,), {**p, "name": name}
    if key == ("gripper", "robotiq-modbus"):
        return (p["port"],), {
            "device_id": p["device_id"],
            "baudrate": p["baudrate"],
            "name": name,
            "timeout_s": p["timeout_s"],
            "poll_hz": p["poll_hz"],
            "scale": _gripper_scale(p),
        }
    if key == ("gripper", "robotiq-socket"):
        return (p["host"],), {"port": p["port"], "name": name, "scale": _gripper_scale(p)}
    if key == ("arm", "ur-rtde"):
        return (p["host"],), {
            "workspace": config.workspace.box(),
            "max_speed_m_s": config.limits.max_speed_m_s,
            "max_acceleration_m_s2": config.limits.max_acceleration_m_s2,
            "watchdog_hz": p["watchdog_hz"],
            "upper_range_registers": p["upper_range_registers"],
            "name": name,
        }
    raise RigConfigError(f"no constructor for backend {dev.backend!r} of [{dev.section}]")


def _gripper_scale(p: dict):
    from spectrogui.devices.robotiq.registers import OpeningScale

    try:
        return OpeningScale(open_count=p["open_count"], closed_count=p["closed_count"])
    except ValueError as err:
        raise RigConfigError(f"[gripper] open_count / closed_count: {err}.") from None


def build_device(config: RigConfig, section: str):
    """The one (non-simulated) device of ``section`` that ``config`` describes, not opened.

    Raises :class:`DeviceNotFound` when its library is missing, :class:`RigConfigError` for
    a simulated section (build the whole rig for those)."""
    dev = getattr(config, section)
    if dev.is_sim:
        raise RigConfigError(f"[{section}] is simulated; build_rig() builds simulated devices.")
    name = DEVICE_NAMES[section]
    cls, missing = _constructor(section, dev.backend, name)
    if cls is None:
        raise missing
    args, kwargs = _arguments(config, dev, name)
    return cls(*args, **kwargs)


def build_rig(
    config: RigConfig, *, spectrometer_rate_hz: float = 100.0, camera_fps: float = 30.0
) -> Rig:
    """The rig ``config`` describes; devices are built but not opened (``rig.open_all()``).

    Simulated devices come from one :func:`~spectrogui.devices.sim.build_sim_rig` (seed
    ``config.seed``; ``spectrometer_rate_hz`` / ``camera_fps`` as there), so they share a
    world; ``rig.world`` is that world only when every device is simulated. A backend whose
    library is missing gives a placeholder device whose ``open`` raises
    :class:`DeviceNotFound`. A constructor's :class:`DeviceConfigError` propagates.
    """
    sim = None
    if any(d.is_sim for d in config.devices.values()):
        from spectrogui.devices.sim import build_sim_rig

        sim = build_sim_rig(
            seed=config.seed, spectrometer_rate_hz=spectrometer_rate_hz, camera_fps=camera_fps
        )
    devices: dict[str, Any] = {}
    for section in DEVICE_SECTIONS:
        dev = getattr(config, section)
        name = DEVICE_NAMES[section]
        if dev.is_sim:
            devices[section] = getattr(sim, section)
            continue
        cls, missing = _constructor(section, dev.backend, name)
        if cls is None:
            devices[section] = _unavailable(section, dev.backend, name, missing)
            continue
        args, kwargs = _arguments(config, dev, name)
        devices[section] = cls(*args, **kwargs)
    world = sim.world if config.all_sim and sim is not None else None
    return Rig(**devices, world=world, name=config.name, config=config)


def rig_from_spec(
    spec: str,
    *,
    seed: int = 0,
    spectrometer_rate_hz: float = 100.0,
    camera_fps: float = 30.0,
    time_scale: float | None = None,
) -> Rig:
    """The rig named on the command line (``--rig``): "sim", "emulated" or a rig file path.
    ``time_scale``: the simulated rig's arm and fingers move that many times faster (1 on
    any other rig: real and emulated devices keep real time); None: the sim rig's default
    (:func:`~spectrogui.devices.sim.default_time_scale`).

    Raises :class:`RigConfigError` (a ValueError) for a file that is missing or invalid,
    :class:`~spectrogui.devices.base.DeviceError` when the emulated rig cannot start.
    """
    spec = str(spec)
    if spec == "sim":
        from spectrogui.devices.sim import build_sim_rig

        return build_sim_rig(
            seed=seed,
            spectrometer_rate_hz=spectrometer_rate_hz,
            camera_fps=camera_fps,
            time_scale=time_scale,
        )
    if spec == "emulated":
        from spectrogui.devices.emulated_rig import build_emulated_rig

        return build_emulated_rig(
            seed=seed, spectrometer_rate_hz=spectrometer_rate_hz, camera_fps=camera_fps
        )
    from pathlib import Path

    if not Path(spec).exists() and not spec.endswith(".toml"):
        raise RigConfigError(
            f'unknown rig {spec!r}: must be "sim", "emulated" or the '
            "path of a rig file (see resources/rig_example.toml)."
        )
    config = RigConfig.load(spec)
    return build_rig(config, spectrometer_rate_hz=spectrometer_rate_hz, camera_fps=camera_fps)
