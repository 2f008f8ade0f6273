"""StellarNet spectrometer through the vendor's ``stellarnet_driver3`` module.

That module is a closed binary per OS and Python version, handed out by StellarNet (not on
the package index); it is imported only when this backend opens. Calls used, as seen in
public code: ``array_get_spec(0) -> (spectrometer, wav)``, ``setParam(spec, int_time_ms,
scans_to_avg, smooth, xtiming, clear)`` (older: ``spec['device'].set_config(int_time=,
scans_to_avg=, x_smooth=, x_timing=)``), ``array_spectrum(spec, wav) -> N x 2`` (wavelength,
counts) and ``getDeviceId(spec)``. The vendor library averages scans itself.
"""

from __future__ import annotations

import importlib
import threading
import time

import numpy as np

from spectrogui.devices.base import (
    DeviceConfigError,
    DeviceDisconnected,
    DeviceError,
    DeviceIdentity,
    DeviceNotFound,
    DeviceState,
    Spectrometer,
    SpectrumReading,
)
from spectrogui.devices.stellarnet.protocol import (
    INTEGRATION_MAX_MS,
    INTEGRATION_MIN_MS,
    X_TIMING_VALUES,
    nominal_wavelengths,
)

__all__ = ["StellarNetVendor", "VENDOR_MODULE"]

VENDOR_MODULE = "stellarnet_driver3"


