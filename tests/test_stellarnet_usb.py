"""The pyusb StellarNet driver against a fake USB device that answers like the hardware.

The fake implements the vendor requests of reference/hardware.md byte for byte: EEPROM
select (0xB6) + read (0xB5, echo byte first), timing (0xB4), start (0xB2), ready (0xB3),
FIFO flags (0xB7) and 2048 little-endian uint16 from bulk endpoint 0x88; the bare Cypress
chip takes firmware through 0xA0 and re-enumerates. As the public drivers describe the
hardware, a scan read the moment "ready" is answered comes out right-shifted, and the scan
started right after a timing change still carries the old exposure. Everything above it is
the real driver.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
import usb.core

from spectrogui.devices.base import (
    DeviceConfigError,
    DeviceDisconnected,
    DeviceNotFound,
    DeviceTimeout,
)
from spectrogui.devices.stellarnet import protocol as P
from spectrogui.devices.stellarnet.usb import StellarNetUSB

# The BLUE-Wave fit of hardware.md: lambda(p) = 338.35 + 0.34120505 p + 3.1205e-5 p^2.
A0, A1, A2 = 338.35, 0.34120505, 3.1205e-5
C1, C2, C3, C4 = 2 * A1, 4 * A2, A0, 0.0


def _block(text: str, last: bytes = b" ") -> bytes:
    raw = text.encode("ascii").ljust(31, b" ")[:31] + last
    assert len(raw) == 32
    return raw


def bluewave_eeprom(serial="19041201", model="BLUE-Wave ") -> dict[int, bytes]:
    """EEPROM blocks of a calibrated BLUE-Wave CCD (detector type 1 = 2048 pixels)."""
    blocks = {a: b"\xff" * 32 for a in range(0, 0x100, 0x20)}
    blocks[0x20] = _block(f"{model}#{serial}")
    blocks[0x80] = _block(f"{C1:.9e}", b"1")
    blocks[0xA0] = _block(f"{C2:.9e}")
    blocks[0xC0] = _block(f"{C3:.9e}")
    blocks[0xE0] = _block(f"{C4:.9e}")
    return blocks


class FakeClock:
    """A clock the driver's sleep advances: tests take no real time."""

    def __init__(self) -> None:
        self.t = 1000.0
        self.sleeps: list[float] = []

    def __call__(self) -> float:
        return self.t

    def sleep(self, s: float) -> None:
        self.sleeps.append(s)
        self.t += s


CLOCK = FakeClock()


