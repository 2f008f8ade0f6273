"""A plan run on the simulated rig with no window: it advances by itself as grasps end."""

from __future__ import annotations

import time

import pytest

from spectrogui.core.acquisition.hub import AcquisitionHub
from spectrogui.core.grasp.plan import Plan
from spectrogui.core.grasp.plan_run import PlanRun
from spectrogui.core.grasp.sequence import SequenceConfig, SequenceState
from spectrogui.core.session import Session
from spectrogui.core.session.recording import RecordingControl
from spectrogui.devices.sim import build_sim_rig

FAST = SequenceConfig(speed_m_s=1.0, grip_speed=1.0, hold_s=0.1)


@pytest.fixture
def rig_run(tmp_path):
    """A plan of 2 kiwis and 1 banana recording into a session; nothing polls it."""
    rig = build_sim_rig(seed=3, spectrometer_rate_hz=150.0, camera_fps=10.0)
    hub = AcquisitionHub(rig)
    recording = RecordingControl(hub, frame_rate_hz=1.0)
    path = tmp_path / "run.sgsession"
    recording.start(path)
    hub.start()
    plan = Plan(("kiwi/real", "banana/fake"), repeats=2, order="interleaved")
    run = PlanRun(plan, recording, rig.arm, rig.gripper, hub, config=FAST, place=rig.world.place)
    yield run, recording, path
    run.close()
    recording.shutdown()
    hub.stop()
    rig.close_all()


def test_a_trial_that_ends_is_settled_by_core_with_nothing_polling(rig_run):
    run, _recording, _path = rig_run
    run.confirm_first_motion()
    before = run.version
    first = run.start_current()
    assert run.version > before and run.status[first.index] == "running"
    deadline = time.monotonic() + 30
    while run.sequence.result is None and time.monotonic() < deadline:
        time.sleep(0.02)  # only the sequence is watched: not the run, no snapshot
    assert run.sequence.result is not None, "the grasp did not end within 30 s"
    deadline = time.monotonic() + 10
    while run.status[first.index] == "running" and time.monotonic() < deadline:
        time.sleep(0.005)
    assert run.status[first.index] == "completed"
    assert run.done == 1 and run.current.index == 1 and run.current.label == "banana/fake"
    assert run.durations and run.last_result.status == "completed"
    assert "Swap the object" in run.prompt()


def test_headless_callers_wait_for_each_trial_and_the_plan_completes(rig_run):
    run, recording, path = rig_run
    run.confirm_first_motion()
    seen_versions = [run.version]
    for _ in range(run.total - 1):
        entry = run.start_current()
        result = run.wait(30.0)
        assert result is not None and result.status == "completed", result
        assert run.status[entry.index] == "completed"
        seen_versions.append(run.version)
    entry = run.current
    run.start_current()
    deadline = time.monotonic() + 20
    while run.sequence.phase != "LIFT" and time.monotonic() < deadline:
        time.sleep(0.005)
    run.abort("stopped to test")  # once its trial records: it is kept, "aborted"
    result = run.wait(30.0)
    assert result.status == "aborted" and run.status[entry.index] == "aborted"
    snap = run.snapshot()
    assert snap.needs_attention and snap.state is SequenceState.ABORTED
    assert snap.trials_ended == run.total and snap.current == entry
    run.skip("the banana was bruised")
    assert run.finished and run.snapshot().finished
    assert seen_versions == sorted(set(seen_versions)), "every trial moved the version"
    recording.stop()
    deadline = time.monotonic() + 20
    while recording.stopping and time.monotonic() < deadline:
        time.sleep(0.02)
    session = Session.open(path, read_only=True)
    try:
        assert [t.status for t in session.trials()] == ["completed"] * 3 + ["aborted"]
    finally:
        session.close()


def test_the_snapshot_version_stays_put_while_nothing_changes(rig_run):
    run, _recording, _path = rig_run
    idle = run.snapshot()
    time.sleep(0.2)  # spectra and frames stream on; the plan does not change
    assert run.snapshot() == idle
    run.confirm_first_motion()
    assert run.snapshot().version > idle.version and run.snapshot().confirmed
    run.start_current()
    phases = set()
    last = run.snapshot()
    while last.running or last.current_status == "running":
        snap = run.snapshot()
        if snap.version == last.version:
            assert snap == last, "the same version showed something else"
        phases.add(snap.phase)
        last = snap
        time.sleep(0.002)
    assert {"HOME", "GRASP", "CLOSE", "HOLD", "RELEASE"} <= phases
