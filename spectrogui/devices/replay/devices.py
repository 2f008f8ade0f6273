"""Replay devices: a recorded session's streams played back through the device interfaces.

Each device is handed plain arrays (what the composition root read from the session file;
nothing here reads a session) and a shared :class:`~.clock.ReplayClock`. The spectrometer
and cameras block in ``read_*`` until their next recorded sample is due on the hub's clock,
as a free-running device does; the gripper and arm report, whenever they are polled, the
state recorded at the replay's current time. A replay takes no commands: moving the fingers
or the arm raises :class:`DeviceConfigError` saying so; ``stop`` is harmless.
"""

from __future__ import annotations

import bisect
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from spectrogui.devices.base import (
    MIN_GRIP_FORCE_N,
    Arm,
    ArmState,
    Camera,
    DeviceConfigError,
    DeviceDisconnected,
    DeviceIdentity,
    DeviceNotFound,
    DeviceState,
    DeviceTimeout,
    FrameReading,
    Gripper,
    GripperStatus,
    ObjectDetection,
    Spectrometer,
    SpectrumReading,
)
from spectrogui.devices.replay.clock import ReplayClock

__all__ = [
    "ReplaySpectra",
    "ReplayFrames",
    "ReplaySpectrometer",
    "ReplayCamera",
    "ReplayGripper",
    "ReplayArm",
]

_NO_COMMANDS = "Replay a session to watch it; grasp on the simulated rig or a real one."


@dataclass(frozen=True)
class ReplaySpectra:
    """Recorded spectra, oldest first: ``t_ns`` (n,) when each was taken (the device's
    time where recorded, else arrival), ``counts`` (n, n_pixels) raw counts,
    ``integration_ms`` (n,), ``scans`` (n,), ``seq`` (n,) the recorded sequence numbers,
    ``wavelengths`` (n_pixels,) nm."""

    t_ns: np.ndarray
    counts: np.ndarray
    integration_ms: np.ndarray
    scans: np.ndarray
    seq: np.ndarray
    wavelengths: np.ndarray


@dataclass(frozen=True)
class ReplayFrames:
    """Recorded frames of one camera: ``t_ns`` (n,), ``image(i)`` decodes frame ``i`` to
    RGB uint8 (h, w, 3), ``size`` (width, height)."""

    t_ns: np.ndarray
    image: Callable[[int], np.ndarray]
    size: tuple[int, int]


def _identity(kind: str, recorded: dict | None, fallback: str) -> DeviceIdentity:
    rec = recorded or {}
    model = str(rec.get("model") or fallback)
    return DeviceIdentity(kind, f"{model} (replay)", str(rec.get("serial", "")), "replay")


class _Player:
    """Blocking playback of one timed stream on the clock (spectrometer, cameras)."""

    def __init__(self, device, clock: ReplayClock, t_ns: np.ndarray) -> None:
        self.device = device
        self.clock = clock
        self.t_ns = np.asarray(t_ns, dtype=np.int64)
        self.lap = 0
        self.index = 0
        self.wake = threading.Event()

    def skip_to_now(self) -> None:
        """Resume where the replay is now (a device opened late or reopened)."""
        lap, t = self.clock.now()
        self.lap = lap
        self.index = int(np.searchsorted(self.t_ns, t, side="left"))

    def next(self, timeout_s: float) -> tuple[int, int, int]:
        """Wait for the next sample: ``(index, lap, due on the hub's clock)``."""
        deadline = time.monotonic_ns() + int(max(0.0, timeout_s) * 1e9)
        while True:
            self.device._require_open()
            if self.index >= self.t_ns.size:
                if self.clock.loop and self.t_ns.size:
                    self.lap += 1
                    self.index = 0
                    continue
                wait_ns = deadline - time.monotonic_ns()
                if wait_ns > 0:
                    self.wake.wait(wait_ns / 1e9)
                    continue
                raise DeviceTimeout(
                    "the replayed session has ended.",
                    device=self.device.name,
                    hint="Add --loop to play it again and again.",
                )
            due = self.clock.to_hub(int(self.t_ns[self.index]), self.lap)
            now = time.monotonic_ns()
            if now >= due:
                i = self.index
                self.index += 1
                return i, self.lap, due
            if now >= deadline:
                raise DeviceTimeout(
                    f"no recorded sample within {timeout_s:g} s.", device=self.device.name
                )
            self.wake.wait(min(due, deadline) / 1e9 - now / 1e9)