class FakeStellarNet:
    """A re-enumerated StellarNet (0BD7:A012) answering vendor requests like the device."""

    idVendor, idProduct = P.VENDOR_ID, P.PRODUCT_ID

    def __init__(
        self,
        serial="19041201",
        polls_until_ready=2,
        scan=None,
        model="BLUE-Wave ",
        clock=CLOCK,
        counts_per_ms=None,
    ):
        self.eeprom = bluewave_eeprom(serial, model)
        self.clock = clock
        self.ready_at = None  # when "ready" was first answered for the scan under way
        self.shifted_reads = 0
        self.fifo_requests: list[bytes] = []
        self.exposure_ms = None  # the detector's timing now
        self.pending_ms = None  # a new timing, applied after the scan under way
        self.scan_exposure = None
        self.read_exposures: list[int] = []
        self.counts_per_ms = counts_per_ms
        self.selected = None
        self.timing_requests: list[bytes] = []
        self.scans_started = 0
        self.scans_read = 0
        self.polls = 0
        self.polls_until_ready = polls_until_ready
        self.configured = None
        self.stalled = False  # stops saying "ready"
        self.unplugged = False
        self.deny = False
        self.scan = scan or (lambda k: np.arange(2048) % 1000 + 10 * k)
        self.log: list[tuple[int, int]] = []

    def _check(self):
        if self.unplugged:
            raise usb.core.USBError("No such device (it may have been disconnected)", -4, 19)

    def get_active_configuration(self):
        self._check()
        if self.configured is None:
            raise usb.core.USBError("Configuration not set", None, None)
        return type("Cfg", (), {"bConfigurationValue": self.configured})()

    def set_configuration(self, value=None):
        self._check()
        if self.deny:
            raise usb.core.USBError("Access denied (insufficient permissions)", -3, 13)
        self.configured = 1

    def ctrl_transfer(
        self, bmRequestType, bRequest, wValue=0, wIndex=0, data_or_wLength=None, timeout=None
    ):
        self._check()
        self.log.append((bmRequestType, bRequest))
        if bmRequestType == P.CTRL_OUT:
            data = bytes(data_or_wLength or b"")
            if bRequest == P.REQ_EEPROM_SELECT:
                assert len(data) == 3 and data[0] == 0 and data[2] == 0
                self.selected = data[1]
            elif bRequest == P.REQ_TIMING:
                assert len(data) == 4
                self.timing_requests.append(data)
                t_ms = P.decode_timing(data)[0]
                if self.exposure_ms is None:
                    self.exposure_ms = t_ms  # nothing integrates before the first timing
                else:
                    self.pending_ms = t_ms
            elif bRequest == P.REQ_FIFO:
                assert len(data) == 4
                self.fifo_requests.append(data)
            elif bRequest == P.REQ_START:
                self.scans_started += 1
                self.polls = 0
                self.ready_at = None
                # The frame latched now integrated (partly) at the old timing.
                self.scan_exposure = self.exposure_ms
                if self.pending_ms is not None:
                    self.exposure_ms, self.pending_ms = self.pending_ms, None
            else:
                raise usb.core.USBError("Pipe error", -9, 32)
            return len(data)
        assert bmRequestType == P.CTRL_IN
        if bRequest == P.REQ_EEPROM_DATA:
            return bytes([P.REQ_EEPROM_DATA]) + self.eeprom[self.selected][: data_or_wLength - 1]
        if bRequest == P.REQ_READY:
            self.polls += 1
            ready = not self.stalled and self.polls >= self.polls_until_ready
            if ready and self.ready_at is None:
                self.ready_at = self.clock()
            return bytes([P.REQ_READY, 1 if ready else 0])
        raise usb.core.USBError("Pipe error", -9, 32)

    def read(self, endpoint, size, timeout=None):
        self._check()
        assert endpoint == P.SPECTRUM_ENDPOINT and size == 4096
        if self.counts_per_ms is not None:
            counts = np.full(2048, self.counts_per_ms * (self.scan_exposure or 0))
        else:
            counts = np.asarray(self.scan(self.scans_read))
        if self.ready_at is None or self.clock() - self.ready_at < 0.0025:
            counts = np.r_[0, counts[:-1]]  # read too soon after "ready": right-shifted
            self.shifted_reads += 1
        self.read_exposures.append(self.scan_exposure)
        self.scans_read += 1
        return P.encode_spectrum(counts)


class FakeCypress:
    """The bare EZ-USB chip: takes firmware through 0xA0, then re-enumerates."""

    idVendor, idProduct = P.CYPRESS_VENDOR_ID, P.CYPRESS_PRODUCT_ID

    def __init__(self, bus):
        self.bus = bus
        self.writes: list[tuple[int, bytes]] = []

    def get_active_configuration(self):
        return type("Cfg", (), {"bConfigurationValue": 1})()

    def set_configuration(self, value=None):
        pass

    def ctrl_transfer(
        self, bmRequestType, bRequest, wValue=0, wIndex=0, data_or_wLength=None, timeout=None
    ):
        assert (bmRequestType, bRequest) == (P.CTRL_OUT, P.REQ_FIRMWARE)
        self.writes.append((wValue, bytes(data_or_wLength)))
        if wValue == P.CPUCS and bytes(data_or_wLength) == b"\x00":
            self.bus.renumerate(self)
        return len(data_or_wLength)