class StellarNetVendor(Spectrometer):
    """A StellarNet spectrometer driven by the vendor's ``stellarnet_driver3``.

    ``index`` is the device number passed to ``array_get_spec`` (0 = first). ``smooth``
    is the vendor boxcar code (0 = off). Raises :class:`DeviceNotFound` on :meth:`open`
    when the module is not importable, with a hint where to get it.
    """

    def __init__(
        self,
        *,
        index: int = 0,
        name: str = "spectrometer",
        x_timing: int = 3,
        smooth: int = 0,
        integration_time_ms: float = 10.0,
        scans_to_average: int = 1,
        module: str = VENDOR_MODULE,
    ) -> None:
        super().__init__(name)
        if x_timing not in X_TIMING_VALUES:
            raise DeviceConfigError(f"x_timing must be 1, 2 or 3, not {x_timing!r}.", device=name)
        self._index = int(index)
        self._x_timing = x_timing
        self._smooth = int(smooth)
        self._module_name = module
        self._sn = None
        self._spec = None
        self._wav = None
        self._wl: np.ndarray | None = None
        self._t_ms = int(integration_time_ms)
        self._n_avg = int(scans_to_average)
        self._seq = 0
        self._lock = threading.RLock()
        self._identity = DeviceIdentity("spectrometer", "StellarNet", "", "stellarnet-vendor")

    @property
    def identity(self) -> DeviceIdentity:
        """Model and the device id the vendor library reports (after :meth:`open`)."""
        return self._identity

    @property
    def wavelengths(self) -> np.ndarray:
        """Pixel wavelengths (nm) as the vendor library computes them, (n_pixels,);
        the nominal BLUE-Wave axis before the first :meth:`open`."""
        if self._wl is None:
            return nominal_wavelengths()
        return self._wl

    @property
    def integration_limits_ms(self) -> tuple[float, float]:
        """(2, 65535) ms."""
        return float(INTEGRATION_MIN_MS), float(INTEGRATION_MAX_MS)

    @property
    def integration_time_ms(self) -> float:
        """Integration time per scan in ms."""
        return float(self._t_ms)

    @property
    def scans_to_average(self) -> int:
        """Scans the vendor library averages into one reading."""
        return self._n_avg

    def open(self) -> None:
        """Import the vendor module, find the device and apply the settings."""
        with self._lock:
            if self._state is not DeviceState.CLOSED:
                return
            try:
                sn = importlib.import_module(self._module_name)
            except ImportError as err:
                raise DeviceNotFound(
                    f"the StellarNet vendor library ({self._module_name}) is not installed "
                    f"({err}).",
                    device=self.name,
                    hint="Copy the stellarnet_driver3 module for your Python version from "
                    "StellarNet's SDK into the environment, or use backend = "
                    '"stellarnet-usb" (no vendor library needed).',
                ) from None
            try:
                spec, wav = sn.array_get_spec(self._index)
            except Exception as err:  # the vendor library raises bare exceptions
                raise DeviceNotFound(
                    f"no StellarNet spectrometer #{self._index} found ({err}).",
                    device=self.name,
                    hint="Is the USB cable plugged in?",
                ) from None
            self._sn, self._spec, self._wav = sn, spec, wav
            wl = np.asarray(wav, dtype=np.float64).reshape(-1)
            self._wl = wl
            serial = ""
            try:
                serial = str(sn.getDeviceId(spec)) if hasattr(sn, "getDeviceId") else ""
            except Exception:  # an id is nice to have; the device works without it
                serial = ""
            self._identity = DeviceIdentity(
                "spectrometer", "StellarNet", serial or "unknown", "stellarnet-vendor"
            )
            self._state = DeviceState.OPEN
            try:
                self._apply(self._t_ms, self._n_avg)
            except DeviceError:
                self.close()
                raise

    def close(self) -> None:
        """Forget the device (the vendor library has no close call). Safe twice."""
        with self._lock:
            self._sn = self._spec = self._wav = None
            self._state = DeviceState.CLOSED

    def _apply(self, t_ms: int, n_avg: int) -> None:
        sn, spec = self._sn, self._spec
        try:
            if hasattr(sn, "setParam"):
                sn.setParam(spec, t_ms, n_avg, self._smooth, self._x_timing, True)
            else:
                spec["device"].set_config(
                    int_time=t_ms,
                    scans_to_avg=n_avg,
                    x_smooth=self._smooth,
                    x_timing=self._x_timing,
                )
        except Exception as err:
            raise DeviceDisconnected(
                f"setting the integration time failed ({err}).",
                device=self.name,
                hint="Is it still plugged in?",
            ) from None

    def configure(
        self, *, integration_time_ms: float | None = None, scans_to_average: int | None = None
    ) -> None:
        """Whole ms in 2-65535 and averaging >= 1; applied at once when open."""
        lo, hi = self.integration_limits_ms
        if integration_time_ms is not None and not (
            lo <= float(integration_time_ms) <= hi
            and float(integration_time_ms) == int(float(integration_time_ms))
        ):
            raise DeviceConfigError(
                f"integration time {integration_time_ms!r} ms is not a "
                f"whole number of ms in {lo:g}-{hi:g} ms.",
                device=self.name,
            )
        if scans_to_average is not None and (
            int(scans_to_average) != scans_to_average or int(scans_to_average) < 1
        ):
            raise DeviceConfigError(
                f"scans to average must be a whole number >= 1, not {scans_to_average!r}.",
                device=self.name,
            )
        with self._lock:
            t = self._t_ms if integration_time_ms is None else int(float(integration_time_ms))
            n = self._n_avg if scans_to_average is None else int(scans_to_average)
            if self._spec is not None:
                self._apply(t, n)
            self._t_ms, self._n_avg = t, n

    def read_spectrum(self, timeout_s: float = 1.0) -> SpectrumReading:
        """One (averaged) spectrum from ``array_spectrum``: counts (n_pixels,) float64.

        The vendor call blocks for the integration time(s) and cannot be interrupted, so
        ``timeout_s`` is not enforced here. A failure raises :class:`DeviceDisconnected`.
        """
        with self._lock:
            self._require_open()
            try:
                data = np.asarray(self._sn.array_spectrum(self._spec, self._wav), dtype=np.float64)
            except Exception as err:
                self._state = DeviceState.FAULT
                raise DeviceDisconnected(
                    f"reading a spectrum failed ({err}).",
                    device=self.name,
                    hint="Is the USB cable plugged in?",
                ) from None
            counts = data[:, 1] if data.ndim == 2 else data
            if counts.shape[0] != self._wl.shape[0]:
                raise DeviceDisconnected(
                    f"got {counts.shape[0]} pixels, expected {self._wl.shape[0]}.", device=self.name
                )
            self._seq += 1
            return SpectrumReading(
                counts=counts.copy(),
                integration_time_ms=float(self._t_ms),
                scans_averaged=self._n_avg,
                device_seq=self._seq,
                device_time_ns=time.monotonic_ns(),
            )
