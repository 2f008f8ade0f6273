"""The grasp sequence with the real drivers (ur_rtde, pymodbus) against the protocol
emulators: a full grasp, Stop during CLOSE, and faults from the devices' own protocols."""

from __future__ import annotations

import time

import numpy as np
import pytest

from spectrogui.core.acquisition.hub import AcquisitionHub
from spectrogui.core.grasp.sequence import (
    GraspSequence,
    SequenceConfig,
    SequenceError,
    SequenceState,
)
from spectrogui.core.session import Session
from spectrogui.core.session.recorder import Recorder

pytest.importorskip("rtde_control")

from spectrogui.devices.emulated_rig import build_emulated_rig  # noqa: E402

from ..grasp_checks import TRIAL_PHASES  # noqa: E402
from ..waiting import wait_for  # noqa: E402


@pytest.fixture
def emulated(tmp_path):
    rig = build_emulated_rig(seed=2, spectrometer_rate_hz=100.0, camera_fps=10.0, max_speed_m_s=0.5)
    failures = rig.open_all()
    assert not failures, failures
    hub = AcquisitionHub(rig)
    hub.configure_spectrometer(integration_time_ms=5.0)
    path = tmp_path / "emulated.sgsession"
    session = Session.create(path)
    recorder = Recorder(hub, session, frame_rate_hz=5.0)
    recorder.start()
    hub.start()
    world = rig.extras["sim world"]
    poses = {"HOME": world.HOME, "PRE_GRASP": world.PRE_GRASP, "GRASP": world.GRASP}
    seq = GraspSequence(
        rig.arm,
        rig.gripper,
        recorder=recorder,
        hub=hub,
        config=SequenceConfig(waypoints=poses, speed_m_s=0.5, hold_s=0.3, grip_speed=0.1),
    )
    env = type("Env", (), {})()
    env.rig, env.hub, env.seq, env.recorder, env.path = rig, hub, seq, recorder, path
    yield env
    seq.close()
    hub.stop()
    recorder.stop(timeout_s=20.0)
    session.close()
    rig.close_all()


def test_a_grasp_completes_with_the_real_drivers(emulated):
    emulated.seq.start("kiwi/real", plan_index=0)
    result = emulated.seq.join(60.0)
    assert result is not None and result.status == "completed", result
    emulated.seq.close()
    emulated.hub.stop()
    assert emulated.recorder.stop(timeout_s=20.0)
    s = Session.open(emulated.path, read_only=True)
    try:
        (trial,) = s.trials()
        assert trial.status == "completed"
        assert [n for n, _ in s.phases(trial.id)] == TRIAL_PHASES
        assert len(s.spectra(trial.id)) > 10
        grip = s.gripper_states(trial.id)
        # the Robotiq driver's status, as recorded: the fingers closed onto the 50 mm object
        assert grip["position_mm"].min() < 52.0 and grip["position_mm"].max() > 60.0
        arm = s.arm_states(trial.id)
        assert arm["z"].max() - arm["z"].min() > 0.05, "LIFT and LOWER are in the arm states"
    finally:
        s.close()


def test_stop_during_close_halts_the_arm_keeps_the_trial_and_locks_motion(emulated):
    seq, arm = emulated.seq, emulated.rig.arm
    seq.start("lemon/fake", plan_index=0)
    assert wait_for(lambda: seq.phase == "CLOSE", timeout=60.0), seq.phase
    time.sleep(0.2)
    assert seq.abort()
    result = seq.join(10.0)
    assert result.status == "aborted" and result.phase == "CLOSE"
    assert seq.state is SequenceState.ABORTED and seq.needs_confirmation
    pose = arm.state().tcp_pose.copy()
    time.sleep(0.5)
    assert np.allclose(arm.state().tcp_pose[:3], pose[:3], atol=1e-4), "the arm moved"
    assert not arm.state().moving
    with pytest.raises(SequenceError, match="operator must confirm"):
        seq.start("lemon/fake", plan_index=0)
    seq.confirm_after_abort()
    emulated.rig.gripper.open_fingers(speed=1.0)
    seq.close()
    emulated.hub.stop()
    assert emulated.recorder.stop(timeout_s=20.0)
    s = Session.open(emulated.path, read_only=True)
    try:
        (trial,) = s.trials()
        assert (trial.status, trial.reason) == ("aborted", "stopped by the operator")
        assert len(s.spectra(trial.id)) > 0
    finally:
        s.close()


def test_stop_during_a_move_stops_the_arm_where_it_is(emulated):
    seq, arm = emulated.seq, emulated.rig.arm
    seq.start("pear/real", plan_index=0)
    assert wait_for(lambda: seq.phase == "PRE_GRASP" and arm.state().moving, timeout=30.0)
    time.sleep(0.1)
    seq.abort()
    assert seq.join(10.0).status == "aborted"
    assert wait_for(lambda: not arm.state().moving, timeout=2.0)
    time.sleep(0.1)
    pose = arm.state().tcp_pose.copy()
    target = emulated.rig.extras["sim world"].PRE_GRASP
    time.sleep(0.4)
    assert np.allclose(arm.state().tcp_pose[:3], pose[:3], atol=1e-4)
    assert np.linalg.norm(pose[:3] - np.asarray(target)[:3]) > 0.005, "it reached the target"


def test_gripper_fault_and_protective_stop_from_the_emulators_fail_the_trial(emulated):
    seq = emulated.seq
    gripper_emu = emulated.rig.extras["gripper emulator"]
    arm_emu = emulated.rig.extras["arm emulator"]
    seq.start("plum/real", plan_index=0)
    assert wait_for(lambda: seq.phase == "CLOSE", timeout=60.0)
    gripper_emu.inject_fault(0x0E)
    result = seq.join(10.0)
    assert result.status == "failed" and result.phase == "CLOSE"
    assert "0x0E" in result.reason.upper() or "fault" in result.reason.lower(), result.reason
    gripper_emu.clear()
    emulated.rig.gripper.clear_fault()
    seq.confirm_after_abort()
    seq.start("plum/real", plan_index=0)
    assert wait_for(lambda: seq.phase == "LIFT", timeout=60.0)
    arm_emu.protective_stop()
    result = seq.join(10.0)
    assert result.status == "failed" and "protective stop" in result.reason, result.reason


def test_an_object_slipping_out_of_the_robotiq_fails_the_trial_during_lift(emulated):
    """gOBJ leaves 2 (object gripped) when the object slips: the sequence sees it through
    the Modbus driver and fails the trial in the phase it happened."""
    seq = emulated.seq
    gripper_emu = emulated.rig.extras["gripper emulator"]
    seq.start("pear/real", plan_index=0)
    assert wait_for(lambda: seq.phase == "LIFT", timeout=60.0)
    gripper_emu.slip()
    result = seq.join(10.0)
    assert result.status == "failed" and result.phase == "LIFT", result
    assert "slipped out of the fingers" in result.reason
    assert gripper_emu.state.object != 2