class ReplaySpectrometer(Spectrometer):
    """Plays :class:`ReplaySpectra` at their recorded times (scaled by the clock's speed).

    Every recorded spectrum is delivered, none skipped: a reader that falls behind gets the
    waiting ones at once. ``device_seq`` is the recorded sequence number (plus the lap
    times the count, when looping), ``device_time_ns`` when the spectrum was taken, mapped
    onto the hub's clock. Settings are the recorded ones: ``configure`` accepts them and
    refuses others.
    """

    def __init__(
        self,
        spectra: ReplaySpectra,
        clock: ReplayClock,
        *,
        identity: dict | None = None,
        name: str = "spectrometer",
    ) -> None:
        super().__init__(name)
        self._spectra = spectra
        self._clock = clock
        self._wl = np.asarray(spectra.wavelengths, dtype=np.float64)
        self._wl.setflags(write=False)
        self._player = _Player(self, clock, spectra.t_ns)
        self._identity = _identity("spectrometer", identity, "recorded spectrometer")
        self._current = 0

    @property
    def identity(self) -> DeviceIdentity:
        """The recorded spectrometer's model, marked "(replay)", backend "replay"."""
        return self._identity

    def open(self) -> None:
        """Start (or resume) playing: the clock starts with the first device opened."""
        if self._spectra.t_ns.size == 0:
            raise DeviceNotFound("the session holds no spectra to replay.", device=self.name)
        first = not self._clock.started
        self._clock.start()
        if not first and self._state is DeviceState.CLOSED:
            self._player.skip_to_now()
        self._state = DeviceState.OPEN

    def close(self) -> None:
        """Stop playing; a blocked read raises :class:`DeviceDisconnected`."""
        self._state = DeviceState.CLOSED
        self._player.wake.set()
        self._player.wake = threading.Event()

    @property
    def wavelengths(self) -> np.ndarray:
        """The recorded wavelength axis, nm (n_pixels,)."""
        return self._wl

    @property
    def integration_limits_ms(self) -> tuple[float, float]:
        """The smallest and largest recorded integration times, ms."""
        it = self._spectra.integration_ms
        return (float(np.min(it)), float(np.max(it))) if it.size else (0.0, 0.0)

    @property
    def integration_time_ms(self) -> float:
        """Integration time of the spectrum playing now, ms."""
        return float(self._spectra.integration_ms[self._current]) if self._spectra.t_ns.size else 0

    @property
    def scans_to_average(self) -> int:
        """Scans averaged into the spectrum playing now."""
        return int(self._spectra.scans[self._current]) if self._spectra.t_ns.size else 1

    def configure(
        self, *, integration_time_ms: float | None = None, scans_to_average: int | None = None
    ) -> None:
        """Accepts the recorded settings; other values raise :class:`DeviceConfigError`."""
        if integration_time_ms is not None and not np.isclose(
            integration_time_ms, self.integration_time_ms
        ):
            raise DeviceConfigError(
                f"a replay plays the recorded integration time "
                f"({self.integration_time_ms:g} ms), not {integration_time_ms:g} ms.",
                device=self.name,
            )
        if scans_to_average is not None and int(scans_to_average) != self.scans_to_average:
            raise DeviceConfigError(
                f"a replay plays the recorded averaging ({self.scans_to_average} scans), "
                f"not {scans_to_average}.",
                device=self.name,
            )

    def read_spectrum(self, timeout_s: float = 1.0) -> SpectrumReading:
        """The next recorded spectrum, when it is due. Raises :class:`DeviceTimeout` once a
        replay without loop has ended, :class:`DeviceDisconnected` when closed."""
        try:
            i, lap, due = self._player.next(timeout_s)
        except DeviceDisconnected:
            raise
        s = self._spectra
        self._current = i
        self._clock.passed(lap, int(s.t_ns[i]))
        return SpectrumReading(
            counts=np.array(s.counts[i], dtype=np.float64),
            integration_time_ms=float(s.integration_ms[i]),
            scans_averaged=int(s.scans[i]),
            device_seq=int(s.seq[i]) + lap * (int(s.seq[-1]) + 1),
            device_time_ns=due,
        )


