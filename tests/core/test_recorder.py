"""The recorder against a live simulated hub, and the ``spectrogui record`` command."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from spectrogui.core.acquisition.hub import (
    ARM,
    ENDOSCOPE,
    GRIPPER,
    SCENE,
    SPECTRUM,
    AcquisitionHub,
)
from spectrogui.core.session import Session, SessionError
from spectrogui.core.session.recorder import Recorder, RecorderError, RecordingStats
from spectrogui.devices.sim import build_sim_rig

from ..waiting import wait_for

STREAMS = (SPECTRUM, SCENE, ENDOSCOPE, GRIPPER, ARM)


class Collector:
    """A second subscriber: what the hub delivered, with the time it arrived here."""

    def __init__(self) -> None:
        self.samples = {s: [] for s in STREAMS}
        self.lock = threading.Lock()

    def __call__(self, sample) -> None:
        with self.lock:
            self.samples[sample.stream].append(sample)

    def of(self, stream):
        with self.lock:
            return list(self.samples[stream])


@pytest.fixture
def hub():
    h = AcquisitionHub(build_sim_rig(seed=3, spectrometer_rate_hz=400.0))
    h.configure_spectrometer(integration_time_ms=1.0)
    yield h
    h.stop()


@pytest.fixture
def session(tmp_path):
    s = Session.create(tmp_path / "rec.sgsession")
    yield s
    s.close()


@pytest.fixture
def collector(hub):
    c = Collector()
    sub = hub.subscribe(c)
    yield c
    sub.close()


def spectra_rows(session):
    """(seq, t_ns, trial_id, phase) of every spectrum in the file, in insertion order."""
    return session.conn.execute(
        "SELECT seq, t_ns, trial_id, phase FROM spectra ORDER BY id"
    ).fetchall()


def test_every_spectrum_is_in_the_file_once_in_order_with_its_trial_and_phase(
    hub, session, collector
):
    rec = Recorder(hub, session)
    rec.start()
    hub.start()
    assert wait_for(lambda: rec.committed[SPECTRUM] > 50)  # some spectra before the trial
    rec.mark_phase("HOME")
    tid = rec.start_trial("kiwi/real", object_id="kiwi-2", rotation_deg=20, plan_index=7)
    assert rec.trial_id == tid and rec.trial_open
    time.sleep(0.6)
    rec.phase = "CLOSE"
    rec.add_event("operator", "fingers closing")
    time.sleep(0.6)
    rec.stop_trial("completed")
    assert not rec.trial_open and rec.trial_id is None
    time.sleep(0.3)  # and some after it
    hub.stop()
    assert rec.stop() is True
    assert not rec.running

    delivered = collector.of(SPECTRUM)
    rows = spectra_rows(session)
    # Exactly once, in order: the same (seq, t_ns) sequence the hub delivered.
    assert [(r[0], r[1]) for r in rows] == [(s.seq, s.t_ns) for s in delivered]
    assert rec.received[SPECTRUM] == rec.committed[SPECTRUM] == len(delivered)
    # The trial holds exactly the spectra that arrived between its start and stop.
    trial = session.trial(tid)
    assert (trial.label, trial.object_id, trial.rotation_deg, trial.plan_index, trial.status) == (
        "kiwi/real",
        "kiwi-2",
        20.0,
        7,
        "completed",
    )
    inside = [s for s in delivered if trial.start_ns <= s.t_ns < trial.stop_ns]
    assert len(inside) > 100
    assert [(r[0], r[1]) for r in rows if r[2] == tid] == [(s.seq, s.t_ns) for s in inside]
    assert all(r[2] is None for r in rows if not trial.start_ns <= r[1] < trial.stop_ns)
    assert sum(r[2] is None for r in rows) > 50
    # Raw counts stored as given.
    table = session.spectra(tid)
    assert table.counts.dtype == np.float64
    np.testing.assert_array_equal(table.counts, np.stack([s.data.counts for s in inside]))
    np.testing.assert_array_equal(table.t_ns, [s.t_ns for s in inside])
    # Phases: HOME from the trial's start (set before it), CLOSE from the mark on.
    phases = session.phases(tid)
    assert [p for p, _ in phases] == ["HOME", "CLOSE"] and phases[0][1] == trial.start_ns
    t_close = phases[1][1]
    assert all(r[3] == ("CLOSE" if r[1] >= t_close else "HOME") for r in rows if r[2] == tid)
    # (a camera losing a frame to a host stall adds a "samples lost" warning: not ours)
    assert [e[1:] for e in session.events(tid) if "samples lost" not in e[3]] == [
        ("operator", "", "fingers closing")
    ]
    # The file says what the recorder committed, and the streams are declared.
    assert session.recorder_progress()[SPECTRUM] == len(delivered)
    streams = session.streams()
    assert streams[SPECTRUM]["kind"] == "spectrum"
    np.testing.assert_array_equal(session.wavelengths(), hub.wavelengths)
    assert streams[SPECTRUM]["identity"]["serial"] == hub.rig.spectrometer.identity.serial
    assert streams[SCENE]["kind"] == "frame" and streams[ARM]["kind"] == "arm"
    # Batched, not one commit per sample. A commit waits at least a quarter of the commit
    # interval after its oldest sample arrived (62 ms: 6 spectra at 100 Hz), or takes in
    # what arrived during a slow commit before it, so even a loaded machine that commits
    # early stays above 4 spectra a commit (14.7 measured beside a busy loop, 20+ idle).
    assert rec.stats().commits < len(delivered) / 4


def test_the_hub_stopping_before_the_recorder_keeps_the_device_identities(hub, session):
    rec = Recorder(hub, session)
    rec.start()
    hub.start()
    serial = hub.rig.spectrometer.identity.serial
    assert wait_for(lambda: (session.streams()[SPECTRUM]["identity"] or {}).get("serial") == serial)
    hub.stop()  # the devices close: their identities are gone from the hub
    time.sleep(1.2)  # the writer checks the devices every 0.5 s meanwhile
    assert rec.stop()
    assert session.streams()[SPECTRUM]["identity"]["serial"] == serial


def test_frames_are_decimated_to_the_rate_and_decode_to_the_picture(hub, session, collector):
    rec = Recorder(hub, session, frame_rate_hz={SCENE: 5.0, ENDOSCOPE: 10.0}, jpeg_quality=90)
    rec.start()
    tid = rec.start_trial("green apple/real")
    hub.start()
    time.sleep(2.5)
    hub.stop()
    rec.stop_trial()
    assert rec.stop()
    trial = session.trial(tid)
    duration = trial.duration_s
    for stream, hz in ((SCENE, 5.0), (ENDOSCOPE, 10.0)):
        delivered = collector.of(stream)
        stored = session.frame_index(tid, stream)
        # Decimated to the configured rate: never above it, and no frame skipped once one
        # was due (a frame arriving a period or more after the last stored one is stored),
        # however many the camera delivered; the skipped frames counted, not lost.
        assert len(stored) <= hz * duration + 2, (stream, len(stored), duration)
        period_ns = int(1e9 / hz)
        stored_t = [t for _, t in stored]
        arrived = {f.t_ns for f in delivered}
        assert set(stored_t) <= arrived
        for a, b in zip(stored_t, stored_t[1:]):
            overdue = [t for t in arrived if a + period_ns <= t < b]
            assert not overdue, (stream, a, b, overdue)
        assert len(stored) >= 3
        assert len(delivered) > 2 * len(stored)
        assert (
            rec.committed[stream] + rec.decimated[stream] == rec.received[stream] == len(delivered)
        )
        gaps = np.diff([t for _, t in stored]) / 1e9
        assert gaps.min() >= 0.45 / hz  # no bursts
    # Decodable to the right size, and the colours are the camera's (RGB in, RGB out).
    by_t = {s.t_ns: s.data.image for s in collector.of(ENDOSCOPE)}
    for frame_id, t_ns in session.frame_index(tid, ENDOSCOPE)[:5]:
        image = session.frame_image(frame_id)
        original = by_t[t_ns]
        assert image.shape == original.shape == (480, 640, 3)
        assert np.abs(image.reshape(-1, 3).mean(0) - original.reshape(-1, 3).mean(0)).max() < 3
        assert np.abs(image.astype(int) - original).mean() < 6
    assert rec.queue_depth == 0


def test_gripper_and_arm_states_are_recorded_every_sample(hub, session, collector):
    rec = Recorder(hub, session)
    rec.start()
    tid = rec.start_trial("kiwi/fake")
    hub.start()
    assert wait_for(lambda: rec.committed[ARM] >= 20 and rec.committed[GRIPPER] >= 20)
    hub.stop()
    rec.stop_trial()
    rec.stop()
    grip = session.gripper_states(tid)
    arm = session.arm_states(tid)
    assert grip["t_ns"].tolist() == [s.t_ns for s in collector.of(GRIPPER)]
    assert arm["t_ns"].tolist() == [s.t_ns for s in collector.of(ARM)]
    last_grip = collector.of(GRIPPER)[-1].data
    assert grip["position_mm"][-1] == pytest.approx(last_grip.position_mm)
    last_arm = collector.of(ARM)[-1].data
    assert arm["z"][-1] == pytest.approx(last_arm.tcp_pose[2])
    joints = session.conn.execute(
        "SELECT joints FROM arm_states ORDER BY id DESC LIMIT 1"
    ).fetchone()[0]
    np.testing.assert_allclose(np.frombuffer(joints, "<f8"), last_arm.joints)


def test_a_second_reader_sees_data_while_the_recording_goes_on(hub, session, collector):
    """Commits come on the recorder's timer (every 250 ms), not only at stop: a second reader
    sees each newly arrived sample while the trial is still open. (How soon, in ms, is
    bench/recording.py's figure.)"""
    rec = Recorder(hub, session, commit_interval_s=0.25)
    rec.start()
    rec.start_trial("kiwi/real")
    hub.start()
    reader = Session.open(session.path, read_only=True)
    seen = []
    try:
        assert wait_for(lambda: rec.committed[SPECTRUM] > 0)
        for _ in range(4):
            if seen:  # a sample newer than any the reader saw so far
                assert wait_for(lambda: collector.of(SPECTRUM)[-1].seq > seen[-1])
            target = collector.of(SPECTRUM)[-1].seq  # arrived by now

            def visible(target=target) -> bool:
                top = reader.conn.execute("SELECT max(seq) FROM spectra").fetchone()[0]
                return top is not None and top >= target

            assert wait_for(visible, timeout=10)
            seen.append(reader.conn.execute("SELECT max(seq) FROM spectra").fetchone()[0])
            assert rec.running and rec.trial_open  # nobody stopped or flushed it
        assert reader.trials()[-1].status == "interrupted"  # still running, reads as open
    finally:
        reader.close()
        hub.stop()
        rec.stop()
    assert seen == sorted(seen) and len(set(seen)) == len(seen), seen


def test_stop_flushes_everything_and_aborts_an_open_trial(hub, session):
    rec = Recorder(hub, session, commit_interval_s=60.0)  # nothing commits on the timer
    rec.start()
    tid = rec.start_trial("kiwi/real")
    hub.start()
    assert wait_for(lambda: rec.received[SPECTRUM] > 200)
    hub.stop()
    reader = Session.open(session.path, read_only=True)
    try:
        assert reader.counts().get(SPECTRUM, 0) == 0  # all of it still in memory
        assert rec.queue_depth > 200
        assert rec.stop() is True
        counts = reader.counts(tid)
        trial = reader.trial(tid)
    finally:
        reader.close()
    received = rec.received
    for stream in STREAMS:
        assert counts.get(stream, 0) == received[stream] - rec.decimated[stream]
    assert rec.queue_depth == 0
    assert (trial.status, trial.reason) == ("aborted", "recording stopped")
    with pytest.raises(RecorderError):
        rec.start_trial("again")


def test_a_full_disk_stops_recording_into_the_file_and_keeps_what_is_committed(hub, session):
    rec = Recorder(hub, session, retry_interval_s=0.05)
    rec.start()
    tid = rec.start_trial("kiwi/real")
    hub.start()
    assert wait_for(lambda: rec.committed[SPECTRUM] > 0)
    pages = session.conn.execute("PRAGMA page_count").fetchone()[0]
    session.conn.execute(f"PRAGMA max_page_count = {pages + 2}")  # the "disk" fills
    assert wait_for(lambda: rec.disk_full)
    assert "is full" in rec.disk_full and "everything committed is kept" in rec.disk_full
    committed = dict(rec.committed)
    time.sleep(0.5)
    st = rec.stats()
    assert isinstance(st, RecordingStats) and st.disk_full == rec.disk_full
    assert st.queue_depth == 0 and rec.received == st.received  # nothing piles up in memory
    assert sum(st.dropped.values()) > 0
    hub.stop()
    session.conn.execute("PRAGMA max_page_count = 1073741823")  # space freed: the stop fits
    assert rec.stop(timeout_s=5) is False
    for stream in STREAMS:
        assert session.counts(tid).get(stream, 0) >= committed.get(stream, 0)
    assert session.trial(tid).status == "failed"
    assert "is full" in session.trial(tid).reason


def test_writes_failing_for_long_keep_at_most_max_pending_bytes_in_memory(hub, tmp_path):
    session = Session.create(tmp_path / "ro.sgsession")
    rec = Recorder(hub, session, retry_interval_s=0.05, max_pending_bytes=200_000)
    rec.start()
    session.conn.execute("PRAGMA query_only=1")  # every write fails, not for lack of space
    hub.start()
    assert wait_for(lambda: rec.disk_full)
    assert "keeps failing" in rec.disk_full and "MB wait in memory" in rec.disk_full
    hub.stop()
    assert rec.stop(timeout_s=1) is False
    assert rec.queue_depth == 0
    session.conn.execute("PRAGMA query_only=0")
    session.close()


def test_a_closed_file_is_reported_and_stop_returns_without_hanging(hub, tmp_path):
    session = Session.create(tmp_path / "gone.sgsession")
    rec = Recorder(hub, session, retry_interval_s=0.05)
    rec.start()
    session.conn.close()  # the file is gone from under the recorder
    hub.start()
    assert wait_for(lambda: rec.failing)
    assert "closed" in rec.last_error
    hub.stop()
    t0 = time.monotonic()
    assert rec.stop(timeout_s=0.5) is False
    assert time.monotonic() - t0 < 5
    assert not rec.running
    assert rec.queue_depth == sum(rec.received.values()) - sum(rec.decimated.values()) > 0


def test_a_read_only_session_is_refused_with_one_clear_line(hub, session):
    ro = Session.open(session.path, read_only=True)
    try:
        with pytest.raises(SessionError, match="read-only"):
            Recorder(hub, ro).start()
    finally:
        ro.close()


def test_controls_need_a_running_recorder_and_one_trial_at_a_time(hub, session):
    rec = Recorder(hub, session)
    with pytest.raises(RecorderError, match="not recording"):
        rec.start_trial("x")
    rec.start()
    try:
        with pytest.raises(RecorderError, match="no trial"):
            rec.stop_trial()
        rec.start_trial("x")
        with pytest.raises(RecorderError, match="already open"):
            rec.start_trial("y")
        with pytest.raises(ValueError):
            rec.stop_trial("finished")
        rec.add_calibration({"kind": "test", "dark": [1, 2]})
        rec.stop_trial("failed", "gripper fault")
        t2 = rec.start_trial("y")
    finally:
        rec.stop()
    assert session.calibration() == {"kind": "test", "dark": [1, 2]}
    cal_of = dict(session.conn.execute("SELECT id, calibration_id FROM trials"))
    assert cal_of[t2] is not None and cal_of[t2 - 1] is None
    assert [(t.status, t.reason) for t in session.trials()] == [
        ("failed", "gripper fault"),
        ("aborted", "recording stopped"),
    ]


# -- the ``spectrogui record`` command -------------------------------------------------------------
def spectrogui_process(*args, timeout=60):
    """``spectrogui ARGS`` as a child process (where the process boundary matters; the
    ``run_cli`` fixture runs a command in this process)."""
    env = dict(os.environ, QT_QPA_PLATFORM="offscreen")
    return subprocess.run(
        [sys.executable, "-m", "spectrogui", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
    )


def test_record_command_writes_a_trial_and_appends_the_next(tmp_path, run_cli):
    out = tmp_path / "cli.sgsession"
    first = spectrogui_process(
        "record", "--sim", "--seconds", "1", "--out", str(out), "--rate", "300"
    )
    assert first.returncode == 0, first.stderr
    lines = first.stdout.splitlines()
    committed = [ln for ln in lines if ln.startswith("committed ")]
    assert committed and committed[-1].split()[1].startswith("spectrometer=")
    assert "trial 1 (green apple/real) completed" in lines[-1]
    assert "spectra committed" in first.stderr and "Traceback" not in first.stderr
    second = run_cli(  # in-process: appending needs no second process
        "record",
        "--sim",
        "--seconds",
        "1",
        "--out",
        str(out),
        "--label",
        "kiwi/fake",
        "--frame-rate",
        "5",
    )
    assert second.returncode == 0, second.stderr
    with Session.open(out, read_only=True) as s:
        t1, t2 = s.trials()
        assert (t1.label, t1.status, t2.label, t2.status) == (
            "green apple/real",
            "completed",
            "kiwi/fake",
            "completed",
        )
        last = dict(p.split("=") for p in committed[-1].split()[1:])
        assert t1.counts[SPECTRUM] == int(last[SPECTRUM]) > 200
        assert t2.counts[SCENE] <= 7 and t2.counts[GRIPPER] > 20
        # The second run measured the kiwi/fake the label names, not the apple.
        a, b = s.spectra(t1.id).counts.mean(0), s.spectra(t2.id).counts.mean(0)
        assert np.abs(a - b).max() > 1000


def test_record_command_refuses_bad_input_with_one_line(tmp_path, run_cli):
    out = tmp_path / "x.sgsession"
    no_sim = run_cli("record", "--seconds", "1", "--out", str(out))
    assert no_sim.returncode == 2 and "only the simulated rig" in no_sim.stderr
    bad = run_cli("record", "--sim", "--seconds", "-1", "--out", str(out))
    assert bad.returncode == 2 and "--seconds" in bad.stderr and "Traceback" not in bad.stderr
    assert not out.exists()
    junk = tmp_path / "junk.sgsession"
    junk.write_bytes(b"this is not a session")
    res = run_cli("record", "--sim", "--seconds", "1", "--out", str(junk))
    assert res.returncode == 1 and len(res.stderr.strip().splitlines()) == 1
    assert str(junk) in res.stderr and "Traceback" not in res.stderr
    assert junk.read_bytes() == b"this is not a session"


def test_record_command_stops_cleanly_on_ctrl_c(tmp_path):
    out = tmp_path / "int.sgsession"
    env = dict(os.environ, QT_QPA_PLATFORM="offscreen")
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "spectrogui",
            "record",
            "--sim",
            "--seconds",
            "60",
            "--out",
            str(out),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    try:
        assert proc.stdout.readline().startswith("committed ")
        time.sleep(0.8)
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=30)
    finally:
        proc.kill()
        proc.wait()
    assert proc.returncode == 130, stderr
    assert "aborted" in stdout.splitlines()[-1] and "Traceback" not in stderr
    with Session.open(out, read_only=True) as s:
        (trial,) = s.trials()
        assert trial.status == "aborted" and trial.counts[SPECTRUM] > 0
        assert s.counts() == {k: v for k, v in s.recorder_progress().items() if v}


def test_record_command_imports_no_qt(tmp_path):
    out = tmp_path / "noqt.sgsession"
    code = (
        "import sys; from spectrogui.cli import main; "
        f"rc = main(['record', '--sim', '--seconds', '0.5', '--out', {str(out)!r}]); "
        "assert not [m for m in sys.modules if m.startswith(('PySide6', 'pyqtgraph'))], "
        "'Qt imported'; sys.exit(rc)"
    )
    res = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=60,
        env=dict(os.environ, QT_QPA_PLATFORM="offscreen"),
    )
    assert res.returncode == 0, res.stderr


