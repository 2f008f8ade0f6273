"""One interface per device kind: spectrometer, camera, gripper, arm.

Backends (simulated, real, emulated) implement these; everything above ``devices/`` talks
only to these interfaces. Nothing here imports Qt or ``core``.

Threading contract: a device is driven by one reader thread (the acquisition hub's) plus
occasional commands from a controller thread. Implementations make ``read_*``/``status``
and the command methods safe to call from different threads. Blocking reads take a
``timeout_s`` and raise :class:`DeviceTimeout` rather than hang.

Errors: every failure a technician can meet is a :class:`DeviceError` whose message says
what happened and what to do ("Spectrometer not found: is the USB cable plugged in?"), not a
library traceback.
"""

from __future__ import annotations

import abc
import enum
import time
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

__all__ = [
    "DeviceError",
    "DeviceNotFound",
    "DeviceTimeout",
    "DeviceDisconnected",
    "DeviceFault",
    "DeviceConfigError",
    "DeviceState",
    "DeviceIdentity",
    "Device",
    "SpectrumReading",
    "Spectrometer",
    "FrameReading",
    "Camera",
    "ObjectDetection",
    "GripperStatus",
    "Gripper",
    "ArmState",
    "Arm",
]


# --------------------------------------------------------------------------- errors
class DeviceError(Exception):
    """Base of every device failure. ``str(err)`` is a message for a technician.

    ``device`` names the device ("spectrometer", "scene camera", ...) and ``hint`` says what
    to try; both are included in the message.
    """

    def __init__(self, message: str, *, device: str = "", hint: str = "") -> None:
        self.device = device
        self.hint = hint
        self.detail = message
        text = f"{device}: {message}" if device else message
        if hint:
            text = f"{text} {hint}"
        super().__init__(text)


class DeviceNotFound(DeviceError):
    """The device is not connected, not powered, or not at the configured address."""


class DeviceTimeout(DeviceError):
    """The device did not answer within the allowed time."""


class DeviceDisconnected(DeviceError):
    """The connection was lost while the device was in use."""


class DeviceFault(DeviceError):
    """The device reports a fault of its own (gripper fault code, protective stop, ...)."""

    def __init__(self, message: str, *, code: int | None = None, **kw) -> None:
        self.code = code
        super().__init__(message, **kw)


class DeviceConfigError(DeviceError):
    """A setting is out of the device's range or not supported by it."""


# --------------------------------------------------------------------------- common
class DeviceState(enum.Enum):
    """Life cycle of a device as shown in the status bar."""

    CLOSED = "closed"
    OPEN = "open"
    FAULT = "fault"


@dataclass(frozen=True)
class DeviceIdentity:
    """Who a device is: shown in the status bar and stored in session metadata."""

    kind: str  # "spectrometer" | "camera" | "gripper" | "arm"
    model: str  # e.g. "StellarNet BLUE-Wave", "Robotiq 2F-85"
    serial: str
    backend: str  # e.g. "sim", "stellarnet-usb", "modbus-rtu"
    firmware: str = ""

    def describe(self) -> str:
        """One line for people: ``"StellarNet BLUE-Wave (SIM-0001, sim)"``."""
        return f"{self.model} ({self.serial}, {self.backend})"


class Device(abc.ABC):
    """What every device has: open/close, identity, state, last error.

    Devices are context managers: ``with spec: ...`` opens and closes.
    """

    kind: ClassVar[str] = "device"

    def __init__(self, name: str) -> None:
        #: Human name of this device in this rig ("spectrometer", "scene camera").
        self.name = name
        self._state = DeviceState.CLOSED
        self.last_error: DeviceError | None = None

    @property
    def state(self) -> DeviceState:
        """Current life-cycle state."""
        return self._state

    @property
    def is_open(self) -> bool:
        """True while the device is open (including while faulted but connected)."""
        return self._state is not DeviceState.CLOSED

    @property
    @abc.abstractmethod
    def identity(self) -> DeviceIdentity:
        """Model, serial number and backend. Valid after :meth:`open`."""

    @abc.abstractmethod
    def open(self) -> None:
        """Connect to the device. Raises :class:`DeviceNotFound` and friends."""

    @abc.abstractmethod
    def close(self) -> None:
        """Release the device. Safe to call twice and on a device that never opened."""

    def _require_open(self) -> None:
        if self._state is DeviceState.CLOSED:
            raise DeviceDisconnected("is not open.", device=self.name, hint="Open it first.")

    def __enter__(self):
        self.open()
        return self

    def __exit__(self, *exc) -> None:
        self.close()


