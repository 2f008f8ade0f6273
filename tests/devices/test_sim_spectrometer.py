"""The simulated BLUE-Wave: what a technician sees in the counts."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from spectrogui.devices.base import (
    DeviceConfigError,
    DeviceDisconnected,
    DeviceState,
    DeviceTimeout,
    Spectrometer,
)
from spectrogui.devices.sim import SimSpectrometer, SimWorld, get_target
from spectrogui.devices.sim.motion import Motion

from .sim_helpers import band, calibrated, grasp, mean_counts, opened, readings, real_bluewave


@pytest.fixture
def world():
    return SimWorld(seed=0)


@pytest.fixture
def spec(world):
    s = SimSpectrometer(world, seed=0, rate_hz=1000.0)
    with opened(s):
        yield s


def test_identity_axis_and_limits(spec):
    assert isinstance(spec, Spectrometer)
    assert spec.identity.model == "StellarNet BLUE-Wave (simulated)"
    assert spec.identity.serial.startswith("SIM-BW-") and spec.identity.backend == "sim"
    wl = spec.wavelengths
    assert wl.shape == (2048,) and spec.n_pixels == 2048
    assert np.all(np.diff(wl) > 0)
    p = np.arange(2048)
    np.testing.assert_allclose(wl, 338.35 + 0.34120505 * p + 3.1205e-5 * p**2)
    assert spec.integration_limits_ms == (0.1, 65535.0)
    assert spec.integration_time_ms == 10.0 and spec.scans_to_average == 1


def test_axis_matches_the_real_device(spec):
    real = real_bluewave()
    np.testing.assert_allclose(spec.wavelengths, real[:, 0], atol=1e-6)


def test_bad_settings_are_refused_with_the_allowed_range(spec):
    with pytest.raises(DeviceConfigError, match=r"0\.1-65535 ms"):
        spec.configure(integration_time_ms=0.05)
    with pytest.raises(DeviceConfigError, match="65535"):
        spec.configure(integration_time_ms=70000)
    with pytest.raises(DeviceConfigError, match="scans to average"):
        spec.configure(scans_to_average=0)
    with pytest.raises(DeviceConfigError):
        spec.rate_hz = -5
    assert spec.integration_time_ms == 10.0 and spec.scans_to_average == 1  # unchanged


def test_reading_shape_and_metadata(spec, world):
    world.place("white_tile")
    spec.configure(integration_time_ms=2.0, scans_to_average=3)
    r = spec.read_spectrum()
    assert r.counts.shape == (2048,) and r.counts.dtype == np.float64
    assert r.integration_time_ms == 2.0 and r.scans_averaged == 3
    assert isinstance(r.device_seq, int)
    assert abs(r.device_time_ns - time.monotonic_ns()) < 0.5e9


def test_first_22_pixels_read_zero(spec, world):
    for tid in ("white_tile", "dark_cap", "kiwi/real", None):
        world.place(tid)
        c = spec.read_spectrum().counts
        assert np.all(c[:22] == 0), tid
        assert np.all(c[22:2040] > 0), tid


def test_white_tile_level_and_saturation(spec, world):
    world.place("white_tile")
    white = spec.read_spectrum().counts
    assert 35_000 <= white.max() <= 45_000  # default 10 ms, 1 scan
    assert not np.any(white >= 65535)
    spec.configure(integration_time_ms=30.0)
    bright = spec.read_spectrum().counts
    assert bright.max() == 65535.0  # clipped at 16 bits, never above
    assert np.sum(bright == 65535.0) > 100


def test_signal_and_dark_current_scale_with_integration_time(spec, world):
    world.place("dark_cap")
    dark = {}
    for t in (2.0, 10.0, 30.0):
        spec.configure(integration_time_ms=t, scans_to_average=4)
        dark[t] = mean_counts(spec, 3)[100:2000].mean()
    rate_a = (dark[10.0] - dark[2.0]) / 8.0
    rate_b = (dark[30.0] - dark[10.0]) / 20.0
    assert rate_a > 1.0  # dark current: counts per ms
    assert rate_b == pytest.approx(rate_a, rel=0.05)  # linear in time
    assert 1300 < dark[2.0] < 1600  # the ~1450-count baseline
    world.place("white_tile")
    spec.configure(integration_time_ms=2.0, scans_to_average=4)
    w2 = mean_counts(spec, 3)
    spec.configure(integration_time_ms=6.0, scans_to_average=4)
    w6 = mean_counts(spec, 3)
    world.place("dark_cap")
    d6 = mean_counts(spec, 3)
    spec.configure(integration_time_ms=2.0, scans_to_average=4)
    d2 = mean_counts(spec, 3)
    sig = band(spec.wavelengths, 500, 1000)
    ratio = (w6 - d6)[sig].sum() / (w2 - d2)[sig].sum()
    assert ratio == pytest.approx(3.0, rel=0.02)


def test_noise_falls_as_one_over_sqrt_of_scans_averaged(spec, world):
    world.place("white_tile")
    sig = band(spec.wavelengths, 500, 900)
    stds = {}
    for n in (1, 16):
        spec.configure(integration_time_ms=1.0, scans_to_average=n)
        stds[n] = np.median(readings(spec, 24).std(axis=0)[sig])
    assert stds[1] / stds[16] == pytest.approx(4.0, rel=0.2)


def test_snr_near_full_scale_is_about_1000(world):
    spec = SimSpectrometer(world, rate_hz=1000.0, integration_time_ms=16.0)
    world.place("white_tile")
    with opened(spec):
        stack = readings(spec, 30)
    mean = stack.mean(axis=0)
    peak = (mean > 0.9 * mean.max()) & (mean < 65000)
    snr = np.median(mean[peak] / stack.std(axis=0)[peak])
    assert 600 < snr < 1500


def test_real_and_fake_twins_differ_in_the_nir_not_the_visible(spec, world):
    wl = spec.wavelengths
    twins = ["red apple", "kiwi", "banana", "black grape", "lime"]
    ids = [f"{v}/{k}" for v in twins for k in ("real", "fake")]
    usable, refl = calibrated(spec, world, ids)
    vis = band(wl, 400, 700) & usable
    nir = band(wl, 750, 1100) & usable
    for v in twins:
        d = np.abs(refl[f"{v}/real"] - refl[f"{v}/fake"])
        assert d[nir].mean() > 2.0 * d[vis].mean(), (v, d[nir].mean(), d[vis].mean())


def test_calibrated_spectrum_recovers_the_reflectance_curve(spec, world):
    wl = spec.wavelengths
    usable, refl = calibrated(spec, world, ["green apple/real", "orange/fake"])
    sel = band(wl, 450, 1050) & usable
    for tid, r in refl.items():
        truth = get_target(tid).reflectance(wl)
        assert np.corrcoef(r[sel], truth[sel])[0, 1] > 0.97, tid
        assert np.median(r[sel] / truth[sel]) == pytest.approx(1.0, abs=0.15), tid


def total_signal(spec, n=3):
    return mean_counts(spec, n)[band(spec.wavelengths, 450, 1000)].sum()


@pytest.mark.parametrize("target", ["green grape/real", "kiwi/fake", "red apple/real"])
def test_signal_rises_as_the_fingers_close(spec, world, target):
    spec.configure(integration_time_ms=2.0, scans_to_average=4)
    world.place(target)
    world.tcp_pose = world.GRASP
    width = world.target_object.width_mm
    levels = []
    for opening in np.linspace(85.0, width, 7):
        world.finger_opening_mm = float(opening)
        levels.append(total_signal(spec))
    assert np.all(np.diff(levels) > 0), levels


def test_signal_rises_as_the_arm_comes_down(spec, world):
    spec.configure(integration_time_ms=2.0, scans_to_average=4)
    world.place("pear/real")
    world.finger_opening_mm = 80.0
    levels = []
    for f in np.linspace(0.0, 1.0, 6):
        world.tcp_pose = world.PRE_GRASP + f * (world.GRASP - world.PRE_GRASP)
        levels.append(total_signal(spec))
    assert np.all(np.diff(levels) > 0), levels
    world.place(None)
    empty = total_signal(spec)
    world.place("dark_cap")
    dark = total_signal(spec)
    assert empty - dark < 0.3 * (levels[-1] - dark)  # the object was most of the light


def test_empty_table_shows_the_overhead_led(spec, world):
    real = real_bluewave()
    wl = spec.wavelengths
    world.place(None)
    spec.configure(scans_to_average=4)
    sim = mean_counts(spec, 3)
    sel = slice(30, 2040)
    r = np.corrcoef(sim[sel], real[sel, 1])[0, 1]
    assert r > 0.97, r
    # the same two peaks: the blue LED die and the phosphor
    peak = wl[np.argmax(sim)]
    assert abs(peak - wl[np.argmax(real[:, 1])]) < 10.0
    blue = band(wl, 430, 480)
    assert abs(wl[blue][np.argmax(sim[blue])] - wl[blue][np.argmax(real[blue, 1])]) < 5.0
    # and the baseline sits where the real one does
    assert abs(np.median(sim[40:150]) - np.median(real[40:150, 1])) < 100


def test_same_seed_same_readings_different_seed_different(world):
    def first_readings(seed):
        w = SimWorld(seed=seed, target="kiwi/real")
        s = SimSpectrometer(w, seed=seed, rate_hz=1000.0, integration_time_ms=1.0)
        with opened(s):
            return readings(s, 5)

    a, b, c = first_readings(7), first_readings(7), first_readings(8)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert not np.array_equal(a[0], a[1])  # noise differs from scan to scan


def test_readings_at_2000_spectra_per_second_are_paced_on_the_devices_clock():
    """Scans are stamped on a 0.5 ms grid and never handed out before they are done. (How
    many readings per second this machine's CPU can generate is bench/sim_spectrometer.py's
    figure: about 50 us each, far above 2 kHz.)"""
    w = SimWorld(target="kiwi/real")
    s = SimSpectrometer(w, rate_hz=2000.0, integration_time_ms=0.4, fifo_depth=400)
    with opened(s):
        readings, returned = [], []
        for _ in range(400):
            readings.append(s.read_spectrum())
            returned.append(time.monotonic_ns())
    seqs = np.array([r.device_seq for r in readings])
    stamps = np.array([r.device_time_ns for r in readings])
    assert np.all(np.diff(seqs) >= 1)
    assert np.array_equal(np.diff(stamps), np.diff(seqs) * 500_000)  # 2 kHz, lost scans skip
    assert np.all(stamps <= np.array(returned))  # paced, not as fast as the CPU can go
    assert len(readings) == 400


def test_a_late_reader_loses_scans_and_the_gap_shows_in_device_seq():
    w = SimWorld(target="kiwi/real")
    # 64-scan FIFO = 320 ms at 200/s: reading the backlog below takes far less, even with
    # the reader preempted on a loaded machine (at 2 kHz the FIFO held only 32 ms)
    s = SimSpectrometer(w, rate_hz=200.0, integration_time_ms=1.0)
    with opened(s):
        last = s.read_spectrum().device_seq
        time.sleep(1.0)  # 200 scans at 200/s: more than the FIFO holds
        first_late = s.read_spectrum()
        assert first_late.device_seq - last > 100
        # the scans still in the FIFO come at once, in sequence, oldest first
        backlog = [s.read_spectrum() for _ in range(10)]
        assert np.all(np.diff([r.device_seq for r in backlog]) == 1)
        assert backlog[-1].device_time_ns < time.monotonic_ns()
    # a reader that is late by less than the FIFO holds loses nothing and catches up at once
    s = SimSpectrometer(w, rate_hz=200.0, integration_time_ms=1.0)  # 64 scans = 320 ms
    with opened(s):
        last = s.read_spectrum().device_seq
        time.sleep(0.05)  # 10 scans
        asked = time.monotonic_ns()
        caught_up = [s.read_spectrum() for _ in range(8)]
        assert [r.device_seq for r in caught_up] == list(range(last + 1, last + 9))
        assert caught_up[0].device_time_ns < asked  # it had been waiting in the FIFO


def test_period_follows_integration_and_averaging(world):
    s = SimSpectrometer(world, rate_hz=1000.0, integration_time_ms=5.0, scans_to_average=4)
    assert s.period_s == pytest.approx(0.02)
    s.rate_hz = 10.0
    assert s.period_s == pytest.approx(0.1)
    with opened(s):
        s.configure(integration_time_ms=1.0, scans_to_average=1)
        t = [s.read_spectrum().device_time_ns for _ in range(4)]
    assert np.diff(t) == pytest.approx([1e8] * 3)


def test_read_times_out_when_no_scan_is_due(world):
    s = SimSpectrometer(world, rate_hz=1.0, integration_time_ms=1.0)
    with opened(s):
        t0 = time.monotonic()
        with pytest.raises(DeviceTimeout, match="no spectrum"):
            s.read_spectrum(timeout_s=0.1)
        assert time.monotonic() - t0 < 0.5
        s.rate_hz = 1000.0
        s.inject_stall(0.3)
        with pytest.raises(DeviceTimeout):
            s.read_spectrum(timeout_s=0.05)
        s.read_spectrum(timeout_s=1.0)  # recovers after the stall


def test_unplug_raises_disconnected_and_reopen_works(world):
    s = SimSpectrometer(world, rate_hz=500.0)
    with pytest.raises(DeviceDisconnected):
        s.read_spectrum()  # never opened
    s.open()
    s.read_spectrum()
    s.inject_disconnect()
    with pytest.raises(DeviceDisconnected, match="USB") as exc:
        s.read_spectrum()
    assert "cable" in str(exc.value)
    assert s.state is DeviceState.CLOSED and s.last_error is exc.value
    s.open()
    assert s.read_spectrum().counts.shape == (2048,)
    s.close()
    s.close()  # twice is fine


def test_close_wakes_a_blocked_reader(world):
    s = SimSpectrometer(world, rate_hz=0.5)
    s.open()
    outcome = []

    def reader():
        try:
            s.read_spectrum(timeout_s=5.0)
        except DeviceDisconnected:
            outcome.append("disconnected")

    t = threading.Thread(target=reader)
    t.start()
    time.sleep(0.1)
    s.close()
    t.join(1.0)
    assert not t.is_alive() and outcome == ["disconnected"]


def test_fingers_in_motion_show_in_successive_readings(spec, world):
    grasp(world, "lemon/real")
    spec.configure(integration_time_ms=1.0)
    spec.rate_hz = 200.0
    world.set_finger_motion(Motion.linear([85.0], [60.0], 100.0))  # 0.25 s to contact
    levels = [
        spec.read_spectrum().counts[band(spec.wavelengths, 500, 1000)].sum() for _ in range(50)
    ]
    assert levels[-1] > 1.15 * levels[0]
    smooth = np.convolve(levels, np.ones(5) / 5, mode="valid")
    assert np.sum(np.diff(smooth) < 0) < 0.2 * len(smooth)  # rising, apart from noise
