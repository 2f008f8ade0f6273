"""StellarNet spectrometer over pyusb, without the vendor's closed binary.

See :mod:`.protocol` for the requests. The USB layer is injectable: ``usb_find`` is called
like ``usb.core.find(find_all=True, idVendor=..., idProduct=...)`` and returns objects with
pyusb's ``ctrl_transfer``/``read``/``get_active_configuration``/``set_configuration``, so
tests drive this exact driver against a fake device.
"""

from __future__ import annotations

import errno
import threading
import time
from pathlib import Path

import numpy as np

from spectrogui.devices.base import (
    DeviceConfigError,
    DeviceDisconnected,
    DeviceError,
    DeviceIdentity,
    DeviceNotFound,
    DeviceState,
    DeviceTimeout,
    Spectrometer,
    SpectrumReading,
)
from spectrogui.devices.stellarnet import protocol as P

__all__ = ["StellarNetUSB", "UDEV_HINT"]

UDEV_HINT = (
    "Install packaging/udev/99-spectrogui.rules (see README) so your user may open "
    "it, then unplug and replug the spectrometer."
)
_UNPLUGGED_HINT = "Is the USB cable plugged in and the spectrometer powered?"
_CTRL_TIMEOUT_MS = 1000


def _pyusb():
    try:
        import usb.core
        import usb.util
    except ImportError:  # pragma: no cover - pyusb is a dependency
        raise DeviceNotFound(
            "pyusb is not installed.", device="spectrometer", hint="pip install pyusb"
        ) from None
    return usb


