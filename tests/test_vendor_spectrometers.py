"""The StellarNet vendor-library and Ocean Insight (seabreeze) backends, with fake modules
injected into ``sys.modules`` in place of the libraries they wrap."""

from __future__ import annotations

import sys
import types

import numpy as np
import pytest

from spectrogui.devices.base import DeviceConfigError, DeviceDisconnected, DeviceNotFound
from spectrogui.devices.seabreeze_spectrometer import OceanSpectrometer
from spectrogui.devices.stellarnet.vendor import StellarNetVendor

WL = 338.35 + 0.34120505 * np.arange(2048) + 3.1205e-5 * np.arange(2048) ** 2


def fake_stellarnet_driver3(*, modern=True):
    """A module with the calls public code makes of stellarnet_driver3."""
    mod = types.ModuleType("stellarnet_driver3")
    mod.calls = []
    mod.fail = False

    class Device:
        def set_config(self, **kw):
            mod.calls.append(("set_config", kw))

    def array_get_spec(index):
        if index != 0:
            raise IndexError("list index out of range")
        return {"device": Device(), "int_time": 100}, WL.reshape(-1, 1).copy()

    def array_spectrum(spec, wav):
        if mod.fail:
            raise RuntimeError("USBError: [Errno 19] No such device")
        n = spec.get("avg", 1)
        return np.column_stack([wav.reshape(-1), np.full(2048, 1000.0 * n)])

    mod.array_get_spec = array_get_spec
    mod.array_spectrum = array_spectrum
    mod.getDeviceId = lambda spec: "BW-2048-42"
    if modern:

        def setParam(spec, int_time, scans_to_avg, smooth, xtiming, clear):
            mod.calls.append(("setParam", (int_time, scans_to_avg, smooth, xtiming, clear)))
            spec["avg"] = scans_to_avg

        mod.setParam = setParam
    return mod


@pytest.fixture
def vendor_module(monkeypatch):
    mod = fake_stellarnet_driver3()
    monkeypatch.setitem(sys.modules, "stellarnet_driver3", mod)
    return mod


def test_vendor_backend_reports_identity_wavelengths_and_limits(vendor_module):
    with StellarNetVendor(integration_time_ms=20, scans_to_average=2) as spec:
        assert spec.identity.serial == "BW-2048-42"
        assert spec.identity.backend == "stellarnet-vendor"
        np.testing.assert_allclose(spec.wavelengths, WL)
        assert spec.integration_limits_ms == (2.0, 65535.0)
        assert vendor_module.calls[-1] == ("setParam", (20, 2, 0, 3, True))
        reading = spec.read_spectrum()
        np.testing.assert_allclose(reading.counts, 2000.0)
        assert reading.scans_averaged == 2 and reading.integration_time_ms == 20.0
        spec.configure(integration_time_ms=50, scans_to_average=1)
        assert vendor_module.calls[-1] == ("setParam", (50, 1, 0, 3, True))
        with pytest.raises(DeviceConfigError):
            spec.configure(integration_time_ms=1)
        vendor_module.fail = True
        with pytest.raises(DeviceDisconnected, match="No such device"):
            spec.read_spectrum()


def test_vendor_backend_uses_the_older_set_config(monkeypatch):
    mod = fake_stellarnet_driver3(modern=False)
    monkeypatch.setitem(sys.modules, "stellarnet_driver3", mod)
    with StellarNetVendor(integration_time_ms=30):
        assert mod.calls[-1] == (
            "set_config",
            {"int_time": 30, "scans_to_avg": 1, "x_smooth": 0, "x_timing": 3},
        )


def test_vendor_backend_without_the_module_says_where_to_get_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "stellarnet_driver3", None)  # import fails
    spec = StellarNetVendor()
    with pytest.raises(DeviceNotFound) as info:
        spec.open()
    assert "stellarnet_driver3" in str(info.value) and "stellarnet-usb" in str(info.value)
    assert not spec.is_open


def test_vendor_backend_without_a_device(vendor_module):
    with pytest.raises(DeviceNotFound, match="#1"):
        StellarNetVendor(index=1).open()