class FakeBus:
    """``usb.core.find(find_all=True, idVendor=, idProduct=)`` over a list of devices."""

    def __init__(self, *devices, error=None):
        self.devices = list(devices)
        self.error = error

    def find(self, *, find_all=True, idVendor=None, idProduct=None):
        if self.error is not None:
            raise self.error
        return iter(
            [d for d in self.devices if d.idVendor == idVendor and d.idProduct == idProduct]
        )

    def renumerate(self, chip):
        self.devices.remove(chip)
        self.devices.append(FakeStellarNet(serial="77"))


def no_sleep(s):
    CLOCK.sleep(s)


@pytest.fixture
def fake():
    return FakeStellarNet()


def open_driver(*devices, **kw):
    bus = FakeBus(*devices)
    spec = StellarNetUSB(usb_find=bus.find, sleep=no_sleep, **kw)
    spec.open()
    return spec


def test_identity_serial_and_wavelengths_from_the_eeprom(fake):
    spec = open_driver(fake)
    try:
        ident = spec.identity
        assert ident.serial == "19041201"
        assert ident.model == "StellarNet BLUE-Wave"
        assert ident.backend == "stellarnet-usb"
        p = np.arange(2048)
        np.testing.assert_allclose(spec.wavelengths, A0 + A1 * p + A2 * p**2, atol=1e-6)
        assert spec.wavelengths[0] == pytest.approx(338.35)
        assert 1167 < spec.wavelengths[-1] < 1168.5
        assert spec.n_pixels == 2048
        assert spec.integration_limits_ms == (2.0, 65535.0)
        assert fake.configured == 1
    finally:
        spec.close()


def test_open_sends_the_timing_request_and_configure_encodes_it(fake):
    spec = open_driver(fake, x_timing=3, integration_time_ms=10)
    try:
        assert fake.timing_requests[-1] == bytes([0, 10, 1 << 4, 0x1F])
        spec.configure(integration_time_ms=300)
        # 300 ms = 0x012C big-endian, x_timing 3 -> bit 4, then 0x1F.
        assert fake.timing_requests[-1] == bytes([0x01, 0x2C, 0x10, 0x1F])
        assert P.decode_timing(fake.timing_requests[-1]) == (300, 3)
        assert spec.integration_time_ms == 300.0
        for bad in (1, 0.5, 65536, 12.5):
            with pytest.raises(DeviceConfigError, match="integration time"):
                spec.configure(integration_time_ms=bad)
        assert fake.timing_requests[-1] == bytes([0x01, 0x2C, 0x10, 0x1F])  # nothing sent
    finally:
        spec.close()


def test_read_returns_the_counts_the_device_sent(fake):
    spec = open_driver(fake, integration_time_ms=2)
    try:
        first = spec.read_spectrum(timeout_s=1.0)
        np.testing.assert_array_equal(first.counts, np.arange(2048) % 1000)
        assert first.counts.dtype == np.float64
        assert first.scans_averaged == 1 and first.integration_time_ms == 2.0
        second = spec.read_spectrum()
        np.testing.assert_array_equal(second.counts, np.arange(2048) % 1000 + 10)
        assert second.device_seq == first.device_seq + 1
        assert second.device_time_ns >= first.device_time_ns
        # Each scan was started (0xB2) and polled (0xB3) before the bulk read.
        assert fake.scans_started == 2 and fake.scans_read == 2
    finally:
        spec.close()


def test_scan_averaging_is_done_in_the_driver(fake):
    spec = open_driver(fake, integration_time_ms=2)
    try:
        spec.configure(scans_to_average=4)
        reading = spec.read_spectrum()
        # Scans k = 0..3 carry +10 k: the mean adds 15.
        np.testing.assert_allclose(reading.counts, np.arange(2048) % 1000 + 15.0)
        assert reading.scans_averaged == 4
        assert fake.scans_read == 4
        with pytest.raises(DeviceConfigError, match="scans to average"):
            spec.configure(scans_to_average=0)
    finally:
        spec.close()


