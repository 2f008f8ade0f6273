"""Simulated cameras: the scene camera over the table and the endoscope in a finger."""

from __future__ import annotations

import math
import threading
import time

import numpy as np

from spectrogui.devices.base import (
    Camera,
    DeviceConfigError,
    DeviceDisconnected,
    DeviceIdentity,
    DeviceState,
    DeviceTimeout,
    FrameReading,
)
from spectrogui.devices.sim.render import EndoscopeRenderer, NoiseBank, SceneRenderer, put_label
from spectrogui.devices.sim.world import SimWorld

__all__ = ["SimCamera"]

_ROLES = ("scene", "endoscope")


class SimCamera(Camera):
    """A simulated colour camera rendering the sim world, RGB uint8 (height, width, 3).

    ``SimCamera(world, role="scene" | "endoscope", *, fps=30.0, size=(640, 480), seed=0,
    name=None, label=True)``. ``size`` is (width, height) in pixels; ``name`` defaults to
    "scene camera" / "endoscope camera"; ``label`` draws a small frame counter.

    Pacing: frame ``k`` is due ``(k + 1) / fps`` s after :meth:`open`. :meth:`read_frame`
    sleeps until the next frame is due; a reader that is late by more than one frame gets
    the newest one and ``device_seq`` skips the frames it missed (like OpenCV's newest-frame
    reader). Frames are rendered from the world at their due time; the background, object
    sprite and textures are cached, so a frame costs about a millisecond of CPU.

    Fault injection for tests: :meth:`inject_disconnect`.
    """

    def __init__(
        self,
        world: SimWorld,
        role: str = "scene",
        *,
        fps: float = 30.0,
        size: tuple[int, int] = (640, 480),
        seed: int = 0,
        name: str | None = None,
        label: bool = True,
        buffers: int = 4,
    ) -> None:
        if role not in _ROLES:
            raise ValueError(f"role must be one of {_ROLES}, got {role!r}")
        super().__init__(name or f"{role} camera")
        self.role = role
        try:
            w, h = int(size[0]), int(size[1])
        except (TypeError, ValueError, IndexError):
            raise DeviceConfigError(
                f"frame size {size!r} is not (width, height).", device=self.name
            ) from None
        if not (16 <= w <= 4096 and 16 <= h <= 4096):
            raise DeviceConfigError(
                f"frame size {w}x{h} is outside the allowed range 16-4096 pixels per side.",
                device=self.name,
                hint="Choose a size such as 640x480.",
            )
        fps_f = float(fps)
        if not (math.isfinite(fps_f) and 0.0 < fps_f <= 240.0):
            raise DeviceConfigError(
                f"frame rate {fps!r} fps is outside 0-240 fps.",
                device=self.name,
                hint="Choose a rate such as 30 fps.",
            )
        self._world = world
        self._size = (w, h)
        self._fps = fps_f
        self._period_ns = int(round(1e9 / fps_f))
        self._label = bool(label)
        # Like V4L2's driver queue (OpenCV asks for 4 buffers): a reader that falls behind
        # gets the oldest frame still queued; frames older than that are gone.
        self._buffers = max(1, int(buffers))
        self._seed = int(seed)
        self._renderer = (
            SceneRenderer(self._size) if role == "scene" else EndoscopeRenderer(self._size)
        )
        self._noise = NoiseBank((h, w), sigma=2.0 if role == "scene" else 3.0, seed=seed)
        self._lock = threading.Lock()
        self._render_lock = threading.Lock()
        self._wake = threading.Event()
        self._t0_ns = 0
        self._next = 0
        self._unplugged = False
        model = "Scene camera (simulated)" if role == "scene" else "Endoscope camera (simulated)"
        self._identity = DeviceIdentity(
            kind="camera",
            model=model,
            serial=f"SIM-CAM-{role[:4].upper()}-{self._seed % 9999 + 1:04d}",
            backend="sim",
            firmware="sim-1",
        )

    @property
    def identity(self) -> DeviceIdentity:
        """Model "Scene camera (simulated)" or "Endoscope camera (simulated)", backend "sim"."""
        return self._identity

    @property
    def frame_size(self) -> tuple[int, int]:
        """(width, height) in pixels."""
        return self._size

    @property
    def fps(self) -> float:
        """Nominal frame rate, frames per second."""
        return self._fps

    def open(self) -> None:
        """Start streaming; the first frame is due one frame period from now."""
        with self._lock:
            if self._state is not DeviceState.CLOSED and not self._unplugged:
                return
            self._unplugged = False
            self._wake = threading.Event()
            self._state = DeviceState.OPEN
            self.last_error = None
            self._t0_ns = time.monotonic_ns()
            self._next = 0

    def close(self) -> None:
        """Stop; a read blocked in another thread raises :class:`DeviceDisconnected`."""
        with self._lock:
            self._state = DeviceState.CLOSED
            self._wake.set()

    def inject_disconnect(self) -> None:
        """Simulate pulling the cable: the next read raises :class:`DeviceDisconnected`."""
        with self._lock:
            self._unplugged = True
            self._wake.set()

    def _check_connected(self) -> None:
        if self._unplugged:
            self._unplugged = False
            self._state = DeviceState.CLOSED
            err = DeviceDisconnected(
                "camera connection lost.",
                device=self.name,
                hint="Check the USB cable, then reopen the camera.",
            )
            self.last_error = err
            raise err
        self._require_open()

    def _due(self, k: int) -> int:
        return self._t0_ns + (k + 1) * self._period_ns

    def read_frame(self, timeout_s: float = 1.0) -> FrameReading:
        """Block until the next frame is due and return it.

        A reader more than ``buffers`` frames behind loses the older ones: it gets the
        oldest frame still queued and ``device_seq`` skips.

        ``image``: uint8 (height, width, 3), RGB. Raises :class:`DeviceTimeout` after
        ``timeout_s`` without a frame, :class:`DeviceDisconnected` if closed or unplugged.
        """
        deadline = None
        while True:
            with self._lock:
                self._check_connected()
                now = time.monotonic_ns()
                if deadline is None:
                    deadline = now + int(max(0.0, timeout_s) * 1e9)
                if now >= self._due(self._next):
                    newest = (now - self._t0_ns) // self._period_ns - 1
                    k = max(self._next, int(newest) - (self._buffers - 1))
                    self._next = k + 1
                    due = self._due(k)
                    break
                if now >= deadline:
                    raise DeviceTimeout(
                        f"no frame within {timeout_s:g} s.",
                        device=self.name,
                        hint="Check the camera's cable and frame rate.",
                    )
                wait_ns = min(self._due(self._next), deadline) - now
                wake = self._wake
            wake.wait(wait_ns / 1e9)
        image = self.render(self._world.snapshot(due), frame_no=k)
        return FrameReading(image=image, device_seq=k, device_time_ns=due)

    def render(self, snapshot, frame_no: int = 0) -> np.ndarray:
        """The frame for a :class:`~.world.WorldSnapshot`: (height, width, 3) uint8 RGB."""
        with self._render_lock:
            img = self._renderer.render(snapshot)
            self._noise.apply(img, frame_no + self._seed)
            if self._label:
                put_label(img, f"{self.role} #{frame_no}")
        return img