class FakeClock:
    """Seconds; advanced by the fake device as it integrates (no real waiting)."""

    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def fake_seabreeze(serials=("FLMS01234",), clock=None, counts_per_ms=None):
    """``seabreeze`` + ``seabreeze.spectrometers`` with a USB4000-like device.

    Like the hardware python-seabreeze issues #110 and #177 describe, the device integrates
    frame after frame: ``intensities()`` blocks until the next frame ends, and a new
    integration time applies from the frame after the one under way. Counts are
    ``100 * n`` for the n-th spectrum, or ``counts_per_ms`` times the frame's exposure."""
    clock = clock or FakeClock()
    pkg = types.ModuleType("seabreeze")
    pkg.backend = None

    def use(name):
        if pkg.backend is not None and pkg.backend != name:
            raise RuntimeError("backend already loaded")
        pkg.backend = name

    pkg.use = use
    specs = types.ModuleType("seabreeze.spectrometers")

    class SeaBreezeError(Exception):
        pass

    class Spectrometer:
        model = "FLAME-S"
        integration_time_micros_limits = (1000, 65_000_000)

        def __init__(self, serial):
            self.serial_number = serial
            self.t_us = None
            self.frame = None  # (start s, exposure us) of the frame under way
            self.exposures: list[int] = []  # of every spectrum handed out
            self.closed = False
            self.scans = 0
            self.unplugged = False
            specs.opened.append(self)

        @classmethod
        def from_first_available(cls):
            if not serials:
                raise SeaBreezeError("No unopened device found.")
            return cls(serials[0])

        @classmethod
        def from_serial_number(cls, serial=None):
            if serial not in serials:
                raise SeaBreezeError(f"No device attached with serial number '{serial}'.")
            return cls(serial)

        def wavelengths(self):
            return np.linspace(340.0, 1030.0, 2048)

        def integration_time_micros(self, us):
            self.t_us = us  # the frame under way keeps its exposure

        def intensities(self, correct_dark_counts=False, correct_nonlinearity=False):
            if self.unplugged:
                raise SeaBreezeError("Data transfer error")
            if self.frame is None:
                self.frame = (clock.t, self.t_us)
            start, exposure = self.frame
            clock.t = max(clock.t, start + exposure / 1e6)  # wait for it to end
            self.frame = (clock.t, self.t_us)  # the next one starts at the current time
            self.scans += 1
            self.exposures.append(exposure)
            if counts_per_ms is not None:
                return np.full(2048, counts_per_ms * exposure / 1000.0)
            return np.full(2048, 100.0 * self.scans)

        def close(self):
            self.closed = True

    specs.SeaBreezeError = SeaBreezeError
    specs.Spectrometer = Spectrometer
    specs.opened = []
    specs.clock = clock
    pkg.spectrometers = specs
    return pkg, specs


def test_ocean_backend_through_fake_seabreeze(monkeypatch):
    pkg, specs = fake_seabreeze(serials=("FLMS01234", "FLMS05678"))
    monkeypatch.setitem(sys.modules, "seabreeze", pkg)
    monkeypatch.setitem(sys.modules, "seabreeze.spectrometers", specs)
    spec = OceanSpectrometer(
        serial="FLMS05678", integration_time_ms=20, scans_to_average=3, clock=specs.clock
    )
    spec.open()
    try:
        assert pkg.backend == "pyseabreeze"
        dev = specs.opened[-1]
        assert spec.identity.serial == "FLMS05678"
        assert spec.identity.model == "Ocean Insight FLAME-S"
        assert spec.integration_limits_ms == (1.0, 65000.0)
        assert spec.wavelengths[0] == 340.0 and spec.n_pixels == 2048
        assert dev.t_us == 20000
        reading = spec.read_spectrum()
        # The first spectrum after open is dropped (the device's previous exposure is
        # unknown): the mean of spectra 2, 3 and 4.
        np.testing.assert_allclose(reading.counts, 300.0)
        assert reading.scans_averaged == 3
        spec.configure(integration_time_ms=5.5)
        assert dev.t_us == 5500
        with pytest.raises(DeviceConfigError, match="outside"):
            spec.configure(integration_time_ms=0.5)
        dev.unplugged = True
        with pytest.raises(DeviceDisconnected, match="Data transfer error"):
            spec.read_spectrum()
    finally:
        spec.close()
    assert dev.closed


def test_ocean_backend_not_found_and_not_installed(monkeypatch):
    pkg, specs = fake_seabreeze(serials=())
    monkeypatch.setitem(sys.modules, "seabreeze", pkg)
    monkeypatch.setitem(sys.modules, "seabreeze.spectrometers", specs)
    with pytest.raises(DeviceNotFound, match="No unopened device"):
        OceanSpectrometer().open()
    monkeypatch.setitem(sys.modules, "seabreeze", None)
    with pytest.raises(DeviceNotFound) as info:
        OceanSpectrometer().open()
    assert "spectrogui[ocean]" in str(info.value)


def test_ocean_spectra_with_the_old_exposure_are_discarded_after_a_change(monkeypatch):
    pkg, specs = fake_seabreeze(counts_per_ms=10.0)
    monkeypatch.setitem(sys.modules, "seabreeze", pkg)
    monkeypatch.setitem(sys.modules, "seabreeze.spectrometers", specs)
    spec = OceanSpectrometer(integration_time_ms=100, clock=specs.clock)
    spec.open()
    try:
        dev = specs.opened[-1]
        assert spec.read_spectrum().counts[0] == pytest.approx(1000.0)  # 100 ms
        dev.intensities()  # a frame is under way at 100 ms when the time changes
        spec.configure(integration_time_ms=10)
        reading = spec.read_spectrum()
        assert reading.integration_time_ms == 10.0
        assert reading.counts[0] == pytest.approx(100.0)  # a 10 ms frame, not a 100 ms one
        assert 100_000 in dev.exposures[-3:-1]  # the stale frame was read, and dropped
        before = len(dev.exposures)
        spec.read_spectrum()  # settled: nothing more is dropped
        assert len(dev.exposures) == before + 1
    finally:
        spec.close()