def test_trials_only_recording_stores_each_trial_with_its_roll_and_nothing_between(
    hub, session, collector
):
    roll_ns = int(0.1e9)
    rec = Recorder(hub, session, trial_roll_s=0.1)
    rec.start()
    hub.start()
    assert wait_for(lambda: len(collector.of(SPECTRUM)) > 200)  # idle before the first trial
    trials = []
    for label in ("kiwi/real", "banana/fake"):
        tid = rec.start_trial(label)
        time.sleep(0.3)
        rec.stop_trial("completed")
        trials.append(tid)
        n = len(collector.of(SPECTRUM))
        assert wait_for(lambda n=n: len(collector.of(SPECTRUM)) > n + 200)  # idle after it
    hub.stop()
    assert rec.stop() is True
    delivered = collector.of(SPECTRUM)
    spans = [(t.start_ns - roll_ns, t.stop_ns + roll_ns) for t in map(session.trial, trials)]
    wanted = [s for s in delivered if any(a <= s.t_ns < b for a, b in spans)]
    rows = spectra_rows(session)
    assert [(r[0], r[1]) for r in rows] == [(s.seq, s.t_ns) for s in wanted]
    # 3 idle stretches of > 200 spectra each (counted, not timed: a loaded machine delivers
    # in bursts), of which only the 0.1 s rolls beside the trials are stored.
    assert len(delivered) - len(rows) > 400, "the idle time is not stored"
    assert rec.between_trials[SPECTRUM] == len(delivered) - len(rows), "counted, not lost"
    assert rec.queue_depth == 0
    for tid in trials:
        assert len(session.spectra(tid)) > 0
