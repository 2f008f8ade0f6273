"""The acquisition hub on the simulated rig: fan-out, stats, losses, errors, settings."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from spectrogui.core.acquisition.hub import ARM, GRIPPER, SCENE, SPECTRUM, AcquisitionHub
from spectrogui.core.acquisition.ring_buffer import RingBuffer
from spectrogui.devices.sim import build_sim_rig

from ..waiting import wait_for


@pytest.fixture
def hub():
    h = AcquisitionHub(build_sim_rig(seed=1, spectrometer_rate_hz=200.0))
    yield h
    h.stop()


def test_ring_buffer_keeps_newest():
    rb = RingBuffer(3)
    for i in range(5):
        rb.append(i)
    assert rb.snapshot() == [2, 3, 4] and rb.latest() == 4 and rb.last(2) == [3, 4]
    assert rb.total_appended == 5


def test_subscriber_gets_every_spectrum_in_order_with_monotonic_stamps(hub):
    got = []
    hub.subscribe(got.append, [SPECTRUM])
    hub.configure_spectrometer(integration_time_ms=1.0)
    hub.start()
    assert wait_for(lambda: len(got) >= 200)
    hub.stop()
    seqs = [s.seq for s in got]
    assert seqs == list(range(len(got)))
    stamps = [s.t_ns for s in got]
    assert all(b >= a for a, b in zip(stamps, stamps[1:]))
    assert all(s.stream == SPECTRUM for s in got)
    # The display buffer holds the newest ones only, and the same objects.
    assert hub.latest(SPECTRUM) is got[-1]
    assert hub.stats()[SPECTRUM].lost == 0


def test_stats_show_rate_and_every_stream_runs(hub):
    """The shown rate is the rate the samples arrived at (how fast the machine keeps up is a
    bench/acquisition.py figure, not asserted here), and the device paces itself at 200/s."""
    got = []
    hub.subscribe(got.append, [SPECTRUM])
    hub.configure_spectrometer(integration_time_ms=1.0)
    hub.start()
    assert wait_for(lambda: hub.stats()[SPECTRUM].rate_hz > 0, 3)
    assert wait_for(lambda: all(hub.stats()[n].count > 5 for n in (SCENE, GRIPPER, ARM)), 10)
    stats = hub.stats()
    n_seen = len(got)
    # The rate over the hub's last window agrees with the arrival stamps of the samples.
    recent = [s.t_ns for s in got[:n_seen] if s.t_ns >= got[n_seen - 1].t_ns - 1_000_000_000]
    span_s = (recent[-1] - recent[0]) / 1e9
    assert span_s > 0
    arrived_hz = (len(recent) - 1) / span_s
    assert 0.5 * arrived_hz < stats[SPECTRUM].rate_hz < 2.0 * arrived_hz, (stats, arrived_hz)
    # The simulated device stamps scans on its own 5 ms schedule.
    period_ms = np.diff([s.device_time_ns for s in got[:n_seen]]) / 1e6
    assert np.median(period_ms) == pytest.approx(5.0, abs=0.01)
    for name in (SCENE, GRIPPER, ARM):
        assert stats[name].state == "running", stats[name]
        assert stats[name].count > 5
    assert stats[SPECTRUM].latency_p50_ms > 0  # measured: device stamp to arrival
    ids = hub.identities()
    assert ids[SPECTRUM].kind == "spectrometer" and ids[SPECTRUM].backend == "sim"


def test_a_stalled_consumer_shows_up_as_lost_samples_and_acquisition_goes_on(hub):
    hub.configure_spectrometer(integration_time_ms=1.0)
    stalled = threading.Event()

    def slow(sample):
        if sample.seq == 20 and not stalled.is_set():
            stalled.set()
            time.sleep(1.0)  # 200 scans at 200/s: more than the device's FIFO holds

    hub.subscribe(slow, [SPECTRUM])
    hub.start()
    assert wait_for(stalled.is_set)
    assert wait_for(lambda: hub.stats()[SPECTRUM].count > 120)
    st = hub.stats()[SPECTRUM]
    assert st.lost > 50, st
    assert st.state == "running"


def test_a_failing_subscriber_is_counted_and_reported_not_fatal(hub):
    def broken(sample):
        raise RuntimeError("bug in a consumer")

    hub.subscribe(broken, [SPECTRUM])
    ok = []
    hub.subscribe(ok.append, [SPECTRUM])
    hub.start()
    assert wait_for(lambda: len(ok) > 20)
    assert hub.stats()[SPECTRUM].subscriber_errors > 20
    assert any(e.kind == "warning" for e in hub.drain_events())


def test_settings_apply_between_readings_and_bad_ones_are_reported(hub):
    hub.start()
    hub.configure_spectrometer(integration_time_ms=3.0, scans_to_average=2)
    assert wait_for(
        lambda: (
            hub.latest(SPECTRUM) is not None
            and hub.latest(SPECTRUM).data.integration_time_ms == 3.0
        )
    )
    assert hub.latest(SPECTRUM).data.scans_averaged == 2
    assert hub.spectrometer_settings() == (3.0, 2)
    hub.drain_events()
    hub.configure_spectrometer(integration_time_ms=1e9)
    assert wait_for(lambda: any(e.kind == "error" for e in hub.drain_events()))
    n = hub.stats()[SPECTRUM].count
    assert wait_for(lambda: hub.stats()[SPECTRUM].count > n + 5), "stream stopped"
    assert hub.spectrometer_settings() == (3.0, 2)


def test_a_queued_setting_is_what_the_spectrometer_is_about_to_run_with(hub):
    """A check made just after a change (stale references before a plan) sees the change
    before the reader applies it."""
    applied = hub.spectrometer_settings()
    hub.configure_spectrometer(integration_time_ms=12.0)  # not started: waits for a reading
    assert hub.spectrometer_settings() == applied
    assert hub.requested_spectrometer_settings() == (12.0, applied[1])
    hub.start()
    assert wait_for(lambda: hub.spectrometer_settings()[0] == 12.0)
    assert hub.requested_spectrometer_settings() == hub.spectrometer_settings()
    hub.stop()


def test_unplugged_spectrometer_shows_message_then_reconnects():
    rig = build_sim_rig(seed=2, spectrometer_rate_hz=200.0)
    h = AcquisitionHub(rig, reconnect_interval_s=0.2)
    try:
        h.start()
        assert wait_for(lambda: h.stats()[SPECTRUM].count > 5)
        rig.spectrometer.inject_disconnect()
        assert wait_for(lambda: h.stats()[SPECTRUM].state == "reconnecting", 3)
        assert "spectrometer" in h.stats()[SPECTRUM].error.lower()
        errors = [e for e in h.drain_events() if e.kind == "error"]
        assert errors and errors[0].stream == SPECTRUM
        n = h.stats()[SPECTRUM].count
        assert wait_for(lambda: h.stats()[SPECTRUM].count > n + 5, 5), "did not reconnect"
        assert h.stats()[SPECTRUM].state == "running"
        assert h.stats()[SCENE].state == "running"
    finally:
        h.stop()


def test_stop_joins_every_reader_thread(hub):
    hub.start()
    assert wait_for(lambda: hub.stats()[SPECTRUM].count > 3)
    assert {t.name for t in threading.enumerate()} >= {
        "acq-spectrometer",
        "acq-scene",
        "acq-endoscope",
        "acq-gripper",
        "acq-arm",
    }
    hub.stop()
    assert not [t for t in threading.enumerate() if t.name.startswith("acq-")]
    assert not hub.running
