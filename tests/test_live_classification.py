"""Live classification on the simulated rig: a real model trained on simulated spectra
classifies the placed object during a grasp, the belief rises to a decision, resets at the
next trial, stays put while nothing is in view, and its predictions land in the session."""

from __future__ import annotations

import sqlite3
import threading

import numpy as np
import pytest

from spectrogui.app import _sim_prepare_step
from spectrogui.commands.info import render, summarize
from spectrogui.core.acquisition.hub import AcquisitionHub
from spectrogui.core.grasp.sequence import GraspSequence, SequenceConfig
from spectrogui.core.model.live_engine import LiveClassification, SignalGate
from spectrogui.core.session import SCHEMA_VERSION, Session
from spectrogui.core.session.predictions import PredictionSink
from spectrogui.core.session.recording import RecordingControl
from spectrogui.core.session.schema import DDL, PREDICTIONS_DDL
from spectrogui.core.session.timeline import TrialTimeline
from spectrogui.core.spectra.calibration_procedure import CalibrationFlow, CalibrationStep
from spectrogui.devices.sim import build_sim_rig
from tests.conftest import LIVE_CLASSES

from .waiting import wait_for

#: Visually similar pairs (real vs fake twin) and two other fruits.
CLASSES = list(LIVE_CLASSES)
FAST = dict(speed_m_s=1.0, grip_speed=0.3, hold_s=0.3)


@pytest.fixture
def model(live_model):
    """The session's small real model of six classes (tests/conftest.py)."""
    return live_model


class Rig:
    """Simulated rig + hub + calibration + live engine (+ optional recording), stopped in
    order. A recording is wired as the app wires it: the engine looks phases up on the
    recording control's trial timeline and puts its predictions into the recording."""

    def __init__(self, tmp_path, *, record: bool = False, **engine_kw) -> None:
        self.rig = build_sim_rig(
            seed=11, spectrometer_rate_hz=100.0, camera_fps=5.0, gripper_activation_s=0.05
        )
        self.world = self.rig.world
        self.hub = AcquisitionHub(self.rig)
        self.flow = CalibrationFlow(
            self.hub, n_scans=10, prepare_step=_sim_prepare_step(self.world)
        )
        self.recording = self.recorder = None
        if record:
            self.path = tmp_path / "live.sgsession"
            self.recording = RecordingControl(self.hub, frame_rate_hz=1.0)
            self.recording.start(self.path)
            self.recorder = self.recording.recorder
            engine_kw.update(phases=self.recording.timeline, predictions=self.recording)
        self.live = LiveClassification(self.hub, self.flow, **engine_kw)
        self.seq = None
        self.hub.start()
        self.live.start()

    def calibrate(self) -> None:
        flow = self.flow
        flow.start()
        flow.record()
        assert flow.wait_for(CalibrationStep.WHITE_PROMPT, 10), flow.error
        flow.record()
        assert flow.wait_for(CalibrationStep.DONE, 10), flow.error

    def sequence(self) -> GraspSequence:
        if self.seq is None:
            self.seq = GraspSequence(
                self.rig.arm,
                self.rig.gripper,
                recorder=self.recorder,
                hub=self.hub,
                config=SequenceConfig(**FAST),
            )
        return self.seq

    def grasp(self, label: str):
        self.world.place(label)
        self.sequence().start(label)
        result = self.seq.join(40.0)
        assert result is not None and result.status == "completed", result
        return result

    def stop_recording(self) -> None:
        """Stop the recording and wait until the file is written and closed."""
        self.recording.shutdown()
        assert not self.recording.last_error, self.recording.last_error
        self.recorder = None

    def close(self) -> None:
        if self.seq is not None:
            self.seq.close()
        self.live.stop()
        self.hub.stop()
        if self.recording is not None:
            self.recording.shutdown()


@pytest.fixture
def make_rig(tmp_path):
    rigs = []

    def factory(**kw):
        r = Rig(tmp_path, **kw)
        rigs.append(r)
        return r

    yield factory
    for r in rigs:
        r.close()


def test_signal_gate_tells_empty_gripper_from_object_in_view(make_rig):
    rig = make_rig()
    rig.calibrate()
    gate = SignalGate()
    cal = rig.flow.calibration
    wl = rig.hub.wavelengths

    def level() -> float:
        start = rig.hub.latest("spectrometer").seq
        assert wait_for(lambda: rig.hub.latest("spectrometer").seq > start + 2, timeout=5)
        return gate.level(wl, cal.reflectance(rig.hub.latest("spectrometer").data.counts))

    rig.world.place(None)
    empty = level()
    rig.world.place("banana/real")
    rig.world.tcp_pose = rig.world.GRASP
    rig.world.finger_opening_mm = rig.world.target_object.width_mm
    held = level()
    rig.world.tcp_pose = rig.world.PRE_GRASP  # 100 mm above: the probe sees the room
    above = level()
    assert empty < 0.05 and above < gate.min_level < held, (empty, above, held)


