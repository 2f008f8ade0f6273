"""The replay rig: a recorded session played back as devices on the hub's clock, so the
live classifier, the recorder and the window run on recorded data. Replaying a session
through the live engine gives the predictions stored while it was recorded (same model),
at 1x and 10x; the SLURP import replays through the live banner trial after trial."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from spectrogui.composition import build_station
from spectrogui.core.model.live_engine import LiveClassification
from spectrogui.core.session import Session
from spectrogui.core.session.recorder import Recorder
from spectrogui.devices.base import DeviceConfigError

from .test_live_classification import CLASSES, Rig, model  # noqa: F401  (fixture)
from .waiting import wait_for


class PredictionLog:
    """Collects what the live engine hands a recorder (the recorder's interface)."""

    last_trial_start_ns = None

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.rows: list[tuple] = []

    def add_model(self, model_id, name, classes) -> None:
        self.classes = list(classes)

    def add_prediction(self, t_ns, seq, model_id, p, belief, decision) -> None:
        with self.lock:
            self.rows.append((seq, np.array(p), np.array(belief), decision))


@pytest.fixture(scope="module")
def recorded(tmp_path_factory, model):  # noqa: F811
    """A short recording: two manual trials (about 0.6 s each) of two objects in the
    fingers, with the live engine storing its predictions, at 100 spectra/s."""
    tmp = tmp_path_factory.mktemp("replay")
    rig = Rig(tmp, record=True)
    try:
        rig.calibrate()
        rig.recorder.add_calibration(rig.flow.calibration)
        rig.live.set_model(model)
        w = rig.world
        w.tcp_pose = w.GRASP
        for label in ("banana/real", "green apple/fake"):
            w.place(label)
            w.finger_opening_mm = w.target_object.width_mm
            rig.recorder.start_trial(label)
            start = rig.live.snapshot().processed
            assert wait_for(lambda: rig.live.snapshot().processed > start + 40, timeout=10)
            rig.recorder.stop_trial()
        rig.live.stop()
        assert rig.recorder.stop(timeout_s=20)
        rig.recorder = None
    finally:
        rig.close()
    return rig.path


def _stored(path):
    with Session.open(path, read_only=True) as s:
        trials = {t.id: t.label for t in s.trials()}
        preds = [p for p in s.predictions() if p.trial_id in trials]
        seqs = np.array([r[0] for r in s.conn.execute("SELECT seq FROM spectra ORDER BY t_ns")])
    return trials, preds, seqs


def _settled(live):
    """The engine's snapshot once it has classified everything queued (nothing new for
    half a second)."""
    seen = [None, 0.0]

    def quiet() -> bool:
        snap = live.snapshot()
        key = (snap.processed, snap.out_of_view)
        if key != seen[0]:
            seen[0], seen[1] = key, time.monotonic()
        return time.monotonic() - seen[1] > 0.5

    assert wait_for(quiet, timeout=20)
    return live.snapshot()


def _replay(path, model, speed):  # noqa: F811
    station = build_station(f"replay:{path}", replay_speed=speed)
    log = PredictionLog()
    live = LiveClassification(station.hub, station.calibration, recorder=lambda: log)
    live.set_model(model)
    station.follow_replayed_trials(live)
    try:
        live.start()
        station.hub.start()
        assert wait_for(lambda: station.replay.finished, timeout=60)
        snap = _settled(live)
    finally:
        live.stop()
        station.close()
    return log, snap


@pytest.mark.parametrize("speed", [1.0, 10.0])
def test_replaying_a_session_gives_the_predictions_stored_when_it_was_recorded(
    recorded,
    model,  # noqa: F811
    speed,
):
    trials, stored, seqs = _stored(recorded)
    assert len(trials) == 2 and len(stored) > 60
    log, snap = _replay(recorded, model, speed)
    assert snap.dropped == 0
    # replay hub seq k is the k-th recorded spectrum
    replayed = {int(seqs[k]): (p, b, d) for k, p, b, d in log.rows}
    missing = [p.spectrum_seq for p in stored if p.spectrum_seq not in replayed]
    assert not missing
    for p in stored:
        prob, belief, decision = replayed[p.spectrum_seq]
        np.testing.assert_allclose(prob, p.probabilities, atol=1e-5)
        np.testing.assert_allclose(belief, p.belief, atol=1e-4)
        assert decision == p.decision
    decided = {p.trial_id: p.decision for p in stored if p.decision is not None}
    assert sorted(decided.values()) == sorted(trials.values())


def test_replayed_devices_report_the_recording_and_refuse_commands(recorded):
    station = build_station(f"replay:{recorded}", replay_speed=5.0)
    try:
        rig = station.rig
        assert rig.spectrometer.identity.backend == "replay"
        assert station.calibration.calibration is not None  # the session's references
        station.hub.start()
        assert wait_for(lambda: station.hub.latest("gripper") is not None, timeout=5)
        assert wait_for(lambda: station.hub.latest("scene") is not None, timeout=10)
        with pytest.raises(DeviceConfigError, match="takes no commands"):
            rig.gripper.move(0.0)
        with pytest.raises(DeviceConfigError, match="takes no commands"):
            rig.arm.move_linear(np.zeros(6))
        rig.arm.stop()  # stopping is always allowed
        assert wait_for(lambda: station.replay.finished, timeout=30)
        assert wait_for(lambda: "ended" in station.hub.stats()["spectrometer"].error, timeout=5)
        with Session.open(recorded, read_only=True) as s:
            n = s.counts()["spectrometer"]
        assert station.hub.stats()["spectrometer"].lost == 0
        assert station.hub.stats()["spectrometer"].count == n
    finally:
        station.close()


def test_a_replay_records_into_a_new_session(recorded, tmp_path):
    station = build_station(f"replay:{recorded}", replay_speed=10.0)
    out = Session.create(tmp_path / "again.sgsession")
    rec = Recorder(station.hub, out, frame_rate_hz=None)
    try:
        rec.start()
        station.hub.start()
        with Session.open(recorded, read_only=True) as s:
            n = s.counts()["spectrometer"]
        assert wait_for(lambda: rec.received.get("spectrometer", 0) >= n, timeout=30)
        assert rec.stop(timeout_s=20)
    finally:
        station.close()
        out.close()
    with Session.open(recorded, read_only=True) as a, Session.open(out.path, read_only=True) as b:
        ta, tb = a.spectra(None), b.spectra(None)
        assert tb.counts.shape == ta.counts.shape
        np.testing.assert_array_equal(tb.counts, ta.counts)