# --------------------------------------------------------------------------- spectrometer
@dataclass(frozen=True)
class SpectrumReading:
    """One spectrum as the device delivered it.

    ``counts``: float64 array of shape (n_pixels,), raw detector counts averaged over
    ``scans_averaged`` scans (not dark-corrected). ``integration_time_ms`` is per scan.
    ``device_seq`` counts the device's own scans so the hub can see gaps; ``device_time_ns``
    is when the device finished the scan, on ``time.monotonic_ns()``'s clock where known.
    """

    counts: np.ndarray
    integration_time_ms: float
    scans_averaged: int
    device_seq: int | None = None
    device_time_ns: int | None = None


class Spectrometer(Device):
    """A spectrometer with a fixed pixel-to-wavelength axis."""

    kind: ClassVar[str] = "spectrometer"
    #: Full-scale counts of one scan (16-bit ADC).
    max_counts: ClassVar[float] = 65535.0

    @property
    @abc.abstractmethod
    def wavelengths(self) -> np.ndarray:
        """Wavelength of each pixel in nm, shape (n_pixels,), increasing."""

    @property
    def n_pixels(self) -> int:
        """Number of detector pixels."""
        return int(self.wavelengths.shape[0])

    @property
    @abc.abstractmethod
    def integration_limits_ms(self) -> tuple[float, float]:
        """Smallest and largest integration time the device accepts, in ms."""

    @property
    @abc.abstractmethod
    def integration_time_ms(self) -> float:
        """Integration time per scan in ms."""

    @property
    @abc.abstractmethod
    def scans_to_average(self) -> int:
        """How many scans the device averages into one reading (>= 1)."""

    @abc.abstractmethod
    def configure(
        self, *, integration_time_ms: float | None = None, scans_to_average: int | None = None
    ) -> None:
        """Change acquisition settings; the next reading uses them.

        Raises :class:`DeviceConfigError` for values outside the device's limits.
        """

    @abc.abstractmethod
    def read_spectrum(self, timeout_s: float = 1.0) -> SpectrumReading:
        """Block until the next spectrum is ready and return it.

        Raises :class:`DeviceTimeout` if none arrives within ``timeout_s`` plus the
        integration time, :class:`DeviceDisconnected` if the device went away.
        """


# --------------------------------------------------------------------------- camera
@dataclass(frozen=True)
class FrameReading:
    """One camera frame: ``image`` is uint8 (height, width, 3) in RGB order."""

    image: np.ndarray
    device_seq: int | None = None
    device_time_ns: int | None = None


class Camera(Device):
    """A colour camera delivering frames at a nominal rate."""

    kind: ClassVar[str] = "camera"

    @property
    @abc.abstractmethod
    def frame_size(self) -> tuple[int, int]:
        """(width, height) in pixels, as the device accepted it."""

    @property
    @abc.abstractmethod
    def fps(self) -> float:
        """Nominal frame rate the device accepted, frames per second."""

    @abc.abstractmethod
    def read_frame(self, timeout_s: float = 1.0) -> FrameReading:
        """Block until the next frame and return it (the newest, older ones are dropped)."""


# --------------------------------------------------------------------------- gripper
class ObjectDetection(enum.IntEnum):
    """Robotiq gOBJ semantics, shared by every gripper backend."""

    MOVING = 0  # fingers moving towards the request, no object detected
    CONTACT_OPENING = 1  # stopped by contact while opening
    CONTACT_CLOSING = 2  # stopped by contact while closing: an object is held
    AT_POSITION = 3  # reached the requested position, no object


@dataclass(frozen=True)
class GripperStatus:
    """Decoded gripper state.

    Positions are finger openings in mm (0 = closed, ``max_opening_mm`` = open);
    ``force_n`` is the estimated grip force in newtons; ``current_ma`` the motor current.
    ``fault`` is the device's fault code (0 = none) and ``fault_message`` its meaning.
    """

    activated: bool
    moving: bool
    object: ObjectDetection
    position_mm: float
    requested_mm: float
    force_n: float
    current_ma: float
    fault: int = 0
    fault_message: str = ""
    device_time_ns: int | None = None

    @property
    def object_held(self) -> bool:
        """True when the fingers stopped on an object while closing."""
        return self.object is ObjectDetection.CONTACT_CLOSING


#: The Robotiq 2F-85's grip force range (N): force register 0 applies the minimum force
#: (not zero), 255 the maximum, linearly in between.
MIN_GRIP_FORCE_N = 20.0
MAX_GRIP_FORCE_N = 235.0