def test_no_model_and_no_calibration_are_reported_and_nothing_is_classified(make_rig, model):
    rig = make_rig()
    assert wait_for(lambda: rig.live.snapshot().state == "no model", timeout=5)
    assert "train" in rig.live.snapshot().message.lower()
    rig.live.set_model(model)
    assert wait_for(lambda: rig.live.snapshot().state == "needs calibration", timeout=5)
    snap = rig.live.snapshot()
    assert "calibrat" in snap.message.lower() and snap.n_updates == 0 and snap.belief is None
    assert snap.model_id == model.model_id and snap.classes == tuple(model.classes)


def test_nothing_in_view_leaves_the_belief_alone(make_rig, model):
    rig = make_rig()
    rig.calibrate()
    rig.world.place(None)  # empty table
    rig.live.set_model(model)
    seen = rig.live.snapshot().out_of_view
    assert wait_for(lambda: rig.live.snapshot().out_of_view > seen + 30, timeout=10)
    snap = rig.live.snapshot()
    assert snap.state == "waiting" and snap.n_updates == 0 and snap.belief is None
    assert snap.decision is None and not snap.in_view


def test_grasp_classifies_the_placed_object_and_records_predictions(make_rig, model):
    rig = make_rig(record=True)
    rig.calibrate()
    rig.live.set_model(model)
    rig.world.place(None)
    rig.world.tcp_pose = rig.world.HOME

    for label in ("green apple/fake", "banana/real"):
        result = rig.grasp(label)
        assert wait_for(lambda: rig.live.snapshot().decision is not None, timeout=5)
        snap = rig.live.snapshot()
        assert snap.decision == label, (label, snap.decision, snap.belief)
        assert snap.decided_by == "kappa" and snap.confidence >= 0.95
        # the belief rose from the training prior at the trial start to above kappa
        j = snap.history_classes.index(label)
        prior = dict(zip(model.classes, model.class_prior))
        assert snap.history_t[0] == 0 and snap.history[0, j] == pytest.approx(prior[label])
        assert snap.history[-1, j] >= 0.95
        assert np.all(np.diff(snap.history_t) >= 0)
        assert snap.latency.n > 0 and snap.latency.p50_ms > 0
        assert snap.dropped <= snap.processed  # counted, never silent
        assert result.trial_id is not None

    # the second trial started from the prior, not from the first one's belief
    snap = rig.live.snapshot()
    assert np.allclose(snap.history[0], [prior[c] for c in snap.history_classes])

    rig.stop_recording()
    with Session.open(rig.path, read_only=True) as s:
        models = s.models()
        assert list(models) == [model.model_id]
        assert list(models[model.model_id].classes) == list(model.classes)
        trials = s.trials()
        assert [t.label for t in trials] == ["green apple/fake", "banana/real"]
        for t in trials:
            preds = s.predictions(t.id)
            assert len(preds) >= 10
            assert all(p.model_id == model.model_id for p in preds)
            assert all(p.probabilities.shape == (len(CLASSES),) for p in preds)
            assert all(abs(float(p.belief.sum()) - 1) < 1e-4 for p in preds)
            decided = [p.decision for p in preds if p.decision is not None]
            assert decided and set(decided) == {t.label}
            # every prediction is of a spectrum of that trial
            seqs = set(
                s.conn.execute("SELECT seq FROM spectra WHERE trial_id=?", (t.id,)).fetchall()
            )
            assert {(p.spectrum_seq,) for p in preds} <= seqs
        # `spectrogui info` reports them
        summary = summarize(s)
        (entry,) = summary["predictions"]
        assert entry["model_id"] == model.model_id and entry["trials"] >= 2
        assert f"by {model.name} (id {model.model_id})" in render(summary)


