"""Ocean Insight (Ocean Optics) spectrometers through python-seabreeze.

An optional extra (``pip install 'spectrogui[ocean]'``); imported only when this backend
opens. Uses seabreeze's pure-Python ``pyseabreeze`` backend (pyusb underneath), so no
compiled SeaBreeze library is needed. Scans are averaged here.

After ``integration_time_micros()`` the next spectra can still carry the old exposure
(python-seabreeze issues #110, #177): the frame under way finishes at the old time, and
some devices hand out one more. Labelled with the new time they would mis-scale dark and
white references, so every spectrum that arrives before the old exposure plus one full new
exposure have elapsed since the change is discarded. (No manual gives the exact count; this
bound errs towards dropping one clean spectrum rather than keeping a stale one.)
"""

from __future__ import annotations

import importlib
import threading
import time

import numpy as np

from spectrogui.devices.base import (
    DeviceConfigError,
    DeviceDisconnected,
    DeviceIdentity,
    DeviceNotFound,
    DeviceState,
    Spectrometer,
    SpectrumReading,
)

__all__ = ["OceanSpectrometer"]


def _import_seabreeze(device: str):
    try:
        seabreeze = importlib.import_module("seabreeze")
    except ImportError as err:
        raise DeviceNotFound(
            f"python-seabreeze is not installed ({err}).",
            device=device,
            hint="pip install 'spectrogui[ocean]' (or pip install seabreeze).",
        ) from None
    try:
        seabreeze.use("pyseabreeze")
    except Exception:  # already chosen (seabreeze refuses a second use()): keep that one
        pass
    try:
        return importlib.import_module("seabreeze.spectrometers")
    except Exception as err:
        raise DeviceNotFound(
            f"python-seabreeze could not load its backend ({err}).",
            device=device,
            hint="pip install pyusb; see the udev rules in packaging/udev.",
        ) from None


