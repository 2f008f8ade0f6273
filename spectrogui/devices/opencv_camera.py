"""A camera through OpenCV: V4L2 devices by stable path, or a video file / image sequence.

Devices are opened by their stable path (``/dev/v4l/by-id/usb-...-video-index0``), resolved
to ``/dev/videoN`` at each open so a replugged camera is found again, with the V4L2 backend.
FOURCC is set first, then the size, then the rate (the order V4L2 drivers need), and what
the driver accepted is read back. A reader thread keeps only the newest frame, since OpenCV
queues several V4L2 buffers and a slow consumer would otherwise see old frames. The device
keeps :data:`V4L2_BUFFERS` buffers: with one, the driver drops every frame that arrives while
an MJPG frame is being decoded; the newest-frame reader does the discarding instead.

Files (``scene.avi``, ``frames/%04d.png``) are played at their own frame rate (or
``playback_fps``) and loop by default, which makes them stand-ins for cameras in tests
and demos.
"""

from __future__ import annotations

import logging
import os
import re
import threading
import time
from pathlib import Path

import numpy as np

from spectrogui.devices.base import (
    Camera,
    DeviceConfigError,
    DeviceDisconnected,
    DeviceError,
    DeviceIdentity,
    DeviceNotFound,
    DeviceState,
    DeviceTimeout,
    FrameReading,
)

log = logging.getLogger(__name__)

__all__ = ["OpenCVCamera"]

#: How far a driver timestamp (CAP_PROP_POS_MSEC) may be from monotonic "now" to be trusted
#: as a monotonic-clock stamp; V4L2 drivers with a realtime clock fail this and are ignored.
_DEVICE_CLOCK_TOLERANCE_NS = 1_000_000_000


def _cv2():
    try:
        import cv2
    except ImportError as err:  # pragma: no cover - opencv is a dependency
        raise DeviceNotFound(
            f"OpenCV is not installed ({err}).",
            device="camera",
            hint="pip install opencv-python-headless",
        ) from None
    return cv2


#: V4L2 buffers asked for on a device (OpenCV's V4L2 default is 4).
V4L2_BUFFERS = 4


