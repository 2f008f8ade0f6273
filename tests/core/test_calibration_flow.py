"""The calibration workflow against the simulated rig, without a display."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from spectrogui.app import build_context
from spectrogui.core.acquisition.hub import SPECTRUM, Sample
from spectrogui.core.spectra.calibration import Calibration
from spectrogui.core.spectra.calibration_procedure import CalibrationFlow, CalibrationStep
from spectrogui.devices.base import SpectrumReading

MS = 1_000_000


def run_until(flow, step, timeout=10.0):
    """Wait, doing nothing, until the flow reaches ``step`` by itself (no poll, no window)."""
    assert flow.wait_for(step, timeout), (
        f"flow stuck at {flow.step}, wanted {step}; error {flow.error!r}"
    )


@pytest.fixture
def ctx(app_home):
    c = build_context(home=app_home, spectrometer_rate_hz=200.0)
    c.settings["calibration.n_scans"].set(10)
    c.start()
    yield c
    c.shutdown()


def test_dark_then_white_gives_a_saved_calibration(ctx, app_home):
    flow = ctx.calibration
    before = ctx.world.target
    flow.start()
    assert flow.step is CalibrationStep.DARK_PROMPT and "Cover the probe" in flow.prompt
    assert ctx.world.target == "dark_cap"  # the sim acts out the prompt
    flow.record()
    assert flow.recording
    run_until(flow, CalibrationStep.WHITE_PROMPT)
    assert ctx.world.target == "white_tile"
    flow.record()
    run_until(flow, CalibrationStep.DONE)
    assert ctx.world.target == before
    cal = flow.calibration
    assert cal.n_pixels == 2048 and cal.dark.n_scans == 10
    assert cal.mask.sum() > 1500
    assert np.median(cal.white.counts[cal.mask] - cal.dark.counts[cal.mask]) > 1000
    # Stored on disk for the next start.
    again = Calibration.load(app_home / "calibration.json")
    assert again.integration_time_ms == cal.integration_time_ms
    assert np.allclose(again.white.counts, cal.white.counts)
    assert flow.staleness() == []


def test_changed_integration_makes_references_stale(ctx):
    flow = ctx.calibration
    flow.start()
    flow.record()
    run_until(flow, CalibrationStep.WHITE_PROMPT)
    flow.record()
    run_until(flow, CalibrationStep.DONE)
    ctx.hub.configure_spectrometer(integration_time_ms=25.0)
    deadline = time.monotonic() + 5
    while ctx.hub.spectrometer_settings()[0] != 25.0 and time.monotonic() < deadline:
        time.sleep(0.01)
    reasons = flow.staleness()
    assert reasons and "integration" in reasons[0]


def test_settings_change_during_recording_fails_the_step_with_a_message(ctx):
    flow = ctx.calibration
    flow.n_scans = 200
    flow.start()
    flow.record()
    deadline = time.monotonic() + 5
    while flow.progress < 0.05 and time.monotonic() < deadline:
        time.sleep(0.01)
    ctx.hub.configure_spectrometer(integration_time_ms=20.0)
    run_until(flow, CalibrationStep.DARK_PROMPT)
    assert "integration" in flow.error.lower()
    assert flow.calibration is None


def test_cancel_keeps_the_previous_calibration(ctx):
    flow = ctx.calibration
    flow.start()
    flow.record()
    run_until(flow, CalibrationStep.WHITE_PROMPT)
    flow.record()
    run_until(flow, CalibrationStep.DONE)
    first = flow.calibration
    flow.start()
    flow.record()
    flow.cancel()
    assert flow.step is CalibrationStep.IDLE and flow.calibration is first
    assert ctx.hub.stats()[SPECTRUM].state == "running"


def test_corrupt_stored_calibration_is_reported_not_fatal(app_home):
    (app_home / "calibration.json").write_text("{ not json")
    c = build_context(home=app_home)
    assert c.calibration.calibration is None
    assert "calibration.json" in c.calibration.load_error


def test_the_flow_advances_by_itself_and_its_version_moves_only_on_change(ctx):
    flow = ctx.calibration
    flow.n_scans = 200  # about 1 s at 200 spectra/s
    idle = flow.snapshot()
    time.sleep(0.1)  # spectra keep arriving; nothing the panel shows changes
    assert flow.snapshot().version == idle.version
    flow.start()
    prompt = flow.snapshot()
    assert prompt.version > idle.version and prompt.step is CalibrationStep.DARK_PROMPT
    time.sleep(0.1)
    assert flow.snapshot() == prompt, "a prompt waiting for the technician is not a change"
    flow.record()
    seen = []
    deadline = time.monotonic() + 10
    while flow.step is not CalibrationStep.WHITE_PROMPT and time.monotonic() < deadline:
        seen.append(flow.snapshot())
        time.sleep(0.005)
    assert flow.step is CalibrationStep.WHITE_PROMPT, flow.error
    progress = [s.progress for s in seen if s.recording]
    assert len(set(progress)) > 3 and progress == sorted(progress)
    versions = [s.version for s in seen]
    assert versions == sorted(versions)
    for a, b in zip(seen, seen[1:], strict=False):
        assert a.version != b.version or a == b, "same version, different content"


def test_closing_the_flow_mid_reference_stops_its_worker(ctx):
    flow = ctx.calibration
    flow.n_scans = 100000  # would take minutes
    flow.start()
    flow.record()
    assert any(t.name == "calibration-dark" for t in threading.enumerate())
    flow.close()
    assert flow.step is CalibrationStep.IDLE
    assert not any(t.name.startswith("calibration-") for t in threading.enumerate())


class OneSpectrometerHub:
    """Stands in for the hub so the test decides when each scan was taken: the flow
    subscribes to it and the test delivers the spectra."""

    def __init__(self) -> None:
        self.callbacks: list = []
        self.seq = 0

    def identities(self):
        return {SPECTRUM: None}

    def subscribe(self, callback, streams):
        hub = self

        class Subscription:
            def close(self) -> None:
                hub.callbacks.remove(callback)

        self.callbacks.append(callback)
        return Subscription()

    def deliver(self, level: float, finished_ns: int) -> None:
        """A 10 ms scan of flat ``level`` counts that the device finished at ``finished_ns``."""
        reading = SpectrumReading(np.full(16, float(level)), 10.0, 1)
        sample = Sample(SPECTRUM, self.seq, time.monotonic_ns(), reading, self.seq, finished_ns)
        self.seq += 1
        for callback in list(self.callbacks):
            callback(sample)


def test_a_scan_begun_before_record_was_pressed_is_not_part_of_the_reference():
    # The probe was uncovered (an apple in front of it) while these scans ran; they reach
    # the flow only after the technician covered the probe and pressed Record.
    hub = OneSpectrometerHub()
    flow = CalibrationFlow(hub, n_scans=5)
    flow.start()
    before_record = time.monotonic_ns()
    flow.record()
    hub.deliver(30000.0, finished_ns=before_record)  # taken with the apple in view
    hub.deliver(30000.0, finished_ns=before_record + 5 * MS)  # begun 5 ms before Record
    time.sleep(0.02)
    for _ in range(5):
        hub.deliver(1500.0, finished_ns=time.monotonic_ns())  # the covered probe
    run_until(flow, CalibrationStep.WHITE_PROMPT)
    flow.record()
    time.sleep(0.02)
    for _ in range(5):
        hub.deliver(30000.0, finished_ns=time.monotonic_ns())
    run_until(flow, CalibrationStep.DONE)
    np.testing.assert_allclose(flow.calibration.dark.counts, 1500.0)


def test_whoever_sees_a_prompt_finds_the_simulated_table_ready_for_it():
    hub = OneSpectrometerHub()
    shown_first = []
    flow = None

    def prepare(step):  # the simulated technician acting out the step
        shown_first.append(flow.step is step)

    flow = CalibrationFlow(hub, n_scans=1, prepare_step=prepare)
    flow.start()
    flow.record()
    time.sleep(0.02)
    hub.deliver(1500.0, finished_ns=time.monotonic_ns())
    run_until(flow, CalibrationStep.WHITE_PROMPT)
    flow.record()
    time.sleep(0.02)
    hub.deliver(30000.0, finished_ns=time.monotonic_ns())
    run_until(flow, CalibrationStep.DONE)
    assert len(shown_first) == 5 and not any(shown_first), "a step showed before the sim acted"
