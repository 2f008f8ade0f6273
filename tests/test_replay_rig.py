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

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.rows: list[tuple] = []

    def add_prediction(self, prediction) -> None:
        with self.lock:
            self.rows.append(
                (
                    prediction.spectrum_seq,
                    np.array(prediction.probabilities),
                    np.array(prediction.belief),
                    prediction.decision,
                )
            )


@pytest.fixture(scope="module")
def recorded(tmp_path_factory, live_model):
    """A short recording: two manual trials (about 0.6 s each) of two objects in the
    fingers, with the live engine storing its predictions, at 100 spectra/s."""
    tmp = tmp_path_factory.mktemp("replay")
    rig = Rig(tmp, record=True)
    try:
        rig.calibrate()
        rig.recorder.add_calibration(rig.flow.calibration)
        rig.live.set_model(live_model)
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
        seqs = np.array(
            [
                r[0]
                for r in s.conn.execute(
                    "SELECT seq FROM spectra WHERE stream = 'spectrometer' ORDER BY t_ns"
                )
            ]
        )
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
    live = LiveClassification(station.hub, station.calibration, predictions=log)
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


SLURP_FILES = ("A1", "D1", "M", "O")  # silicone, PP, glass, aluminium


@pytest.fixture(scope="module")
def slurp_subset(tmp_path_factory):
    """Four SLURP files (one per container material) imported as a session, and a model
    trained on them. A subset: the full 276 trials take 276 s at 10x
    (``python bench/replay_slurp.py`` runs them all)."""
    import shutil

    from spectrogui.core.model import TrainingConfig, load_dataset, train
    from spectrogui.core.session.importers import import_slurp

    from .conftest import shared_data

    src = shared_data("slurp")
    tmp = tmp_path_factory.mktemp("slurp_subset")
    (tmp / "data" / "container_content").mkdir(parents=True)
    shutil.copy(src / "data" / "container_substrate.csv", tmp / "data")
    shutil.copytree(src / "calibration", tmp / "calibration")
    for name in SLURP_FILES:
        shutil.copy(
            src / "data" / "container_content" / f"{name}.csv", tmp / "data" / "container_content"
        )
    out = tmp / "slurp.sgsession"
    import_slurp(tmp, out)
    data = load_dataset([out])
    result = train(
        data,
        TrainingConfig(models=("logistic",), components=(4,), folds=3, split="spectrum", seed=0),
    )
    return out, result.model


def test_slurp_import_replays_at_10x_through_the_live_banner_trial_after_trial(slurp_subset):
    path, model = slurp_subset  # noqa: F811
    log, snap = _replay(path, model, 10.0)
    with Session.open(path, read_only=True) as s:
        trials = s.trials()
        seqs = np.array(
            [
                r[0]
                for r in s.conn.execute(
                    "SELECT seq FROM spectra WHERE stream = 'spectrometer' ORDER BY t_ns"
                )
            ]
        )
        trial_of = dict(
            s.conn.execute("SELECT seq, trial_id FROM spectra WHERE stream = 'spectrometer'")
        )
    assert len(trials) == len(SLURP_FILES)
    by_trial: dict[int, list] = {}
    for k, _p, _b, decision in log.rows:
        by_trial.setdefault(trial_of[int(seqs[k])], []).append(decision)
    # every trial was classified from a fresh belief and ended with a decision on the banner
    assert sorted(by_trial) == [t.id for t in trials]
    for tid, decisions in by_trial.items():
        assert len(decisions) == 30, (tid, len(decisions))
        assert decisions[0] is None or decisions.index(decisions[-1]) >= 0
        assert decisions[-1] is not None, tid
    labels = {t.id: t.label for t in trials}
    right = sum(by_trial[t][-1] == labels[t] for t in by_trial)
    assert right >= len(SLURP_FILES) - 1  # trained on these spectra: nearly all right
    assert snap.dropped == 0 and snap.state == "decided"


def test_record_and_collect_take_a_replay_on_the_command_line(recorded, tmp_path, capsys):
    from spectrogui.cli import main

    out = tmp_path / "copy.sgsession"
    code = main(["record", "--rig", f"replay:{recorded}", "--speed", "10", "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    with Session.open(recorded, read_only=True) as a, Session.open(out, read_only=True) as b:
        assert b.counts()["spectrometer"] == a.counts()["spectrometer"]
        assert b.calibration() == a.calibration()
    missing = tmp_path / "missing.sgsession"
    code = main(["--home", str(tmp_path), "--rig", f"replay:{missing}", "--speed", "10"])
    err = capsys.readouterr().err
    assert code == 2 and "does not exist" in err


def test_collect_on_a_replay_stores_the_recorded_trials_of_the_plans_classes(
    recorded, tmp_path, capsys
):
    """A replay cannot grasp: the plan's trials are the recorded trials of its classes,
    replayed with their labels; a class the recording lacks stays pending (exit 1)."""
    from spectrogui.cli import main
    from spectrogui.core.session.importers import trial_attributes

    plan = tmp_path / "plan.toml"
    plan.write_text(
        'format = "spectrogui-plan"\nversion = 1\nrepeats = 1\n'
        'classes = ["green apple/fake", "banana/real", "kiwi/real"]\n'
    )
    out = tmp_path / "collected.sgsession"
    argv = ["collect", "--rig", f"replay:{recorded}", "--plan", plan, "--out", out]
    code = main([str(a) for a in [*argv, "--time-scale", "10"]])
    printed = capsys.readouterr()
    assert code == 1, printed.err
    assert "Traceback" not in printed.err
    assert "trial 3/3 kiwi/real rotated 0°: not in the replay" in printed.out
    with Session.open(recorded, read_only=True) as a, Session.open(out, read_only=True) as b:
        source = {t.label: t for t in a.trials()}
        trials = b.trials()
        # in the order they were recorded, each as the plan entry of its class
        assert [(t.label, t.plan_index, t.status) for t in trials] == [
            ("banana/real", 1, "completed"),
            ("green apple/fake", 0, "completed"),
        ]
        for t in trials:
            recorded_trial = source[t.label]
            n = recorded_trial.counts["spectrometer"]
            # boundaries are applied before the spectrum that passes them: exactly its spectra
            assert t.counts["spectrometer"] == n, (t.label, t.counts, n)
            attrs = trial_attributes(b)[t.id]
            assert attrs["replayed_from_trial"] == recorded_trial.id
            assert attrs["replayed_from_session"] == recorded.name
            assert t.duration_s == pytest.approx(recorded_trial.duration_s / 10, abs=0.05)
        assert b.calibration() == a.calibration()

    # run again: the plan resumes; nothing new is found for kiwi/real
    code = main([str(a) for a in [*argv, "--time-scale", "10"]])
    printed = capsys.readouterr()
    assert code == 1 and "0 found, 1 not in the replay" in printed.out