class ReplayCamera(Camera):
    """Plays :class:`ReplayFrames` at their recorded times; a session without frames of
    this camera opens with :class:`DeviceNotFound`."""

    def __init__(
        self,
        frames: ReplayFrames | None,
        clock: ReplayClock,
        *,
        identity: dict | None = None,
        name: str = "camera",
    ) -> None:
        super().__init__(name)
        self._frames = frames
        self._clock = clock
        self._player = _Player(
            self, clock, frames.t_ns if frames is not None else np.zeros(0, np.int64)
        )
        self._identity = _identity("camera", identity, "recorded camera")

    @property
    def identity(self) -> DeviceIdentity:
        """The recorded camera, marked "(replay)", backend "replay"."""
        return self._identity

    def open(self) -> None:
        """Start playing; :class:`DeviceNotFound` when the session recorded no frames."""
        if self._frames is None or self._frames.t_ns.size == 0:
            raise DeviceNotFound(
                "the replayed session recorded no frames of this camera.", device=self.name
            )
        first = not self._clock.started
        self._clock.start()
        if not first and self._state is DeviceState.CLOSED:
            self._player.skip_to_now()
        self._state = DeviceState.OPEN

    def close(self) -> None:
        """Stop playing."""
        self._state = DeviceState.CLOSED
        self._player.wake.set()
        self._player.wake = threading.Event()

    @property
    def frame_size(self) -> tuple[int, int]:
        """(width, height) of the recorded frames."""
        return self._frames.size if self._frames is not None else (640, 480)

    @property
    def fps(self) -> float:
        """The recorded mean frame rate times the replay speed."""
        t = self._frames.t_ns if self._frames is not None else np.zeros(0)
        if t.size < 2 or t[-1] <= t[0]:
            return 0.0
        return (t.size - 1) / ((t[-1] - t[0]) / 1e9) * self._clock.speed

    def read_frame(self, timeout_s: float = 1.0) -> FrameReading:
        """The next recorded frame, decoded, when it is due."""
        i, lap, due = self._player.next(timeout_s)
        return FrameReading(
            image=self._frames.image(i),
            device_seq=i + lap * int(self._frames.t_ns.size),
            device_time_ns=due,
        )


class _StatePlayback:
    """The recorded state at the replay's current time (index of the latest row)."""

    def __init__(self, clock: ReplayClock, t_ns: np.ndarray) -> None:
        self.clock = clock
        self.t_ns = [int(t) for t in np.asarray(t_ns, dtype=np.int64)]

    def index(self) -> int:
        _, t = self.clock.now()
        return max(0, bisect.bisect_right(self.t_ns, t) - 1)


