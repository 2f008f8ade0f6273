"""Simulated StellarNet BLUE-Wave: a free-running spectrometer looking at the sim world."""

from __future__ import annotations

import math
import threading
import time

import numpy as np

from spectrogui.devices.base import (
    DeviceConfigError,
    DeviceDisconnected,
    DeviceIdentity,
    DeviceState,
    DeviceTimeout,
    Spectrometer,
    SpectrumReading,
)
from spectrogui.devices.sim.materials import Material
from spectrogui.devices.sim.optics import DetectorModel, DetectorParams, ScanPlan, wavelength_axis
from spectrogui.devices.sim.world import SimWorld, WorldSnapshot

__all__ = ["SimSpectrometer"]

_MAX_SCANS = 1000
_MAX_RATE_HZ = 20_000.0


class SimSpectrometer(Spectrometer):
    """A simulated BLUE-Wave that free-runs on its own schedule, like the real device.

    ``SimSpectrometer(world, *, seed=0, rate_hz=100.0, name="spectrometer",
    integration_time_ms=10.0, scans_to_average=1, fifo_depth=64, params=None)``.

    Timing: scan ``k`` completes ``period`` after scan ``k - 1``, where
    ``period = max(1 / rate_hz, integration_time_ms * scans_to_average / 1000)`` s.
    :meth:`read_spectrum` returns the next scan in sequence, sleeping until it is due.
    A reader that falls behind gets the waiting scans at once (catching up), as from a
    hardware FIFO of ``fifo_depth`` readings; if it falls further behind, the oldest scans
    are overwritten and ``device_seq`` jumps by the number lost. ``device_time_ns`` is the
    scheduled completion time on ``time.monotonic_ns``'s clock. Readings are generated
    when read: one that waited in the FIFO shows the object on the table now, with the arm
    and fingers where their current motions put them at the scan's time. The default depth of 64
    readings is 32 ms of backlog at 2,000 spectra/s and 0.64 s at the default 100/s.

    Integration limits are (0.1, 65535) ms. The real device's minimum is 2 ms; the sim goes
    lower so that the acquisition pipeline can be stressed at 2,000 spectra/s.

    At the default 10 ms and 1 scan the white tile peaks near 40,000 counts (dark ~1,450),
    and tripling the integration time saturates it. Each reading costs a few tens of
    microseconds of CPU: everything depending only on settings and target is cached.

    Fault injection for tests: :meth:`inject_disconnect` (next read raises
    :class:`DeviceDisconnected`, :meth:`open` works again) and :meth:`inject_stall`
    (no scans for a while, so reads time out).
    """

    def __init__(
        self,
        world: SimWorld,
        *,
        seed: int = 0,
        rate_hz: float = 100.0,
        name: str = "spectrometer",
        integration_time_ms: float = 10.0,
        scans_to_average: int = 1,
        fifo_depth: int = 64,
        params: DetectorParams | None = None,
    ) -> None:
        super().__init__(name)
        self._world = world
        self._seed = int(seed)
        self._wavelengths = wavelength_axis()
        self._wavelengths.setflags(write=False)
        self._detector = DetectorModel(self._wavelengths, params, seed=self._seed)
        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._fifo_depth = int(fifo_depth)
        if self._fifo_depth < 1:
            raise ValueError("fifo_depth must be >= 1")
        self._int_ms = 10.0
        self._scans = 1
        self._rate_hz = 100.0
        self._validate(integration_time_ms, scans_to_average)
        self._int_ms = float(integration_time_ms)
        self._scans = int(scans_to_average)
        self._rate_hz = self._checked_rate(rate_hz)
        # schedule
        self._seq = 0  # device_seq of the next scan to deliver
        self._due_ns = 0  # completion time of that scan
        self._period_ns = self._compute_period_ns()
        # faults
        self._unplugged = False
        # caches: reflectance * lamp per target id; plan per (target, placement, settings)
        self._object_cache: dict[str, np.ndarray] = {}
        self._plan_key: tuple | None = None
        self._plan: ScanPlan | None = None
        # noise: a counter-based generator, so scan k's noise depends only on (seed, k)
        self._bitgen = np.random.Philox(key=np.array([self._seed % 2**64, 0x5BEC], np.uint64))
        self._gen = np.random.Generator(self._bitgen)
        self._bg_state = self._bitgen.state
        self._identity = DeviceIdentity(
            kind="spectrometer",
            model="StellarNet BLUE-Wave (simulated)",
            serial=f"SIM-BW-{self._seed % 9999 + 1:04d}",
            backend="sim",
            firmware="sim-1",
        )

    # ------------------------------------------------------------------ identity, life
    @property
    def identity(self) -> DeviceIdentity:
        """Model "StellarNet BLUE-Wave (simulated)", serial "SIM-BW-0001" (seed 0), "sim"."""
        return self._identity

    @property
    def world(self) -> SimWorld:
        """The world this spectrometer looks at."""
        return self._world

    @property
    def detector(self) -> DetectorModel:
        """The detector model (per-pixel constants), for inspection by tests and tools."""
        return self._detector

    def open(self) -> None:
        """Start free-running: the first scan completes one period from now."""
        with self._lock:
            if self._state is not DeviceState.CLOSED and not self._unplugged:
                return
            self._unplugged = False
            self._wake = threading.Event()
            self._state = DeviceState.OPEN
            self.last_error = None
            self._restart_schedule(time.monotonic_ns())

    def close(self) -> None:
        """Stop; a read blocked in another thread raises :class:`DeviceDisconnected`."""
        with self._lock:
            self._state = DeviceState.CLOSED
            self._wake.set()

    # ------------------------------------------------------------------ settings
    @property
    def wavelengths(self) -> np.ndarray:
        """Wavelength of each pixel, nm, shape (2048,): 338.35 + 0.34120505 p + 3.1205e-5 p^2."""
        return self._wavelengths

    @property
    def integration_limits_ms(self) -> tuple[float, float]:
        """(0.1, 65535.0) ms. The real BLUE-Wave's minimum is 2 ms; the sim goes lower so the
        pipeline can be stressed at 2,000 spectra/s."""
        return (0.1, 65535.0)

    @property
    def integration_time_ms(self) -> float:
        """Integration time per scan, ms (default 10)."""
        return self._int_ms

    @property
    def scans_to_average(self) -> int:
        """Scans averaged into one reading, 1..1000 (default 1)."""
        return self._scans

    @property
    def rate_hz(self) -> float:
        """Scan-rate ceiling, Hz (0 < rate <= 20,000); the device may be slower when
        ``integration_time_ms * scans_to_average`` is longer than ``1 / rate_hz``."""
        return self._rate_hz

    @rate_hz.setter
    def rate_hz(self, value: float) -> None:
        rate = self._checked_rate(value)
        with self._lock:
            self._rate_hz = rate
            self._restart_schedule(time.monotonic_ns())

    @property
    def period_s(self) -> float:
        """Time between readings, s: ``max(1 / rate_hz, integration * scans / 1000)``."""
        return self._period_ns / 1e9

    def configure(
        self, *, integration_time_ms: float | None = None, scans_to_average: int | None = None
    ) -> None:
        """Change integration time (ms) and/or scans to average; the next scan uses them.

        Like the vendor's ``clear`` flag, readings still waiting in the FIFO are discarded
        and the next reading is due one new period from now; ``device_seq`` continues
        without a gap. Raises :class:`DeviceConfigError` naming the allowed range.
        """
        t = self._int_ms if integration_time_ms is None else integration_time_ms
        n = self._scans if scans_to_average is None else scans_to_average
        self._validate(t, n)
        with self._lock:
            self._int_ms = float(t)
            self._scans = int(n)
            self._restart_schedule(time.monotonic_ns())

    def _validate(self, t, n) -> None:
        lo, hi = self.integration_limits_ms
        try:
            t_ok = (
                isinstance(t, (int, float, np.number))
                and not isinstance(t, bool)
                and math.isfinite(float(t))
                and lo <= float(t) <= hi
            )
        except (TypeError, ValueError):
            t_ok = False
        if not t_ok:
            raise DeviceConfigError(
                f"integration time {t!r} ms is outside the allowed range {lo:g}-{hi:g} ms.",
                device=self.name,
                hint=f"Choose a value from {lo:g} to {hi:g} ms.",
            )
        if (
            isinstance(n, bool)
            or not isinstance(n, (int, np.integer))
            or not 1 <= int(n) <= _MAX_SCANS
        ):
            raise DeviceConfigError(
                f"scans to average {n!r} is outside the allowed range 1-{_MAX_SCANS}.",
                device=self.name,
                hint=f"Choose a whole number from 1 to {_MAX_SCANS}.",
            )

    def _checked_rate(self, value) -> float:
        try:
            rate = float(value)
        except (TypeError, ValueError):
            rate = math.nan
        if not (math.isfinite(rate) and 0.0 < rate <= _MAX_RATE_HZ):
            raise DeviceConfigError(
                f"scan rate {value!r} Hz is outside the allowed range 0-{_MAX_RATE_HZ:g} Hz.",
                device=self.name,
                hint=f"Choose a rate above 0 and up to {_MAX_RATE_HZ:g} Hz.",
            )
        return rate

    def _compute_period_ns(self) -> int:
        period_s = max(1.0 / self._rate_hz, self._int_ms * self._scans / 1000.0)
        return max(1, int(round(period_s * 1e9)))

    def _restart_schedule(self, now_ns: int) -> None:
        """(lock held) Next scan starts now with the current settings."""
        self._period_ns = self._compute_period_ns()
        self._due_ns = now_ns + self._period_ns
        self._wake.set()  # wake a sleeping reader so it re-reads the schedule
        self._wake = threading.Event()

    # ------------------------------------------------------------------ faults
    def inject_disconnect(self) -> None:
        """Simulate pulling the USB cable: the next (or a blocked) read raises
        :class:`DeviceDisconnected` and the device is closed; :meth:`open` reconnects."""
        with self._lock:
            self._unplugged = True
            self._wake.set()

    def inject_stall(self, seconds: float) -> None:
        """Simulate a hung device: no scan completes for ``seconds`` (reads time out)."""
        with self._lock:
            stall_ns = int(seconds * 1e9)
            self._due_ns = max(self._due_ns, time.monotonic_ns() + stall_ns) + self._period_ns
            self._wake.set()
            self._wake = threading.Event()

    # ------------------------------------------------------------------ reading
    def read_spectrum(self, timeout_s: float = 1.0) -> SpectrumReading:
        """Block until the next scan is due and return it (see the class docstring).

        ``counts``: float64 (2048,), raw counts averaged over ``scans_to_average`` scans.
        Raises :class:`DeviceTimeout` if no scan is due within ``timeout_s`` plus the
        integration time, :class:`DeviceDisconnected` if closed or unplugged.
        """
        deadline_ns = None
        while True:
            with self._lock:
                self._check_connected()
                now = time.monotonic_ns()
                if deadline_ns is None:
                    limit_s = max(0.0, timeout_s) + self._int_ms * self._scans / 1000.0
                    deadline_ns = now + int(limit_s * 1e9)
                if now >= self._due_ns:
                    waiting = (now - self._due_ns) // self._period_ns + 1  # done, unread
                    if waiting > self._fifo_depth:
                        lost = waiting - self._fifo_depth
                        self._seq += lost
                        self._due_ns += lost * self._period_ns
                    return self._produce_locked()
                if now >= deadline_ns:
                    raise DeviceTimeout(
                        f"no spectrum within {timeout_s:g} s.",
                        device=self.name,
                        hint="Check the integration time and that the device is running.",
                    )
                wait_ns = min(self._due_ns, deadline_ns) - now
                wake = self._wake
            # sleep (releases the GIL); close/configure/unplug wake us early to re-check
            wake.wait(wait_ns / 1e9)

    def _check_connected(self) -> None:
        """(lock held) Raise if closed or unplugged."""
        if self._unplugged:
            self._unplugged = False
            self._state = DeviceState.CLOSED
            err = DeviceDisconnected(
                "USB connection lost.",
                device=self.name,
                hint="Check the USB cable, then reopen the spectrometer.",
            )
            self.last_error = err
            raise err
        self._require_open()

    def _produce_locked(self) -> SpectrumReading:
        """(lock held) Generate scan ``self._seq`` due at ``self._due_ns`` and advance."""
        seq, due = self._seq, self._due_ns
        self._seq += 1
        self._due_ns += self._period_ns
        # the world as it was in the middle of the (last) integration
        snap = self._world.snapshot(due - int(self._int_ms * self._scans * 5e5))
        plan = self._plan_for(snap)
        normal = self._normal(seq)
        coupling = snap.coupling * snap.placement.gain
        counts = plan.render(coupling, snap.ambient, normal)
        return SpectrumReading(
            counts=counts,
            integration_time_ms=self._int_ms,
            scans_averaged=self._scans,
            device_seq=seq,
            device_time_ns=due,
        )

    def _normal(self, seq: int) -> np.ndarray:
        """Standard-normal (2048,) vector that depends only on (seed, seq)."""
        state = self._bg_state
        state["state"]["counter"][:] = (0, seq, 0, 0)
        state["buffer_pos"] = 4
        state["has_uint32"] = 0
        self._bitgen.state = state
        return self._gen.standard_normal(self._wavelengths.shape[0])

    def _plan_for(self, snap: WorldSnapshot) -> ScanPlan:
        target = snap.target
        tid = None if target is None else target.id
        key = (tid, snap.placement.index, self._int_ms, self._scans)
        if key != self._plan_key or self._plan is None:
            obj = None
            if target is not None:
                per_ms = self._object_cache.get(tid)
                if per_ms is None:
                    per_ms = self._detector.object_per_ms(target.reflectance(self._wavelengths))
                    per_ms.setflags(write=False)
                    self._object_cache[tid] = per_ms
                obj = per_ms
                tilt = snap.placement.tilt
                if isinstance(target, Material) and tilt:
                    obj = obj * (1.0 + tilt * (self._wavelengths - 750.0) / 400.0)
            self._plan = self._detector.plan(obj, self._int_ms, self._scans)
            self._plan_key = key
        return self._plan

    def expected_counts(
        self, *, coupling: float | None = None, ambient: float | None = None
    ) -> np.ndarray:
        """Noise-free counts (2048,) the device would read now with the current settings
        (the world's coupling and ambient unless given). For tests and calibration checks."""
        with self._lock:
            snap = self._world.snapshot()
            plan = self._plan_for(snap)
            c = snap.coupling * snap.placement.gain if coupling is None else coupling
            a = snap.ambient if ambient is None else ambient
            mean = plan.mean(c, a)
        return np.clip(mean * self._detector.edge_gain, 0.0, self.max_counts)