class OceanSpectrometer(Spectrometer):
    """An Ocean Insight spectrometer (USB4000, Flame, HR4000, ...).

    ``serial`` picks one by serial number; None takes the first found. Dark-count and
    nonlinearity corrections of the device are off by default (raw counts, like the other
    backends): ``correct_dark_counts`` / ``correct_nonlinearity`` turn them on. Spectra
    that may still carry a previous integration time are discarded (module docstring).
    """

    def __init__(
        self,
        *,
        serial: str | None = None,
        name: str = "spectrometer",
        integration_time_ms: float = 10.0,
        scans_to_average: int = 1,
        correct_dark_counts: bool = False,
        correct_nonlinearity: bool = False,
        clock=time.monotonic,
    ) -> None:
        super().__init__(name)
        self._clock = clock  # seconds; tests pass the fake device's clock
        self._fresh_after = 0.0  # spectra returned before this time may be stale
        self._serial_wanted = str(serial) if serial not in (None, "") else None
        self._dark = bool(correct_dark_counts)
        self._nonlin = bool(correct_nonlinearity)
        self._spec = None
        self._wl: np.ndarray | None = None
        self._limits = (0.001, 65535.0)
        self._t_ms = float(integration_time_ms)
        self._n_avg = int(scans_to_average)
        self._seq = 0
        self._lock = threading.RLock()
        self._identity = DeviceIdentity("spectrometer", "Ocean Insight", serial or "", "seabreeze")

    @property
    def identity(self) -> DeviceIdentity:
        """Model and serial number as the device reports them (after :meth:`open`)."""
        return self._identity

    @property
    def wavelengths(self) -> np.ndarray:
        """Pixel wavelengths (nm) from the device's calibration, (n_pixels,) float64.

        Before the first :meth:`open`: a nominal 2048-pixel 340-1030 nm axis (FLAME-S/USB4000
        class), so a window can lay out its plot before the devices open."""
        if self._wl is None:
            return np.linspace(340.0, 1030.0, 2048)
        return self._wl

    @property
    def integration_limits_ms(self) -> tuple[float, float]:
        """The device's own integration limits in ms (seabreeze reports microseconds)."""
        return self._limits

    @property
    def integration_time_ms(self) -> float:
        """Integration time per scan in ms."""
        return self._t_ms

    @property
    def scans_to_average(self) -> int:
        """Scans averaged here into one reading."""
        return self._n_avg

    def open(self) -> None:
        """Import seabreeze, open the device, read its wavelengths and limits."""
        with self._lock:
            if self._state is not DeviceState.CLOSED:
                return
            sb = _import_seabreeze(self.name)
            try:
                if self._serial_wanted:
                    spec = sb.Spectrometer.from_serial_number(self._serial_wanted)
                else:
                    spec = sb.Spectrometer.from_first_available()
            except Exception as err:  # SeaBreezeError: none found / busy / no permission
                which = f"with serial {self._serial_wanted!r} " if self._serial_wanted else ""
                raise DeviceNotFound(
                    f"no Ocean Insight spectrometer {which}found ({err}).",
                    device=self.name,
                    hint="Is it plugged in? Without the udev rules "
                    "(packaging/udev) a normal user cannot open it.",
                ) from None
            try:
                lo_us, hi_us = spec.integration_time_micros_limits
                self._limits = (float(lo_us) / 1000.0, float(hi_us) / 1000.0)
                self._wl = np.asarray(spec.wavelengths(), dtype=np.float64)
                self._identity = DeviceIdentity(
                    "spectrometer",
                    f"Ocean Insight {spec.model}",
                    str(spec.serial_number),
                    "seabreeze",
                )
            except Exception as err:
                try:
                    spec.close()
                finally:
                    raise DeviceDisconnected(
                        f"reading the device's calibration failed ({err}).", device=self.name
                    ) from None
            self._spec = spec
            self._state = DeviceState.OPEN
            t = min(max(self._t_ms, self._limits[0]), self._limits[1])
            self._set_time(t, old_ms=t)  # what it ran at before is unknown: assume as long
            self._t_ms = t

    def close(self) -> None:
        """Close the device. Safe to call twice."""
        with self._lock:
            spec, self._spec = self._spec, None
            self._state = DeviceState.CLOSED
        if spec is not None:
            try:
                spec.close()
            except Exception:  # already unplugged: nothing left to release
                pass

    def _set_time(self, t_ms: float, *, old_ms: float) -> None:
        try:
            self._spec.integration_time_micros(int(round(t_ms * 1000)))
        except Exception as err:
            raise DeviceDisconnected(
                f"setting the integration time failed ({err}).", device=self.name
            ) from None
        # The frame under way ends within the old exposure; the first clean one a full new
        # exposure after that.
        self._fresh_after = self._clock() + (old_ms + t_ms) / 1000.0

    def configure(
        self, *, integration_time_ms: float | None = None, scans_to_average: int | None = None
    ) -> None:
        """Integration within the device's limits and averaging >= 1."""
        lo, hi = self._limits
        if integration_time_ms is not None and not lo <= float(integration_time_ms) <= hi:
            raise DeviceConfigError(
                f"integration time {integration_time_ms!r} ms is outside {lo:g}-{hi:g} ms.",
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
            if integration_time_ms is not None:
                if self._spec is not None and float(integration_time_ms) != self._t_ms:
                    self._set_time(float(integration_time_ms), old_ms=self._t_ms)
                self._t_ms = float(integration_time_ms)
            if scans_to_average is not None:
                self._n_avg = int(scans_to_average)

    def read_spectrum(self, timeout_s: float = 1.0) -> SpectrumReading:
        """Mean of ``scans_to_average`` scans, counts (n_pixels,) float64.

        seabreeze blocks for the integration time and has no timeout of its own, so
        ``timeout_s`` is not enforced. Spectra that may carry the previous integration time
        are read and dropped first. A failure raises :class:`DeviceDisconnected`.
        """
        with self._lock:
            self._require_open()
            total = None
            try:
                taken = 0
                while taken < self._n_avg:
                    scan = np.asarray(
                        self._spec.intensities(
                            correct_dark_counts=self._dark, correct_nonlinearity=self._nonlin
                        ),
                        dtype=np.float64,
                    )
                    if self._clock() < self._fresh_after - 1e-6:
                        continue  # integrated (partly) before the change: stale
                    total = scan if total is None else total + scan
                    taken += 1
                    self._seq += 1
            except Exception as err:
                self._state = DeviceState.FAULT
                raise DeviceDisconnected(
                    f"reading a spectrum failed ({err}).",
                    device=self.name,
                    hint="Is the USB cable plugged in?",
                ) from None
            return SpectrumReading(
                counts=total / self._n_avg,
                integration_time_ms=self._t_ms,
                scans_averaged=self._n_avg,
                device_seq=self._seq,
                device_time_ns=time.monotonic_ns(),
            )