class ReplayGripper(Gripper):
    """Reports the recorded gripper states (``columns``: arrays ``t_ns``, ``position_mm``,
    ``requested_mm``, ``force_n``, ``current_ma``, ``object``, ``activated``, ``moving``,
    ``fault``); takes no commands."""

    def __init__(
        self,
        columns: dict[str, np.ndarray] | None,
        clock: ReplayClock,
        *,
        identity: dict | None = None,
        name: str = "gripper",
    ) -> None:
        super().__init__(name)
        self._cols = columns
        self._clock = clock
        n = 0 if columns is None else len(columns["t_ns"])
        self._play = _StatePlayback(clock, columns["t_ns"] if n else np.zeros(0, np.int64))
        self._identity = _identity("gripper", identity, "recorded gripper")

    @property
    def identity(self) -> DeviceIdentity:
        """The recorded gripper, marked "(replay)", backend "replay"."""
        return self._identity

    def open(self) -> None:
        """Start reporting; :class:`DeviceNotFound` when no gripper states were recorded."""
        if not self._play.t_ns:
            raise DeviceNotFound(
                "the replayed session recorded no gripper states.", device=self.name
            )
        self._clock.start()
        self._state = DeviceState.OPEN

    def close(self) -> None:
        """Stop reporting."""
        self._state = DeviceState.CLOSED

    def activate(self, timeout_s: float = 20.0) -> None:
        """Refused: a replay takes no commands."""
        raise DeviceConfigError(
            "a replayed gripper takes no commands.", device=self.name, hint=_NO_COMMANDS
        )

    def move(
        self, opening_mm: float, *, speed: float = 1.0, force_n: float = MIN_GRIP_FORCE_N
    ) -> None:
        """Refused: a replay takes no commands."""
        raise DeviceConfigError(
            "a replayed gripper takes no commands.", device=self.name, hint=_NO_COMMANDS
        )

    def stop(self) -> None:
        """Nothing moves in a replay: does nothing."""

    def clear_fault(self) -> None:
        """Nothing to clear in a replay: does nothing."""

    def status(self) -> GripperStatus:
        """The state recorded at the replay's current time."""
        self._require_open()
        c, i = self._cols, self._play.index()
        return GripperStatus(
            activated=bool(c["activated"][i]),
            moving=bool(c["moving"][i]),
            object=ObjectDetection(int(c["object"][i])),
            position_mm=float(c["position_mm"][i]),
            requested_mm=float(c["requested_mm"][i]),
            force_n=float(c["force_n"][i]),
            current_ma=float(c["current_ma"][i]),
            fault=int(c["fault"][i]),
            device_time_ns=time.monotonic_ns(),
        )


class ReplayArm(Arm):
    """Reports the recorded arm states (``columns``: arrays ``t_ns``, ``x``, ``y``, ``z``,
    ``rx``, ``ry``, ``rz``, ``moving``, ``protective_stop``, optionally ``joints`` (n, 6));
    takes no commands (``stop`` is harmless)."""

    def __init__(
        self,
        columns: dict[str, np.ndarray] | None,
        clock: ReplayClock,
        *,
        identity: dict | None = None,
        name: str = "arm",
    ) -> None:
        super().__init__(name)
        self._cols = columns
        n = 0 if columns is None else len(columns["t_ns"])
        self._clock = clock
        self._play = _StatePlayback(clock, columns["t_ns"] if n else np.zeros(0, np.int64))
        if n:
            self._pose = np.column_stack([columns[k] for k in ("x", "y", "z", "rx", "ry", "rz")])
            joints = columns.get("joints")
            self._joints = np.zeros((n, 6)) if joints is None else np.asarray(joints, float)
        self._identity = _identity("arm", identity, "recorded arm")

    @property
    def identity(self) -> DeviceIdentity:
        """The recorded arm, marked "(replay)", backend "replay"."""
        return self._identity

    def open(self) -> None:
        """Start reporting; :class:`DeviceNotFound` when no arm states were recorded."""
        if not self._play.t_ns:
            raise DeviceNotFound("the replayed session recorded no arm states.", device=self.name)
        self._clock.start()
        self._state = DeviceState.OPEN

    def close(self) -> None:
        """Stop reporting."""
        self._state = DeviceState.CLOSED

    def move_linear(self, pose, *, speed: float = 0.1, acceleration: float = 0.5) -> None:
        """Refused: a replay takes no commands."""
        raise DeviceConfigError(
            "a replayed arm takes no commands.", device=self.name, hint=_NO_COMMANDS
        )

    def stop(self, deceleration: float = 2.0) -> None:
        """Nothing moves in a replay: does nothing."""

    def state(self) -> ArmState:
        """The state recorded at the replay's current time."""
        self._require_open()
        i = self._play.index()
        c = self._cols
        return ArmState(
            tcp_pose=self._pose[i].copy(),
            joints=self._joints[i].copy(),
            moving=bool(c["moving"][i]),
            protective_stop=bool(c["protective_stop"][i]),
            device_time_ns=time.monotonic_ns(),
        )