class OpenCVCamera(Camera):
    """A colour camera read through OpenCV, delivering RGB uint8 (H, W, 3) frames.

    ``source``: a device path (stable ``/dev/v4l/by-id/...`` or ``/dev/videoN``), a camera
    index (int), a video file or an image-sequence pattern (``frames/%04d.png``).
    ``width``/``height``/``fps``/``fourcc`` are requests: :attr:`frame_size` and :attr:`fps`
    report what the driver accepted (a warning is logged, and kept in
    :attr:`settings_note`, when it differs). ``api``: "v4l2", "any" or "auto" (V4L2 for
    devices, any backend for files). Files: ``loop`` rewinds at the end (else the end is a
    :class:`DeviceDisconnected`), ``playback_fps`` overrides the file's own rate.
    """

    def __init__(
        self,
        source: str | int,
        *,
        width: int = 640,
        height: int = 480,
        fps: float = 30.0,
        fourcc: str = "MJPG",
        name: str = "camera",
        api: str = "auto",
        loop: bool = True,
        playback_fps: float | None = None,
        model: str = "",
    ) -> None:
        super().__init__(name)
        if api not in ("auto", "v4l2", "any"):
            raise DeviceConfigError(
                f'api must be "auto", "v4l2" or "any", not {api!r}.', device=name
            )
        if fourcc and len(fourcc) != 4:
            raise DeviceConfigError(
                f'fourcc must be 4 characters (e.g. "MJPG"), not {fourcc!r}.', device=name
            )
        for key, value in (("width", width), ("height", height), ("fps", fps)):
            if not (isinstance(value, (int, float)) and value > 0):
                raise DeviceConfigError(
                    f"{key} must be a positive number, not {value!r}.", device=name
                )
        if playback_fps is not None and not playback_fps > 0:
            raise DeviceConfigError(
                f"playback_fps must be positive, not {playback_fps!r}.", device=name
            )
        self.source = source
        self._req = (int(width), int(height), float(fps), fourcc)
        self._api = api
        self._loop = loop
        self._playback_fps = playback_fps
        self._model = model
        self._size = (int(width), int(height))
        self._fps = float(fps)
        #: What the driver changed of the requested settings ("" when it took them all).
        self.settings_note = ""
        self._cond = threading.Condition()
        self._latest: FrameReading | None = None
        self._returned_seq = -1
        self._error: DeviceError | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._identity = DeviceIdentity("camera", model or "camera", str(source), "opencv")

    # ------------------------------------------------------------------ properties
    @property
    def identity(self) -> DeviceIdentity:
        """Model (the by-id name for devices), the source as serial, backend "opencv"."""
        return self._identity

    @property
    def frame_size(self) -> tuple[int, int]:
        """(width, height) the driver accepted (the file's size for files)."""
        return self._size

    @property
    def fps(self) -> float:
        """Frame rate the driver accepted (the playback rate for files)."""
        return self._fps

    @property
    def is_file(self) -> bool:
        """True for a video file or image sequence, False for a camera device."""
        return not self._is_device()

    def _is_device(self) -> bool:
        return isinstance(self.source, int) or str(self.source).startswith("/dev/")

    # ------------------------------------------------------------------ open / close
    def _resolve(self):
        """What to hand VideoCapture and which backend; DeviceNotFound for a missing source."""
        cv2 = _cv2()
        if isinstance(self.source, int):
            api = cv2.CAP_ANY if self._api == "any" else cv2.CAP_V4L2
            return self.source, api
        src = str(self.source)
        if self._is_device():
            if not os.path.exists(src):
                raise DeviceNotFound(
                    f"no camera at {src}.",
                    device=self.name,
                    hint="Is it plugged in? `spectrogui probe` lists the "
                    "cameras this machine sees.",
                )
            real = os.path.realpath(src)
            api = cv2.CAP_ANY if self._api == "any" else cv2.CAP_V4L2
            m = re.fullmatch(r"/dev/video(\d+)", real)
            # By index: OpenCV's V4L2 backend opens indices reliably, names not in every build.
            return (int(m.group(1)) if m else real), api
        path = Path(src)
        probe = path
        if "%" in path.name:
            try:
                first = [path.parent / (path.name % i) for i in (0, 1)]
            except (TypeError, ValueError):
                raise DeviceConfigError(
                    f"bad image-sequence pattern {src!r} (use e.g. frames/%04d.png).",
                    device=self.name,
                ) from None
            probe = next((p for p in first if p.exists()), first[0])
        if not probe.exists():
            raise DeviceNotFound(f"no video file or image sequence at {src}.", device=self.name)
        api = cv2.CAP_V4L2 if self._api == "v4l2" else cv2.CAP_ANY
        return src, api

    def open(self) -> None:
        """Open the source, apply FOURCC, size and rate, start the reader thread."""
        if self._state is not DeviceState.CLOSED:
            return
        cv2 = _cv2()
        target, api = self._resolve()
        cap = cv2.VideoCapture(target, api)
        if not cap.isOpened():
            cap.release()
            raise DeviceNotFound(
                f"OpenCV could not open {self.source}.",
                device=self.name,
                hint="Is another program using it, or is it not a camera?",
            )
        try:
            self._apply_settings(cap, cv2)
        except Exception:
            cap.release()
            raise
        with self._cond:
            self._latest = None
            self._returned_seq = -1
            self._error = None
        self._stop = threading.Event()
        self._thread = threading.Thread(
            target=self._run, args=(cap, self._stop), name=f"opencv camera {self.name}", daemon=True
        )
        self._state = DeviceState.OPEN
        self._thread.start()

    def _apply_settings(self, cap, cv2) -> None:
        width, height, fps, fourcc = self._req
        if self._is_device():
            if fourcc:
                cap.set(cv2.CAP_PROP_FOURCC, cv2.VideoWriter_fourcc(*fourcc))
            cap.set(cv2.CAP_PROP_FRAME_WIDTH, width)
            cap.set(cv2.CAP_PROP_FRAME_HEIGHT, height)
            cap.set(cv2.CAP_PROP_FPS, fps)
            # A few buffers, not 1 (which drops frames while one decodes): the reader
            # thread keeps only the newest anyway.
            cap.set(cv2.CAP_PROP_BUFFERSIZE, V4L2_BUFFERS)
        got_w = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH) or 0) or width
        got_h = int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT) or 0) or height
        got_fps = float(cap.get(cv2.CAP_PROP_FPS) or 0.0) or fps
        if not self._is_device() and self._playback_fps:
            got_fps = fps = float(self._playback_fps)
        code = int(cap.get(cv2.CAP_PROP_FOURCC) or 0)
        got_fourcc = "".join(chr((code >> (8 * i)) & 0xFF) for i in range(4)) if code else ""
        self._size, self._fps = (got_w, got_h), got_fps
        changes = []
        if (got_w, got_h) != (width, height):
            changes.append(f"size {got_w}x{got_h} instead of {width}x{height}")
        if abs(got_fps - fps) > 0.01:
            changes.append(f"{got_fps:g} fps instead of {fps:g}")
        if self._is_device() and fourcc and got_fourcc and got_fourcc != fourcc:
            changes.append(f"format {got_fourcc!r} instead of {fourcc!r}")
        self.settings_note = "; ".join(changes)
        if changes:
            log.warning("%s (%s): got %s", self.name, self.source, self.settings_note)
        if self._is_device():
            model = (
                Path(str(self.source)).name
                if isinstance(self.source, str)
                else f"camera {self.source}"
            )
            self._identity = DeviceIdentity(
                "camera",
                self._model or model,
                str(self.source),
                "opencv-v4l2" if api_is_v4l2(cap) else "opencv",
            )
        else:
            self._identity = DeviceIdentity(
                "camera", self._model or "video file", str(self.source), "opencv-file"
            )

    def close(self) -> None:
        """Stop the reader thread (it releases the capture) and wait for it. Safe twice."""
        self._stop.set()
        with self._cond:
            self._state = DeviceState.CLOSED
            self._cond.notify_all()
        thread, self._thread = self._thread, None
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout=12.0)  # a hung V4L2 read gives up after 10 s
            if thread.is_alive():
                log.warning("%s: reader thread still blocked in the driver", self.name)

    # ------------------------------------------------------------------ reader thread
    def _run(self, cap, stop: threading.Event) -> None:
        cv2 = _cv2()
        device = self._is_device()
        period_ns = 0 if device else int(1e9 / max(self._fps, 1e-3))
        next_due = time.monotonic_ns()
        seq = 0
        rewound = False
        try:
            while not stop.is_set():
                if period_ns:
                    wait = (next_due - time.monotonic_ns()) / 1e9
                    if wait > 0 and stop.wait(wait):
                        break
                    next_due = max(next_due + period_ns, time.monotonic_ns() - period_ns)
                ok, frame = cap.read()
                arrival = time.monotonic_ns()
                if not ok or frame is None:
                    if stop.is_set():
                        break
                    if not device and self._loop and not rewound:
                        cap.set(cv2.CAP_PROP_POS_FRAMES, 0)
                        rewound = True  # a file that gives nothing after a rewind is broken
                        continue
                    what = (
                        "end of the video file"
                        if not device
                        else "the camera stopped delivering frames"
                    )
                    self._fail(
                        DeviceDisconnected(
                            f"{what} ({self.source}).",
                            device=self.name,
                            hint="" if not device else "Is the USB cable plugged in?",
                        )
                    )
                    break
                rewound = False
                stamp = arrival
                if device:
                    msec = cap.get(cv2.CAP_PROP_POS_MSEC)
                    if (
                        msec
                        and msec > 0
                        and abs(int(msec * 1e6) - arrival) < _DEVICE_CLOCK_TOLERANCE_NS
                    ):
                        stamp = int(msec * 1e6)
                image = _to_rgb(frame, cv2)
                reading = FrameReading(image=image, device_seq=seq, device_time_ns=stamp)
                seq += 1
                with self._cond:
                    self._latest = reading  # only the newest is kept
                    self._cond.notify_all()
        except Exception as err:  # a driver error must reach the reader, not kill silently
            self._fail(DeviceDisconnected(f"camera read failed: {err}", device=self.name))
        finally:
            cap.release()

    def _fail(self, err: DeviceError) -> None:
        with self._cond:
            self._error = err
            self.last_error = err
            self._cond.notify_all()

    def read_frame(self, timeout_s: float = 1.0) -> FrameReading:
        """The next frame newer than the last one returned (older ones are dropped).

        ``image``: uint8 (height, width, 3), RGB. ``device_time_ns``: the driver's buffer
        timestamp when it is on the monotonic clock, else the arrival time
        (``time.monotonic_ns()``). Raises :class:`DeviceTimeout` after ``timeout_s``,
        :class:`DeviceDisconnected` when closed, unplugged or at the end of a file.
        """
        deadline = time.monotonic() + max(0.0, timeout_s)
        with self._cond:
            while True:
                if self._state is DeviceState.CLOSED:
                    raise DeviceDisconnected(
                        "is not open.", device=self.name, hint="Open it first."
                    )
                latest = self._latest
                if latest is not None and latest.device_seq > self._returned_seq:
                    self._returned_seq = latest.device_seq
                    return latest
                if self._error is not None:
                    raise self._error
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise DeviceTimeout(
                        f"no frame within {timeout_s:g} s.",
                        device=self.name,
                        hint="Check the camera's cable and frame rate.",
                    )
                self._cond.wait(remaining)


def api_is_v4l2(cap) -> bool:
    """True when ``cap`` runs on OpenCV's V4L2 backend."""
    try:
        return cap.getBackendName().upper().startswith("V4L")
    except Exception:  # older OpenCV without getBackendName
        return False


def _to_rgb(frame: np.ndarray, cv2) -> np.ndarray:
    """OpenCV's BGR (or grey, or BGRA) frame as contiguous RGB uint8 (H, W, 3)."""
    if frame.ndim == 2:
        return cv2.cvtColor(frame, cv2.COLOR_GRAY2RGB)
    if frame.shape[2] == 4:
        return cv2.cvtColor(frame, cv2.COLOR_BGRA2RGB)
    return cv2.cvtColor(frame, cv2.COLOR_BGR2RGB)