def grip_force_from_percent(percent: float) -> float:
    """Newtons the 2F-85 applies at ``percent`` of its force *register* range (rounded to a
    whole register value): ``grip_force_from_percent(2.5)`` is rFR 6, about 25.1 N."""
    register = round(min(100.0, max(0.0, float(percent))) / 100.0 * 255)
    return MIN_GRIP_FORCE_N + (MAX_GRIP_FORCE_N - MIN_GRIP_FORCE_N) * register / 255.0


#: The paper's grasp force "2.5 %" on the real scale: about 25.1 N (it printed 5.9 N,
#: 2.5 % of 235 N, but register 0 already applies 20 N).
PAPER_GRIP_FORCE_N = grip_force_from_percent(2.5)


class Gripper(Device):
    """A parallel gripper with position, speed and force control (forces in N, on the
    2F-85's 20-235 N scale)."""

    kind: ClassVar[str] = "gripper"
    max_opening_mm: ClassVar[float] = 85.0
    min_force_n: ClassVar[float] = MIN_GRIP_FORCE_N
    max_force_n: ClassVar[float] = MAX_GRIP_FORCE_N

    @abc.abstractmethod
    def activate(self, timeout_s: float = 20.0) -> None:
        """Run the activation routine; blocks until activated or raises."""

    @abc.abstractmethod
    def move(
        self, opening_mm: float, *, speed: float = 1.0, force_n: float = PAPER_GRIP_FORCE_N
    ) -> None:
        """Start moving to ``opening_mm``; returns at once. ``speed`` is 0..1 of maximum,
        ``force_n`` from :attr:`min_force_n` to :attr:`max_force_n`."""

    def open_fingers(self, *, speed: float = 1.0) -> None:
        """Start opening fully (at the minimum force)."""
        self.move(self.max_opening_mm, speed=speed, force_n=self.min_force_n)

    def close_fingers(self, *, speed: float = 0.5, force_n: float = PAPER_GRIP_FORCE_N) -> None:
        """Start closing until contact or fully closed, stopping at ``force_n``."""
        self.move(0.0, speed=speed, force_n=force_n)

    @abc.abstractmethod
    def stop(self) -> None:
        """Stop the fingers where they are (keeps the grip)."""

    @abc.abstractmethod
    def status(self) -> GripperStatus:
        """Read and decode the current status (one round trip to the device)."""

    @abc.abstractmethod
    def clear_fault(self) -> None:
        """Clear a fault the device allows to be cleared; re-activates only where the
        fault needs it (activation moves the fingers through their stroke)."""


# --------------------------------------------------------------------------- arm
@dataclass(frozen=True)
class ArmState:
    """Actual arm state.

    ``tcp_pose``: (6,) x, y, z in metres and rx, ry, rz axis-angle in radians, base frame.
    ``joints``: (6,) joint angles in radians. ``moving`` is True while a motion runs.
    ``stop_reason``: "" while the arm can move; otherwise one line saying what stopped it
    (a safeguard stop, a safety fault, a move that ended short of its target...) and what
    to do.
    """

    tcp_pose: np.ndarray
    joints: np.ndarray
    moving: bool
    protective_stop: bool = False
    emergency_stop: bool = False
    mode: str = "running"
    device_time_ns: int | None = None
    stop_reason: str = ""


class Arm(Device):
    """A robot arm moved in Cartesian space, asynchronously."""

    kind: ClassVar[str] = "arm"

    @abc.abstractmethod
    def move_linear(self, pose, *, speed: float = 0.1, acceleration: float = 0.5) -> None:
        """Start a linear move of the TCP to ``pose`` (6,), metres and radians; m/s, m/s^2.

        Returns at once; poll :meth:`state` for ``moving`` to become False. Raises
        :class:`DeviceConfigError` for a target outside the configured workspace.
        """

    @abc.abstractmethod
    def stop(self, deceleration: float = 2.0) -> None:
        """Stop any motion now, decelerating at ``deceleration`` m/s^2."""

    @abc.abstractmethod
    def state(self) -> ArmState:
        """Actual pose, joints and safety state."""

    def clear_protective_stop(self) -> None:
        """Release a protective stop (where the arm allows it remotely) so moves work again.

        The default raises :class:`DeviceError`: not every arm supports it.
        """
        raise DeviceError(
            "releasing a protective stop is not supported by this arm.",
            device=self.name,
            hint="Release it on the teach pendant.",
        )


def now_ns() -> int:
    """The clock every sample is stamped with (``time.monotonic_ns``)."""
    return time.monotonic_ns()