def test_a_device_that_stops_answering_times_out(fake):
    spec = open_driver(fake, integration_time_ms=2)
    try:
        fake.stalled = True
        t0 = time.monotonic()
        with pytest.raises(DeviceTimeout, match="no spectrum"):
            spec.read_spectrum(timeout_s=0.2)
        assert time.monotonic() - t0 < 5.0
    finally:
        spec.close()


def test_unplugged_during_use_is_a_disconnect_with_a_clear_message(fake):
    spec = open_driver(fake, integration_time_ms=2)
    try:
        spec.read_spectrum()
        fake.unplugged = True
        with pytest.raises(DeviceDisconnected) as info:
            spec.read_spectrum()
        assert "went away" in str(info.value) and "plugged in" in str(info.value)
        assert str(info.value).startswith("spectrometer:")
    finally:
        spec.close()
    spec.close()  # twice is fine


def test_nothing_on_the_bus_or_no_libusb_is_device_not_found():
    spec = StellarNetUSB(usb_find=FakeBus().find)
    with pytest.raises(DeviceNotFound, match="0BD7:A012"):
        spec.open()
    spec = StellarNetUSB(usb_find=FakeBus(error=usb.core.NoBackendError("No backend")).find)
    with pytest.raises(DeviceNotFound, match="libusb"):
        spec.open()
    assert not spec.is_open


def test_permission_denied_points_at_the_udev_rules(fake):
    fake.deny = True
    spec = StellarNetUSB(usb_find=FakeBus(fake).find)
    with pytest.raises(DeviceNotFound) as info:
        spec.open()
    assert "permission denied" in str(info.value)
    assert "99-spectrogui.rules" in str(info.value)


def test_only_the_unprogrammed_cypress_chip_says_the_firmware_is_missing():
    bus = FakeBus()
    bus.devices.append(FakeCypress(bus))
    spec = StellarNetUSB(usb_find=bus.find)
    with pytest.raises(DeviceNotFound) as info:
        spec.open()
    message = str(info.value)
    assert "04B4:8613" in message and "firmware" in message


def _hex_record(addr: int, data: bytes, rtype: int = 0) -> str:
    raw = bytes([len(data), addr >> 8, addr & 0xFF, rtype]) + data
    return ":" + (raw + bytes([(-sum(raw)) & 0xFF])).hex().upper()


def test_firmware_is_loaded_when_a_file_is_configured(tmp_path):
    fw = tmp_path / "stellarnet.hex"
    fw.write_text(
        "\n".join(
            [
                _hex_record(0x0000, b"\x02\x00\x06"),
                _hex_record(0x0010, bytes(range(16))),
                _hex_record(0, b"", 1),
            ]
        )
        + "\n"
    )
    bus = FakeBus()
    chip = FakeCypress(bus)
    bus.devices.append(chip)
    spec = StellarNetUSB(usb_find=bus.find, firmware_path=fw, sleep=no_sleep)
    spec.open()
    try:
        assert chip.writes[0] == (P.CPUCS, b"\x01")  # CPU held in reset first
        assert chip.writes[1:3] == [(0x0000, b"\x02\x00\x06"), (0x0010, bytes(range(16)))]
        assert chip.writes[-1] == (P.CPUCS, b"\x00")  # and released last
        assert spec.identity.serial == "77"
    finally:
        spec.close()


def test_a_corrupt_firmware_file_names_the_line(tmp_path):
    fw = tmp_path / "bad.hex"
    fw.write_text(_hex_record(0, b"\x01\x02") + "\n:0300000002FFFF00\n")
    bus = FakeBus()
    bus.devices.append(FakeCypress(bus))
    with pytest.raises(DeviceConfigError, match="line 2"):
        StellarNetUSB(usb_find=bus.find, firmware_path=fw).open()


