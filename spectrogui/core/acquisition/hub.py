"""The acquisition hub: one reader thread per device stream, fanning samples out.

Each stream's reader thread reads its device, stamps every sample with
``time.monotonic_ns()`` at arrival and a per-stream sequence number, and hands it to

* a bounded :class:`~spectrogui.core.acquisition.ring_buffer.RingBuffer` that the display pulls from on
  its own timer (display never slows acquisition down), and
* every subscriber (recorder, live classifier), called on the reader thread with each sample.
  Subscribers must return quickly (push into their own queue); an exception in one is counted
  and reported, never allowed to stop the stream.

Per stream the hub keeps the achieved rate, samples lost (gaps in the device's own sequence
numbers), latency from the device's timestamp to arrival, and the device's state and last
error. Device errors never escape a reader thread: the stream shows the message and retries
(re-opening a device that disconnected).

Settings changes (integration time, averaging) are queued and applied by the spectrometer's
reader thread between two readings, so the caller (the GUI) never waits on the device.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from spectrogui.core.acquisition.ring_buffer import RingBuffer
from spectrogui.devices.base import (
    Arm,
    Camera,
    Device,
    DeviceDisconnected,
    DeviceError,
    DeviceIdentity,
    DeviceTimeout,
    Gripper,
    Spectrometer,
)
from spectrogui.devices.rig import Rig

log = logging.getLogger(__name__)

__all__ = [
    "SPECTRUM",
    "SCENE",
    "ENDOSCOPE",
    "GRIPPER",
    "ARM",
    "Sample",
    "StreamStats",
    "HubEvent",
    "Subscription",
    "AcquisitionHub",
]

#: Stream names, also used as keys by the recorder and the display.
SPECTRUM = "spectrometer"
SCENE = "scene"
ENDOSCOPE = "endoscope"
GRIPPER = "gripper"
ARM = "arm"


@dataclass(frozen=True, slots=True)
class Sample:
    """One sample of one stream.

    ``seq`` is the hub's gap-free counter for the stream (0, 1, 2, ...); ``t_ns`` the arrival
    time on ``time.monotonic_ns()``; ``data`` the device's reading (``SpectrumReading``,
    ``FrameReading``, ``GripperStatus`` or ``ArmState``). ``device_seq`` and
    ``device_time_ns`` are the device's own counter and timestamp where it has them.
    """

    stream: str
    seq: int
    t_ns: int
    data: Any
    device_seq: int | None = None
    device_time_ns: int | None = None

    @property
    def taken_ns(self) -> int:
        """When the device finished the reading (monotonic ns): its own time where it has
        one, never later than the arrival (a reading buffered in the device arrives late but
        shows the world as it was)."""
        if self.device_time_ns is None:
            return self.t_ns
        return min(self.t_ns, self.device_time_ns)


@dataclass(frozen=True)
class StreamStats:
    """What the status bar shows for one stream.

    ``state`` is "stopped", "starting", "running", "error" or "reconnecting".
    ``rate_hz`` is the achieved rate over the last half second or so; ``lost`` the samples
    the device produced that never reached the hub; latencies are in milliseconds.
    """

    stream: str
    device: str
    state: str
    rate_hz: float
    count: int
    lost: int
    latency_p50_ms: float
    latency_p99_ms: float
    error: str = ""
    subscriber_errors: int = 0


@dataclass(frozen=True)
class HubEvent:
    """Something the operator should hear about: ``kind`` is "info", "warning" or "error"."""

    kind: str
    stream: str
    message: str
    t_ns: int


class Subscription:
    """Handle returned by :meth:`AcquisitionHub.subscribe`; ``close()`` unsubscribes."""

    def __init__(
        self,
        hub: AcquisitionHub,
        callback: Callable[[Sample], None],
        streams: frozenset[str] | None,
    ) -> None:
        self._hub = hub
        self.callback = callback
        self.streams = streams
        self.errors = 0

    def wants(self, stream: str) -> bool:
        """True if this subscription receives samples of ``stream``."""
        return self.streams is None or stream in self.streams

    def close(self) -> None:
        """Stop receiving samples. Safe to call twice."""
        self._hub._unsubscribe(self)

    def __enter__(self) -> Subscription:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class _LatencyWindow:
    """The last ``size`` latencies in ms, for percentiles; O(1) per sample."""

    def __init__(self, size: int = 1024) -> None:
        self._values = np.full(size, np.nan)
        self._i = 0

    def add(self, ms: float) -> None:
        self._values[self._i % self._values.size] = ms
        self._i += 1

    def percentiles(self) -> tuple[float, float]:
        vals = self._values if self._i >= self._values.size else self._values[: self._i]
        if vals.size == 0:
            return float("nan"), float("nan")
        p50, p99 = np.nanpercentile(vals, [50, 99])
        return float(p50), float(p99)


class _Stream:
    """Book-keeping and the reader thread of one stream."""

    RATE_WINDOW_S = 0.5

    def __init__(
        self,
        hub: AcquisitionHub,
        name: str,
        device: Device,
        read: Callable[[], tuple[Any, int | None, int | None]],
        buffer_capacity: int,
        poll_period_s: float | None,
    ) -> None:
        self.hub = hub
        self.name = name
        self.device = device
        self.read = read
        self.buffer: RingBuffer[Sample] = RingBuffer(buffer_capacity)
        self.poll_period_s = poll_period_s
        self.state = "stopped"
        self.error = ""
        self.count = 0
        self.lost = 0
        self.rate_hz = 0.0
        self.latency = _LatencyWindow()
        self.subscriber_errors = 0
        self._last_device_seq: int | None = None
        self._window_start_ns = 0
        self._window_count = 0
        self._last_t_ns = 0
        self.thread: threading.Thread | None = None
        self.before_read: Callable[[], None] | None = None

    # -- reader thread -------------------------------------------------------------------
    def run(self, stop: threading.Event) -> None:
        self.state = "starting"
        self._window_start_ns = time.monotonic_ns()
        next_poll = time.monotonic()
        while not stop.is_set():
            try:
                if not self.device.is_open:
                    self._reopen(stop)
                    continue
                if self.before_read is not None:
                    self.before_read()
                if self.poll_period_s is not None:
                    delay = next_poll - time.monotonic()
                    if delay > 0:
                        stop.wait(delay)
                        if stop.is_set():
                            break
                    next_poll = max(next_poll + self.poll_period_s, time.monotonic())
                t_call = time.monotonic_ns()
                data, device_seq, device_time_ns = self.read()
                self._deliver(data, device_seq, device_time_ns, t_call)
                if self.state != "running":
                    self.state = "running"
                    self.error = ""
            except DeviceTimeout as err:
                self._set_error(err, "error")
            except DeviceDisconnected as err:
                self._set_error(err, "reconnecting")
                try:
                    self.device.close()
                except DeviceError:
                    pass
            except DeviceError as err:
                self._set_error(err, "error")
                stop.wait(0.2)
            except Exception as err:  # a bug in a backend must not kill the stream silently
                log.exception("stream %s: unexpected error", self.name)
                self._set_error(err, "error")
                stop.wait(0.5)
        self.state = "stopped"

    def _reopen(self, stop: threading.Event) -> None:
        self.state = "reconnecting"
        stop.wait(self.hub.reconnect_interval_s)
        if stop.is_set():
            return
        try:
            self.device.open()
            self._last_device_seq = None
            self.hub._emit("info", self.name, f"{self.device.name} reconnected.")
        except DeviceError as err:
            self._set_error(err, "reconnecting", quiet=True)

    def _set_error(self, err: Exception, state: str, quiet: bool = False) -> None:
        message = str(err)
        changed = message != self.error
        self.state = state
        self.error = message
        if changed and not quiet:
            self.hub._emit("error", self.name, message)

    def _deliver(
        self, data: Any, device_seq: int | None, device_time_ns: int | None, t_call_ns: int
    ) -> None:
        t_ns = time.monotonic_ns()
        self._last_t_ns = t_ns
        if device_seq is not None:
            last = self._last_device_seq
            if last is not None and device_seq > last + 1:
                self.lost += device_seq - last - 1
            self._last_device_seq = device_seq
        # Latency: device timestamp to arrival where the device has one, else the round trip.
        start = device_time_ns if device_time_ns is not None else t_call_ns
        self.latency.add(max(0, t_ns - start) / 1e6)
        sample = Sample(self.name, self.count, t_ns, data, device_seq, device_time_ns)
        self.count += 1
        self.buffer.append(sample)
        for sub in self.hub._subscribers:
            if sub.wants(self.name):
                try:
                    sub.callback(sample)
                except Exception:  # one bad subscriber must not stop acquisition
                    sub.errors += 1
                    self.subscriber_errors += 1
                    if sub.errors == 1:
                        log.exception("subscriber failed on stream %s", self.name)
                        self.hub._emit(
                            "warning",
                            self.name,
                            f"A consumer of {self.name} data failed; see the log.",
                        )
        self._window_count += 1
        elapsed = t_ns - self._window_start_ns
        if elapsed >= self.RATE_WINDOW_S * 1e9:
            self.rate_hz = self._window_count / (elapsed / 1e9)
            self._window_count = 0
            self._window_start_ns = t_ns

    def stats(self) -> StreamStats:
        p50, p99 = self.latency.percentiles()
        # A stream that stopped delivering shows 0, not its last rate.
        quiet_s = (time.monotonic_ns() - self._last_t_ns) / 1e9
        stalled = quiet_s > max(2.0, 3.0 / self.rate_hz if self.rate_hz > 0 else 2.0)
        rate = 0.0 if self.state != "running" or stalled else self.rate_hz
        return StreamStats(
            self.name,
            self.device.name,
            self.state,
            rate,
            self.count,
            self.lost,
            p50,
            p99,
            self.error,
            self.subscriber_errors,
        )


class AcquisitionHub:
    """Owns one reader thread per stream of a :class:`Rig`; start/stop them together.

    ``buffer_capacity`` sets how many of the newest samples each ring buffer keeps (spectra
    default 4096, frames 8, states 1024). ``poll_hz`` is the gripper and arm polling rate
    (the Robotiq faults after 1 s without a request, so keep it well above 1 Hz).
    """

    def __init__(
        self,
        rig: Rig,
        *,
        spectrum_buffer: int = 4096,
        frame_buffer: int = 8,
        state_buffer: int = 1024,
        poll_hz: float = 50.0,
        read_timeout_s: float = 1.0,
        reconnect_interval_s: float = 2.0,
    ) -> None:
        self.rig = rig
        self.read_timeout_s = read_timeout_s
        self.reconnect_interval_s = reconnect_interval_s
        self._subscribers: tuple[Subscription, ...] = ()
        self._sub_lock = threading.Lock()
        self._events: deque[HubEvent] = deque(maxlen=500)
        self._stop = threading.Event()
        self._pending_settings: dict[str, Any] | None = None
        self._settings_lock = threading.Lock()
        self._running = False
        spec = rig.spectrometer
        self._streams: dict[str, _Stream] = {}
        self._add(SPECTRUM, spec, self._read_spectrum(spec), spectrum_buffer, None)
        self._add(SCENE, rig.scene_camera, self._read_frame(rig.scene_camera), frame_buffer, None)
        self._add(
            ENDOSCOPE,
            rig.endoscope_camera,
            self._read_frame(rig.endoscope_camera),
            frame_buffer,
            None,
        )
        self._add(
            GRIPPER, rig.gripper, self._read_gripper(rig.gripper), state_buffer, 1.0 / poll_hz
        )
        self._add(ARM, rig.arm, self._read_arm(rig.arm), state_buffer, 1.0 / poll_hz)
        self._streams[SPECTRUM].before_read = self._apply_pending_settings

    # -- construction helpers --------------------------------------------------------------
    def _add(self, name, device, read, capacity, poll_period_s) -> None:
        self._streams[name] = _Stream(self, name, device, read, capacity, poll_period_s)

    def _read_spectrum(self, spec: Spectrometer):
        def read():
            r = spec.read_spectrum(self.read_timeout_s)
            return r, r.device_seq, r.device_time_ns

        return read

    def _read_frame(self, cam: Camera):
        def read():
            f = cam.read_frame(self.read_timeout_s)
            return f, f.device_seq, f.device_time_ns

        return read

    @staticmethod
    def _read_gripper(gripper: Gripper):
        def read():
            return gripper.status(), None, None

        return read

    @staticmethod
    def _read_arm(arm: Arm):
        def read():
            return arm.state(), None, None

        return read

    # -- life cycle --------------------------------------------------------------------------
    @property
    def streams(self) -> list[str]:
        """Names of the streams, in display order."""
        return list(self._streams)

    @property
    def running(self) -> bool:
        """True between :meth:`start` and :meth:`stop`."""
        return self._running

    def start(self) -> None:
        """Open the rig's devices (reporting failures as events) and start every reader."""
        if self._running:
            return
        for name, err in self.rig.open_all().items():
            self._emit("error", self._stream_of_device(name), str(err))
        self._stop.clear()
        for stream in self._streams.values():
            stream.thread = threading.Thread(
                target=stream.run, args=(self._stop,), name=f"acq-{stream.name}", daemon=False
            )
            stream.thread.start()
        self._running = True

    def stop(self, timeout_s: float = 5.0) -> None:
        """Stop every reader thread, wait for them, and close the devices."""
        if not self._running:
            return
        self._stop.set()
        deadline = time.monotonic() + timeout_s
        for stream in self._streams.values():
            if stream.thread is not None:
                stream.thread.join(max(0.0, deadline - time.monotonic()))
                if stream.thread.is_alive():
                    log.warning("reader thread %s did not stop in time", stream.name)
                stream.thread = None
        self.rig.close_all()
        self._running = False

    def __enter__(self) -> AcquisitionHub:
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    def _stream_of_device(self, device_name: str) -> str:
        for s in self._streams.values():
            if s.device.name == device_name:
                return s.name
        return device_name

    # -- data access ---------------------------------------------------------------------------
    def buffer(self, stream: str) -> RingBuffer[Sample]:
        """The display ring buffer of ``stream``."""
        return self._streams[stream].buffer

    def latest(self, stream: str) -> Sample | None:
        """The newest sample of ``stream``, or None before the first."""
        return self._streams[stream].buffer.latest()

    def stats(self) -> dict[str, StreamStats]:
        """Current statistics of every stream, keyed by stream name."""
        return {name: s.stats() for name, s in self._streams.items()}

    def identities(self) -> dict[str, DeviceIdentity | None]:
        """Identity of each stream's device, or None while it is not open."""
        out: dict[str, DeviceIdentity | None] = {}
        for name, s in self._streams.items():
            try:
                out[name] = s.device.identity if s.device.is_open else None
            except DeviceError:
                out[name] = None
        return out

    @property
    def wavelengths(self) -> np.ndarray:
        """The spectrometer's wavelength axis in nm, shape (n_pixels,)."""
        return self.rig.spectrometer.wavelengths

    def drain_events(self) -> list[HubEvent]:
        """Remove and return the events since the last call, oldest first."""
        out = []
        while self._events:
            out.append(self._events.popleft())
        return out

    def _emit(self, kind: str, stream: str, message: str) -> None:
        self._events.append(HubEvent(kind, stream, message, time.monotonic_ns()))
        (log.info if kind == "info" else log.warning)("%s: %s", stream, message)

    # -- subscribers -----------------------------------------------------------------------------
    def subscribe(
        self, callback: Callable[[Sample], None], streams: Iterable[str] | None = None
    ) -> Subscription:
        """Call ``callback(sample)`` on the reader thread for every sample of ``streams``.

        ``streams`` None means all. The callback must not block: hand the sample to a queue.
        """
        wanted = None if streams is None else frozenset(streams)
        unknown = (wanted or frozenset()) - set(self._streams)
        if unknown:
            raise ValueError(f"unknown streams {sorted(unknown)}; known: {self.streams}")
        sub = Subscription(self, callback, wanted)
        with self._sub_lock:
            self._subscribers = self._subscribers + (sub,)
        return sub

    def _unsubscribe(self, sub: Subscription) -> None:
        with self._sub_lock:
            self._subscribers = tuple(s for s in self._subscribers if s is not sub)

    # -- spectrometer settings ------------------------------------------------------------------
    def configure_spectrometer(
        self, *, integration_time_ms: float | None = None, scans_to_average: int | None = None
    ) -> None:
        """Queue new settings; the reader applies them before its next reading.

        Returns at once. The outcome arrives as a :class:`HubEvent` (an "error" event with the
        device's message if it refused). Before :meth:`start` they wait for the first reading.
        """
        with self._settings_lock:
            pending = dict(self._pending_settings or {})
            if integration_time_ms is not None:
                pending["integration_time_ms"] = float(integration_time_ms)
            if scans_to_average is not None:
                pending["scans_to_average"] = int(scans_to_average)
            self._pending_settings = pending

    def spectrometer_settings(self) -> tuple[float, int]:
        """(integration time in ms, scans to average) the spectrometer runs with now."""
        spec = self.rig.spectrometer
        return spec.integration_time_ms, spec.scans_to_average

    def requested_spectrometer_settings(self) -> tuple[float, int]:
        """(integration time in ms, scans to average) the spectrometer runs with once the
        queued change (if any) is applied: what a check made just after a change must see."""
        it, n = self.spectrometer_settings()
        with self._settings_lock:
            pending = dict(self._pending_settings or {})
        return (
            float(pending.get("integration_time_ms", it)),
            int(pending.get("scans_to_average", n)),
        )

    def _apply_pending_settings(self) -> None:
        with self._settings_lock:
            pending, self._pending_settings = self._pending_settings, None
        if not pending:
            return
        try:
            self.rig.spectrometer.configure(**pending)
        except DeviceError as err:
            self._emit("error", SPECTRUM, str(err))
        else:
            it, n = self.spectrometer_settings()
            self._emit("info", SPECTRUM, f"Integration {it:g} ms, averaging {n} scans.")