def test_while_a_grasp_runs_the_belief_moves_only_from_close_to_release(make_rig, model):
    """The recorded grasp phase gates the belief, looked up by each spectrum's arrival time
    (however late the engine processes it): at GRASP the object is already in view, but only
    CLOSE..RELEASE spectra update the belief and are stored as predictions; between grasps
    the spectrum alone decides again."""
    from spectrogui.core.model.live_engine import CLASSIFY_PHASES

    rig = make_rig(record=True)
    rig.calibrate()
    rig.live.set_model(model)
    rig.world.place(None)
    rig.world.tcp_pose = rig.world.HOME
    # The trial (and the belief's reset) starts at GRASP; the arm pauses there in view.
    rig.seq = GraspSequence(
        rig.rig.arm,
        rig.rig.gripper,
        recorder=rig.recorder,
        hub=rig.hub,
        config=SequenceConfig(**FAST, trial_from="GRASP", settle_s=0.6),
    )
    rig.grasp("banana/real")
    assert wait_for(lambda: rig.live.snapshot().decision == "banana/real", timeout=5)
    assert rig.recorder.phase is None  # the run cleared it: no grasp phase any more
    # Between grasps the spectrum alone gates: an object held at the probe is classified.
    n = rig.live.snapshot().processed
    rig.world.place("kiwi/real")
    rig.world.tcp_pose = rig.world.GRASP
    rig.world.finger_opening_mm = rig.world.target_object.width_mm
    rig.live.on_trial_start()
    assert wait_for(lambda: rig.live.snapshot().decision == "kiwi/real", timeout=10)
    assert rig.live.snapshot().processed > n
    rig.stop_recording()
    with Session.open(rig.path, read_only=True) as s:
        (trial,) = s.trials()
        rows = s.conn.execute(
            "SELECT seq, phase FROM spectra WHERE trial_id=?", (trial.id,)
        ).fetchall()
        phase_of = dict(rows)
        assert "GRASP" in set(phase_of.values())  # the trial has spectra before CLOSE
        preds = s.predictions(trial.id)
        assert preds, "the grasp was classified"
        phases = {phase_of[p.spectrum_seq] for p in preds}
        assert phases <= CLASSIFY_PHASES, phases


class PredictionList:
    """A prediction sink that keeps what it is given (a list, as a recorder's would be)."""

    def __init__(self) -> None:
        self.items = []
        self.lock = threading.Lock()

    def add_prediction(self, prediction) -> None:
        with self.lock:
            self.items.append(prediction)

    def copy(self):
        with self.lock:
            return list(self.items)


def test_a_spectrum_processed_late_is_gated_by_the_phase_it_arrived_in(make_rig, model):
    """The worker stalls while the phase moves from GRASP to CLOSE: the spectra that arrived
    during GRASP are classified after CLOSE began, and still none of them updates the
    belief or becomes a prediction."""
    timeline = TrialTimeline()
    sink = PredictionList()
    entered, release = threading.Event(), threading.Event()
    signal_gate = SignalGate()

    def stalling_gate(wl, refl):
        entered.set()
        release.wait(10)
        return signal_gate(wl, refl)

    rig = make_rig(phases=timeline, predictions=sink, gate=stalling_gate)
    assert isinstance(sink, PredictionSink)
    rig.calibrate()
    rig.world.place("kiwi/real")
    rig.world.tcp_pose = rig.world.GRASP
    rig.world.finger_opening_mm = rig.world.target_object.width_mm  # in view all along
    timeline.set_phase("GRASP")
    rig.live.set_model(model)
    assert entered.wait(10)
    seq = rig.hub.latest("spectrometer").seq
    assert wait_for(lambda: rig.hub.latest("spectrometer").seq > seq + 10, timeout=10)
    t_close = timeline.set_phase("CLOSE")  # GRASP spectra are still queued
    release.set()
    assert wait_for(lambda: len(sink.copy()) >= 5, timeout=10)
    preds = sink.copy()
    assert all(p.t_ns >= t_close for p in preds), [p.t_ns - t_close for p in preds]
    assert rig.live.snapshot().out_of_view >= 10  # the queued GRASP spectra were skipped
    assert {p.model.model_id for p in preds} == {model.model_id}
    assert all(p.model.classes == tuple(model.classes) for p in preds)


def test_trial_start_hook_resets_and_old_spectra_do_not_count(make_rig, model):
    rig = make_rig(rearm_s=None)
    rig.calibrate()
    rig.live.set_model(model)
    rig.world.place("kiwi/real")
    rig.world.tcp_pose = rig.world.GRASP
    rig.world.finger_opening_mm = rig.world.target_object.width_mm
    assert wait_for(lambda: rig.live.snapshot().decision == "kiwi/real", timeout=10)
    rig.world.place("lemon/fake")
    rig.world.finger_opening_mm = rig.world.target_object.width_mm
    rig.live.on_trial_start()
    # the kiwi's evidence is gone at once (without the reset the decision would stay kiwi)
    assert rig.live.snapshot().decision != "kiwi/real"
    assert wait_for(lambda: rig.live.snapshot().decision is not None, timeout=10)
    assert rig.live.snapshot().decision == "lemon/fake"