def test_serial_selects_among_several_devices():
    a, b = FakeStellarNet(serial="111"), FakeStellarNet(serial="222")
    spec = open_driver(a, b, serial="222")
    try:
        assert spec.identity.serial == "222"
        assert b.timing_requests and not a.timing_requests
    finally:
        spec.close()
    with pytest.raises(DeviceNotFound, match="'333'"):
        open_driver(a, b, serial="333")


def test_uncalibrated_eeprom_is_refused(fake):
    fake.eeprom[0xA0] = b"\xff" * 32
    with pytest.raises(DeviceConfigError, match="wavelength calibration"):
        open_driver(fake)


def test_protocol_round_trips():
    assert P.coefficients_from_polynomial(A0, A1, A2) == pytest.approx((C1, C2, C3, C4))
    counts = np.array([0, 1, 65535, 513] + [7] * 2044)
    data = P.encode_spectrum(counts)
    assert data[:8] == bytes([0, 0, 1, 0, 0xFF, 0xFF, 0x01, 0x02])  # little-endian
    np.testing.assert_array_equal(P.decode_spectrum(data), counts)
    with pytest.raises(ValueError, match="short"):
        P.decode_spectrum(data[:-2])
    with pytest.raises(ValueError, match="x_timing"):
        P.encode_timing(10, 4)
    assert P.parse_device_id(_block("BLUE-Wave #12345")) == ("BLUE-Wave", "12345")


# --------------------------------------------------------------------------- as public drivers do
def test_the_bulk_read_waits_3_ms_after_ready_so_the_spectrum_is_not_shifted(fake):
    spec = open_driver(fake, integration_time_ms=2)
    try:
        reading = spec.read_spectrum()
        np.testing.assert_array_equal(reading.counts, np.arange(2048) % 1000)
        assert fake.shifted_reads == 0 and P.READY_SETTLE_S in CLOCK.sleeps
    finally:
        spec.close()


def test_without_the_settle_delay_the_fake_shifts_the_spectrum(fake, monkeypatch):
    monkeypatch.setattr(P, "READY_SETTLE_S", 0.0)  # the control: what the wait prevents
    spec = open_driver(fake, integration_time_ms=2)
    try:
        reading = spec.read_spectrum()
        assert fake.shifted_reads == 1 and reading.counts[1] == 0
    finally:
        spec.close()


def test_the_serial_is_the_number_before_the_feature_codes_and_a_large_fifo_is_set_up():
    large = FakeStellarNet(serial="21032432f2g1", model="BLACK CXR-SR 50")
    plain = FakeStellarNet(serial="19041201")
    spec = open_driver(plain, large, serial="21032432")  # the rig file names the serial
    try:
        assert spec.identity.serial == "21032432"
        assert spec.identity.model == "StellarNet BLACK CXR-SR 50"
        assert large.fifo_requests == P.fifo_setup_payloads()
        assert large.fifo_requests[0] == bytes([3, 128, 0, 0])
        assert plain.fifo_requests == []
    finally:
        spec.close()
    info = P.parse_eeprom(bluewave_eeprom("21032432f2g1", "BLACK CXR-SR 50"))
    assert (info.serial, info.features, info.large_fifo) == ("21032432", "f2g1", True)
    spec = open_driver(FakeStellarNet(serial="19041201"))
    try:
        assert spec.identity.serial == "19041201"
    finally:
        spec.close()


def test_after_an_integration_change_the_stale_scan_is_discarded():
    fake = FakeStellarNet(counts_per_ms=100)
    spec = open_driver(fake, integration_time_ms=10)
    try:
        assert spec.read_spectrum().counts[5] == 1000  # 10 ms
        spec.configure(integration_time_ms=20)
        reading = spec.read_spectrum()
        assert reading.counts[5] == 2000 and reading.integration_time_ms == 20.0
        assert fake.read_exposures == [10, 10, 20]  # the old-exposure scan was dropped
        spec.read_spectrum()
        spec.configure(integration_time_ms=20)  # no change: nothing to drop
        spec.read_spectrum()
        assert fake.read_exposures == [10, 10, 20, 20, 20]
    finally:
        spec.close()