class StellarNetUSB(Spectrometer):
    """A StellarNet spectrometer (BLUE-Wave and relatives) on USB through pyusb.

    ``serial`` picks one device by the number in its EEPROM id ("BLUE-Wave #12345" ->
    "12345"; feature codes after it are not part of it: "#21032432f2g1" -> "21032432");
    None takes the first. ``firmware_path`` is an Intel HEX file loaded into a
    device still enumerating as the bare Cypress chip 04B4:8613. ``x_timing`` (1-3) is the
    detector read-out rate code. Scan averaging happens here: ``read_spectrum`` reads
    ``scans_to_average`` scans and returns their mean. As both public drivers do, the bulk
    read waits about 3 ms after the device says "ready" (reading at once occasionally
    gives a right-shifted spectrum); a large-FIFO device (id feature ``f2``) gets its FIFO
    set up (0xB7) when opened; after the integration time changes, the next reading first
    discards one scan (what the vendor API's ``clear=True`` does): it may carry the old
    exposure. ``usb_find`` replaces
    ``usb.core.find`` (tests); ``sleep`` replaces ``time.sleep``.
    """

    def __init__(
        self,
        *,
        serial: str | None = None,
        name: str = "spectrometer",
        usb_find=None,
        firmware_path: str | Path | None = None,
        x_timing: int = 3,
        integration_time_ms: float = 10.0,
        scans_to_average: int = 1,
        renumerate_timeout_s: float = 5.0,
        sleep=time.sleep,
    ) -> None:
        super().__init__(name)
        if x_timing not in P.X_TIMING_VALUES:
            raise DeviceConfigError(f"x_timing must be 1, 2 or 3, not {x_timing!r}.", device=name)
        self._serial_wanted = str(serial) if serial not in (None, "") else None
        self._usb_find = usb_find
        self._firmware_path = Path(firmware_path) if firmware_path else None
        self._x_timing = x_timing
        self._renumerate_timeout_s = renumerate_timeout_s
        self._sleep = sleep
        self._lock = threading.RLock()
        self._dev = None
        self._info: P.EepromInfo | None = None
        self._wl: np.ndarray | None = None
        self._identity = DeviceIdentity(
            "spectrometer", "StellarNet", serial or "", "stellarnet-usb"
        )
        self._validate(integration_time_ms, scans_to_average)
        self._t_ms = int(integration_time_ms)
        self._n_avg = int(scans_to_average)
        self._seq = 0
        self._flush = False  # the next reading discards a scan taken at the old timing

    # ------------------------------------------------------------------ identity
    @property
    def identity(self) -> DeviceIdentity:
        """Model and serial from the EEPROM id string (after :meth:`open`)."""
        return self._identity

    @property
    def wavelengths(self) -> np.ndarray:
        """Pixel wavelengths (nm) from the EEPROM coefficients; (n_pixels,) float64.

        Before the first :meth:`open` (the window lays out its plot before the devices
        open), the nominal BLUE-Wave axis of 2048 pixels."""
        if self._wl is None:
            return P.nominal_wavelengths()
        return self._wl

    @property
    def integration_limits_ms(self) -> tuple[float, float]:
        """(2, 65535) ms: what the 0xB4 request can encode."""
        return float(P.INTEGRATION_MIN_MS), float(P.INTEGRATION_MAX_MS)

    @property
    def integration_time_ms(self) -> float:
        """Integration time per scan in ms (whole milliseconds)."""
        return float(self._t_ms)

    @property
    def scans_to_average(self) -> int:
        """Scans averaged by the driver into one reading."""
        return self._n_avg

    # ------------------------------------------------------------------ life cycle
    def _find(self, vid: int, pid: int) -> list:
        usb = None if self._usb_find is not None else _pyusb()
        finder = self._usb_find or usb.core.find
        try:
            found = finder(find_all=True, idVendor=vid, idProduct=pid)
            return list(found or [])
        except Exception as err:  # pyusb raises NoBackendError, USBError, ValueError
            raise self._usb_error(err, "could not list USB devices") from None

    def _usb_error(self, err: Exception, what: str) -> DeviceError:
        """Translate a pyusb exception into the DeviceError a technician can act on."""
        kind = type(err).__name__
        code = getattr(err, "errno", None) or getattr(err, "backend_error_code", None)
        if kind == "NoBackendError":
            return DeviceNotFound(
                f"{what}: no libusb backend found.",
                device=self.name,
                hint="Install libusb 1.0 (Debian/Ubuntu: apt install libusb-1.0-0).",
            )
        if kind == "USBTimeoutError" or code in (errno.ETIMEDOUT, -7):
            return DeviceTimeout(
                f"{what}: the spectrometer did not answer.",
                device=self.name,
                hint="Unplug and replug it if this persists.",
            )
        if code in (errno.EACCES, errno.EPERM, -3):
            return DeviceNotFound(f"{what}: permission denied.", device=self.name, hint=UDEV_HINT)
        if code in (errno.ENODEV, errno.EIO, errno.EPIPE, -4, -1) or kind == "USBError":
            return DeviceDisconnected(
                f"{what}: the USB device went away ({err}).", device=self.name, hint=_UNPLUGGED_HINT
            )
        return DeviceDisconnected(f"{what}: {err}", device=self.name, hint=_UNPLUGGED_HINT)

    def open(self) -> None:
        """Find the device (loading firmware if configured), read its EEPROM, set timing.

        Raises :class:`DeviceNotFound` when no StellarNet is on the bus, when only the
        unprogrammed Cypress chip is (and no firmware file is configured), on a permission
        problem (udev rules) or when libusb is missing.
        """
        with self._lock:
            if self._state is not DeviceState.CLOSED:
                return
            candidates = self._find(P.VENDOR_ID, P.PRODUCT_ID)
            if not candidates:
                bare = self._find(P.CYPRESS_VENDOR_ID, P.CYPRESS_PRODUCT_ID)
                if not bare:
                    raise DeviceNotFound(
                        "no StellarNet spectrometer (USB 0BD7:A012) found.",
                        device=self.name,
                        hint=_UNPLUGGED_HINT,
                    )
                candidates = self._load_firmware(bare)
            chosen = None
            for dev in candidates:
                try:
                    self._ensure_configuration(dev)
                    info = self._read_eeprom(dev)
                except DeviceError:
                    if len(candidates) == 1:
                        raise
                    continue
                if self._serial_wanted is None or info.serial == self._serial_wanted:
                    chosen = (dev, info)
                    break
            if chosen is None:
                raise DeviceNotFound(
                    f"no StellarNet spectrometer with serial "
                    f"{self._serial_wanted!r} found "
                    f"({len(candidates)} other(s) present).",
                    device=self.name,
                    hint="Check `serial` in the rig file.",
                )
            self._dev, self._info = chosen
            self._wl = P.wavelengths(self._info.coefficients, self._info.n_pixels)
            if not np.all(np.diff(self._wl) > 0):
                self._dev = None
                raise DeviceConfigError(
                    "the EEPROM wavelength coefficients do not give an increasing axis.",
                    device=self.name,
                    hint="The spectrometer needs recalibrating.",
                )
            self._identity = DeviceIdentity(
                "spectrometer",
                f"StellarNet {self._info.model}",
                self._info.serial or "unknown",
                "stellarnet-usb",
            )
            if self._info.large_fifo:
                for payload in P.fifo_setup_payloads():
                    self._ctrl(self._dev, P.CTRL_OUT, P.REQ_FIFO, payload, "setting up the FIFO")
            self._send_timing(self._t_ms)
            self._flush = False  # nothing was started at another timing yet
            self._state = DeviceState.OPEN

    def close(self) -> None:
        """Release the USB device. Safe to call twice."""
        with self._lock:
            dev, self._dev = self._dev, None
            self._state = DeviceState.CLOSED
        if dev is not None and self._usb_find is None:
            try:
                _pyusb().util.dispose_resources(dev)
            except Exception:  # the device may already be gone; nothing left to release
                pass

    def _ensure_configuration(self, dev) -> None:
        try:
            value = dev.get_active_configuration().bConfigurationValue
        except Exception:  # pyusb raises USBError while no configuration is set yet
            value = None
        if value != 1:
            try:
                dev.set_configuration()
            except Exception as err:
                raise self._usb_error(err, "could not configure the USB device") from None

    def _load_firmware(self, bare: list) -> list:
        """Load firmware into the bare Cypress chips and wait for them to re-enumerate."""
        if self._firmware_path is None:
            raise DeviceNotFound(
                "only an unprogrammed Cypress EZ-USB chip (04B4:8613) is on the bus: the "
                "spectrometer's firmware has not been loaded.",
                device=self.name,
                hint="Set `firmware` in the rig file to the vendor's .hex firmware file, or "
                "run the vendor software once after plugging in.",
            )
        try:
            records = P.parse_intel_hex(self._firmware_path.read_text(encoding="ascii"))
        except OSError as err:
            raise DeviceConfigError(
                f"cannot read the firmware file {self._firmware_path}: {err.strerror or err}.",
                device=self.name,
            ) from None
        except ValueError as err:
            raise DeviceConfigError(f"{self._firmware_path}: {err}.", device=self.name) from None
        for dev in bare:
            try:
                self._ensure_configuration(dev)
                dev.ctrl_transfer(P.CTRL_OUT, P.REQ_FIRMWARE, P.CPUCS, 0, b"\x01", _CTRL_TIMEOUT_MS)
                for addr, data in records:
                    dev.ctrl_transfer(P.CTRL_OUT, P.REQ_FIRMWARE, addr, 0, data, _CTRL_TIMEOUT_MS)
                dev.ctrl_transfer(P.CTRL_OUT, P.REQ_FIRMWARE, P.CPUCS, 0, b"\x00", _CTRL_TIMEOUT_MS)
            except DeviceError:
                raise
            except Exception as err:
                raise self._usb_error(err, "firmware upload failed") from None
        deadline = time.monotonic() + self._renumerate_timeout_s
        while True:
            self._sleep(0.25)
            found = self._find(P.VENDOR_ID, P.PRODUCT_ID)
            if len(found) >= len(bare):
                return found
            if time.monotonic() > deadline:
                raise DeviceNotFound(
                    "firmware loaded but the spectrometer did not "
                    f"re-enumerate as 0BD7:A012 within "
                    f"{self._renumerate_timeout_s:g} s.",
                    device=self.name,
                    hint="Check the firmware file matches this model.",
                )

    def _ctrl(self, dev, request_type, request, data_or_len, what):
        try:
            return dev.ctrl_transfer(request_type, request, 0, 0, data_or_len, _CTRL_TIMEOUT_MS)
        except Exception as err:
            raise self._usb_error(err, what) from None

    def _read_block(self, dev, address: int) -> bytes:
        self._ctrl(
            dev, P.CTRL_OUT, P.REQ_EEPROM_SELECT, P.eeprom_select_payload(address), "EEPROM read"
        )
        reply = self._ctrl(dev, P.CTRL_IN, P.REQ_EEPROM_DATA, P.EEPROM_BLOCK + 1, "EEPROM read")
        try:
            return P.parse_eeprom_block(bytes(reply))
        except ValueError as err:
            raise DeviceDisconnected(
                f"EEPROM read: {err}.", device=self.name, hint=_UNPLUGGED_HINT
            ) from None

    def _read_eeprom(self, dev) -> P.EepromInfo:
        blocks = {a: self._read_block(dev, a) for a in (P.DEVICE_ID_ADDR, *P.COEFF_ADDRS)}
        try:
            return P.parse_eeprom(blocks)
        except ValueError as err:
            raise DeviceConfigError(
                f"the EEPROM holds no wavelength calibration ({err}).",
                device=self.name,
                hint="Use the vendor's software to restore it.",
            ) from None

    def _send_timing(self, t_ms: int) -> None:
        self._ctrl(
            self._dev,
            P.CTRL_OUT,
            P.REQ_TIMING,
            P.encode_timing(t_ms, self._x_timing),
            "setting the integration time",
        )

    # ------------------------------------------------------------------ acquisition
    def _validate(self, t, n) -> None:
        lo, hi = self.integration_limits_ms
        if t is not None and not (lo <= float(t) <= hi and float(t) == int(float(t))):
            raise DeviceConfigError(
                f"integration time {t!r} ms is not a whole number of ms in {lo:g}-{hi:g} ms.",
                device=self.name,
            )
        if n is not None and (int(n) != n or int(n) < 1):
            raise DeviceConfigError(
                f"scans to average must be a whole number >= 1, not {n!r}.", device=self.name
            )

    def configure(
        self, *, integration_time_ms: float | None = None, scans_to_average: int | None = None
    ) -> None:
        """Set integration (whole ms, 2-65535) and averaging; sends 0xB4 when open."""
        self._validate(integration_time_ms, scans_to_average)
        with self._lock:
            if integration_time_ms is not None:
                t = int(float(integration_time_ms))
                if self._dev is not None:
                    self._send_timing(t)
                    self._flush = self._flush or t != self._t_ms
                self._t_ms = t
            if scans_to_average is not None:
                self._n_avg = int(scans_to_average)

    def _scan(self, deadline: float) -> np.ndarray:
        dev, n = self._dev, self._info.n_pixels
        self._ctrl(dev, P.CTRL_OUT, P.REQ_START, None, "starting a scan")
        # Sleep through most of the integration instead of flooding the bus with polls.
        self._sleep(self._t_ms * 0.0009)
        while True:
            reply = self._ctrl(dev, P.CTRL_IN, P.REQ_READY, 2, "polling the scan")
            if P.is_ready(bytes(reply)):
                self._sleep(P.READY_SETTLE_S)  # reading at once can right-shift the spectrum
                break
            if time.monotonic() > deadline:
                raise DeviceTimeout(
                    f"no spectrum within {self._t_ms} ms integration plus the timeout.",
                    device=self.name,
                    hint="Unplug and replug the spectrometer.",
                )
            self._sleep(0.002)
        try:
            data = dev.read(
                P.SPECTRUM_ENDPOINT, 2 * n, max(100, int((deadline - time.monotonic()) * 1000))
            )
        except Exception as err:
            raise self._usb_error(err, "reading the spectrum") from None
        try:
            return P.decode_spectrum(bytes(data), n)
        except ValueError as err:
            raise DeviceDisconnected(
                f"reading the spectrum: {err}.", device=self.name, hint=_UNPLUGGED_HINT
            ) from None

    def read_spectrum(self, timeout_s: float = 1.0) -> SpectrumReading:
        """Take ``scans_to_average`` scans and return their mean counts, (n_pixels,) float64.

        Raises :class:`DeviceTimeout` when a scan is not ready within ``timeout_s`` plus
        its integration time, :class:`DeviceDisconnected` when the device went away.
        """
        with self._lock:
            self._require_open()
            t_ms, n_avg = self._t_ms, self._n_avg
            total = None
            try:
                if self._flush:  # a scan in flight may carry the old exposure
                    self._scan(time.monotonic() + timeout_s + t_ms / 1000.0)
                    self._flush = False
                for _ in range(n_avg):
                    deadline = time.monotonic() + timeout_s + t_ms / 1000.0
                    counts = self._scan(deadline)
                    total = counts if total is None else total + counts
                    self._seq += 1
            except DeviceDisconnected as err:
                self.last_error = err
                self._state = DeviceState.FAULT
                raise
            return SpectrumReading(
                counts=total / n_avg,
                integration_time_ms=float(t_ms),
                scans_averaged=n_avg,
                device_seq=self._seq,
                device_time_ns=time.monotonic_ns(),
            )