def test_stop_ends_the_worker_and_unsubscribes(make_rig, model):
    rig = make_rig()
    rig.live.set_model(model)
    assert rig.live.running
    rig.live.stop()
    assert not rig.live.running
    assert rig.live.snapshot().state == "stopped"
    assert rig.live._subscription is None
    rig.live.stop()  # twice is fine


def test_v1_session_is_migrated_to_v2_with_prediction_tables(tmp_path):
    path = tmp_path / "old.sgsession"
    with Session.create(path) as s:
        s.begin_trial(t_ns=1, label="kiwi/real")
    c = sqlite3.connect(path)
    for stmt in PREDICTIONS_DDL.split(";"):
        words = stmt.split()
        if "CREATE" in words:
            kind, name = words[words.index("CREATE") + 1], words[words.index("CREATE") + 2]
            c.execute(f"DROP {kind} IF EXISTS {name}")
    c.execute("PRAGMA user_version = 1")
    c.commit()
    c.close()
    assert SCHEMA_VERSION == 2 and "predictions" in DDL
    with Session.open(path, read_only=True) as old:
        assert old.schema_version == 1 and old.predictions() == [] and old.models() == {}
    with Session.open(path) as s:
        assert s.schema_version == 2 and s.meta["schema_version"] == 2
        s.add_model("m1", "test model", ["kiwi/real", "kiwi/fake"])
        s.add_predictions([(1, 5, 0, "m1", [0.7, 0.3], [0.9, 0.1], "kiwi/real")])
        s.commit()
    with Session.open(path, read_only=True) as s:
        (p,) = s.predictions(1)
        assert p.decision == "kiwi/real" and p.probabilities.dtype == np.float32
        assert np.allclose(p.belief, [0.9, 0.1])
        assert s.models()["m1"].classes == ("kiwi/real", "kiwi/fake")


def test_configure_changes_gate_and_threshold_and_refuses_bad_values(make_rig, model):
    rig = make_rig()
    rig.calibrate()
    rig.live.set_model(model)
    rig.world.place("banana/fake")
    rig.world.tcp_pose = rig.world.GRASP
    rig.world.finger_opening_mm = rig.world.target_object.width_mm
    assert wait_for(lambda: rig.live.snapshot().decision == "banana/fake", timeout=10)
    rig.live.configure(min_level=5.0)  # nothing reflects that much: never in view
    assert rig.live.snapshot().decision is None  # a new setting starts a new belief
    seen = rig.live.snapshot().out_of_view
    assert wait_for(lambda: rig.live.snapshot().out_of_view > seen + 20, timeout=10)
    assert rig.live.snapshot().n_updates == 0
    with pytest.raises(ValueError, match="kappa"):
        rig.live.configure(kappa=1.5)
    assert rig.live.kappa == 0.95
    rig.live.configure(min_level=0.1, kappa=0.99)
    assert wait_for(lambda: rig.live.snapshot().decision == "banana/fake", timeout=10)
    assert rig.live.snapshot().kappa == 0.99


def test_after_a_grasp_the_default_gate_tells_the_empty_gripper_from_an_object(make_rig, model):
    """The default gate learns the empty probe at HOME and PRE-GRASP during a recorded
    grasp; afterwards, with nothing placed, neither pose updates the belief, while an
    object held at the probe still is classified."""
    from spectrogui.core.model.bayes import PresenceGate

    rig = make_rig(record=True)
    assert isinstance(rig.live.gate, PresenceGate)
    rig.calibrate()
    rig.live.set_model(model)
    rig.world.place(None)
    rig.world.tcp_pose = rig.world.HOME
    rig.grasp("banana/real")
    assert wait_for(lambda: rig.live.snapshot().decision == "banana/real", timeout=5)
    assert {"HOME", "PRE_GRASP"} <= set(rig.live.gate.signatures)
    rig.world.place(None)
    for pose in (rig.world.HOME, rig.world.PRE_GRASP):
        rig.world.tcp_pose = pose
        rig.live.on_trial_start()
        seen = rig.live.snapshot().out_of_view
        assert wait_for(lambda: rig.live.snapshot().out_of_view > seen + 20, timeout=10)
        snap = rig.live.snapshot()
        assert snap.n_updates == 0 and snap.decision is None and not snap.in_view
    rig.world.place("kiwi/real")
    rig.world.tcp_pose = rig.world.GRASP
    rig.world.finger_opening_mm = rig.world.target_object.width_mm
    rig.live.on_trial_start()
    assert wait_for(lambda: rig.live.snapshot().decision == "kiwi/real", timeout=10)
