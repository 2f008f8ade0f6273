"""The grasp sequence on the simulated rig: phases, snapshots, trial window, abort, faults."""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import pytest

from spectrogui.core.acquisition.hub import AcquisitionHub
from spectrogui.core.grasp.plan import Plan, entry_status, next_entry, skip_entry
from spectrogui.core.grasp.sequence import (
    GraspSequence,
    SequenceConfig,
    SequenceError,
    SequenceState,
)
from spectrogui.core.session import Session
from spectrogui.core.session.recorder import Recorder
from spectrogui.devices.sim import build_sim_rig

from ..grasp_checks import check_grasp_trials
from ..waiting import wait_for

FAST = dict(speed_m_s=1.0, grip_speed=1.0, hold_s=0.1)
#: Simulated arm and fingers this many times faster than commanded, where a test does not
#: act in the middle of a move (a grasp then takes about 0.5 s instead of 2 s).
QUICK = 4.0


class Env:
    """A simulated rig, hub, session and recorder, stopped in the right order."""

    def __init__(self, path, *, time_scale: float = 1.0, **config) -> None:
        self.path = path
        self.rig = build_sim_rig(
            seed=5,
            spectrometer_rate_hz=150.0,
            camera_fps=10.0,
            gripper_activation_s=0.05,
            time_scale=time_scale,
        )
        self.world = self.rig.world
        self.hub = AcquisitionHub(self.rig)
        self.hub.configure_spectrometer(integration_time_ms=5.0)
        self.session = Session.create(path)
        self.recorder = Recorder(self.hub, self.session, frame_rate_hz=None)
        self.recorder.start()
        self.hub.start()
        # Both cameras streaming before the first grasp marks their frames (the first
        # frames take a while on a loaded machine).
        assert wait_for(lambda: all(self.hub.latest(c) is not None for c in ("scene", "endoscope")))
        self.changes = []
        self.seq = GraspSequence(
            self.rig.arm,
            self.rig.gripper,
            recorder=self.recorder,
            hub=self.hub,
            config=SequenceConfig(**{**FAST, **config}),
            on_change=lambda s, m: self.changes.append((s, m, self.seq.next_action)),
        )

    def run(self, label, **kw):
        self.world.place(label)
        self.seq.start(label, **kw)
        result = self.seq.join(30.0)
        assert result is not None, "the grasp did not end within 30 s"
        return result

    def finish(self):
        """Stop everything and return the session reopened read-only."""
        self.seq.close()
        self.hub.stop()
        assert self.recorder.stop(timeout_s=20.0)
        self.session.close()
        return Session.open(self.path, read_only=True)

    def close(self):
        self.seq.close()
        self.hub.stop()
        self.recorder.stop(timeout_s=5.0)
        try:
            self.session.close()
        except Exception:
            pass


@pytest.fixture
def env(tmp_path):
    e = Env(tmp_path / "seq.sgsession", time_scale=QUICK)
    yield e
    e.close()


PLAN = Plan.from_dict(
    {
        "repeats": 2,
        "rotation_step_deg": 20,
        "order": "by_class",
        "classes": [
            {"id": "kiwi/real", "object_id": "kiwi-1"},
            {"id": "banana/fake", "object_id": "banana-9"},
        ],
    }
)


def test_a_2x2_plan_gives_4_completed_trials_with_phases_snapshots_and_spectra_in_window(env):
    for entry in PLAN.entries:
        result = env.run(
            entry.label,
            object_id=entry.object_id,
            rotation_deg=entry.rotation_deg,
            plan_index=entry.index,
        )
        assert result.status == "completed", result.reason
        assert env.seq.state is SequenceState.COMPLETED
        assert set(result.snapshots) == {"PRE_GRASP", "GRASP"}
    s = env.finish()
    try:
        trials = s.trials()
        assert [(t.label, t.object_id, t.rotation_deg, t.plan_index, t.status) for t in trials] == [
            ("kiwi/real", "kiwi-1", 0.0, 0, "completed"),
            ("kiwi/real", "kiwi-1", 20.0, 1, "completed"),
            ("banana/fake", "banana-9", 0.0, 2, "completed"),
            ("banana/fake", "banana-9", 20.0, 3, "completed"),
        ]
        assert next_entry(s, PLAN) is None
        check_grasp_trials(s, trials)
    finally:
        s.close()


@pytest.fixture
def slow_env(tmp_path):
    """Slow fingers (CLOSE lasts about a second) and a 1 s HOLD: room to act mid-phase."""
    e = Env(tmp_path / "slow.sgsession", grip_speed=0.05, hold_s=1.0)
    yield e
    e.close()


def test_abort_during_close_stops_the_arm_keeps_the_data_and_waits_for_the_operator(slow_env):
    env = slow_env
    env.world.place("kiwi/real")
    env.seq.start("kiwi/real", plan_index=0)
    assert wait_for(lambda: env.seq.phase == "CLOSE", 15)
    time.sleep(0.03)
    opening_before = env.rig.gripper.status().position_mm
    t0 = time.perf_counter()
    assert env.seq.abort()
    stopped = not env.rig.arm.state().moving
    print(
        f"\nabort during CLOSE: arm not moving {1e3 * (time.perf_counter() - t0):.2f} ms after Stop"
    )
    assert stopped
    result = env.seq.join(5.0)
    assert result.status == "aborted" and result.phase == "CLOSE"
    assert env.seq.state is SequenceState.ABORTED and env.seq.needs_confirmation
    assert "confirm" in env.seq.next_action
    pose = env.rig.arm.state().tcp_pose
    time.sleep(0.3)
    assert np.allclose(env.rig.arm.state().tcp_pose, pose), "nothing moves after Stop"
    assert np.allclose(pose[:3], env.world.GRASP[:3], atol=1e-3)
    # the grip is left as it is: the fingers were not opened
    assert env.rig.gripper.status().position_mm <= opening_before + 1e-6
    with pytest.raises(SequenceError, match="confirm"):
        env.seq.start("kiwi/real", plan_index=0)
    env.seq.confirm_after_abort()
    assert env.seq.state is SequenceState.READY
    assert env.run("kiwi/real", plan_index=0).status == "completed"
    s = env.finish()
    try:
        first, second = s.trials()
        assert (first.status, first.reason) == ("aborted", "stopped by the operator")
        assert first.counts.get("spectrometer", 0) > 0, "the aborted trial keeps its data"
        assert [n for n, _ in s.phases(first.id)] == ["CLOSE"]
        assert second.status == "completed"
    finally:
        s.close()


def test_abort_during_a_move_halts_the_arm_where_it_is(tmp_path):
    e = Env(tmp_path / "move.sgsession", speed_m_s=0.1)
    try:
        e.seq.start("kiwi/real")
        assert wait_for(lambda: e.rig.arm.state().moving, 5)
        time.sleep(0.2)
        t0 = time.perf_counter()
        e.seq.abort()
        while e.rig.arm.state().moving:
            time.sleep(0.001)
        print(
            f"\nabort during HOME move: standstill {1e3 * (time.perf_counter() - t0):.2f} ms "
            "after Stop"
        )
        pose = e.rig.arm.state().tcp_pose
        assert not np.allclose(pose[:3], e.world.HOME[:3], atol=1e-3), "stopped short of HOME"
        assert e.seq.join(5.0).status == "aborted"
        time.sleep(0.2)
        assert np.allclose(e.rig.arm.state().tcp_pose, pose)
    finally:
        e.close()


def test_gripper_fault_fails_the_trial_with_its_reason_and_a_retry_completes_it(slow_env):
    env = slow_env
    env.world.place("kiwi/real")
    env.seq.start("kiwi/real", plan_index=0)
    assert wait_for(lambda: env.seq.phase == "HOLD", 15)
    env.rig.gripper.inject_fault(0x08)
    result = env.seq.join(5.0)
    assert result.status == "failed"
    assert "0x08" in result.reason and "temperature" in result.reason
    assert not env.rig.arm.state().moving
    with pytest.raises(SequenceError):
        env.seq.start("kiwi/real", plan_index=0)
    env.rig.gripper.clear_fault()
    env.seq.confirm_after_abort()
    assert env.run("kiwi/real", plan_index=0).status == "completed"
    s = env.finish()
    try:
        failed, done = s.trials()
        assert failed.status == "failed" and "temperature" in failed.reason
        assert failed.counts.get("spectrometer", 0) > 0
        assert done.status == "completed" and done.plan_index == 0
        plan = Plan.from_dict({"repeats": 2, "classes": ["kiwi/real"]})
        assert next_entry(s, plan).index == 1
    finally:
        s.close()


def test_protective_stop_fails_the_trial_and_the_plan_can_skip_it(slow_env):
    env = slow_env
    plan = Plan.from_dict({"repeats": 2, "classes": ["kiwi/real"]})
    env.world.place("kiwi/real")
    env.seq.start("kiwi/real", plan_index=0)
    assert wait_for(lambda: env.seq.phase == "HOLD", 15)
    env.rig.arm.inject_protective_stop()
    result = env.seq.join(5.0)
    assert result.status == "failed" and "protective stop" in result.reason
    env.rig.arm.clear_protective_stop()
    with Session.open(env.path) as other:  # annotating while recording: a second connection
        skip_entry(other, 0, "fruit bruised")
    env.seq.confirm_after_abort()
    entry = plan.entries[1]
    assert (
        env.run(entry.label, rotation_deg=entry.rotation_deg, plan_index=entry.index).status
        == "completed"
    )
    s = env.finish()
    try:
        failed = s.trials()[0]
        assert failed.status == "failed" and "protective stop" in failed.reason
        assert failed.counts.get("spectrometer", 0) > 0
        assert entry_status(s, plan) == {0: "skipped", 1: "completed"}
        assert next_entry(s, plan) is None
    finally:
        s.close()


def test_an_object_that_slips_out_during_hold_fails_the_trial_at_once(tmp_path):
    env = Env(tmp_path / "hold.sgsession", time_scale=QUICK, hold_s=60.0)  # HOLD >> the wait
    try:
        _slip_during_hold_then_retry(env)
    finally:
        env.close()


def _slip_during_hold_then_retry(env):
    env.world.place("kiwi/real")
    env.seq.start("kiwi/real", plan_index=0)
    assert wait_for(lambda: env.seq.phase == "HOLD", 15)
    env.rig.gripper.slip()
    result = env.seq.join(10.0)  # ended long before the 60 s HOLD would have, not at RELEASE
    assert result is not None, "the slip went unnoticed until the end of HOLD"
    assert result.status == "failed" and result.phase == "HOLD"
    assert "slipped out of the fingers" in result.reason
    assert not env.rig.arm.state().moving
    env.seq.confirm_after_abort()
    env.seq.config = dataclasses.replace(env.seq.config, hold_s=FAST["hold_s"])  # quick retry
    assert env.run("kiwi/real", plan_index=0).status == "completed"  # retried, held all along
    s = env.finish()
    try:
        failed, done = s.trials()
        assert failed.status == "failed" and "slipped" in failed.reason
        assert failed.counts.get("spectrometer", 0) > 0  # what it recorded is kept
        assert done.status == "completed"
    finally:
        s.close()


def test_the_held_check_can_be_switched_off(tmp_path):
    e = Env(tmp_path / "noheld.sgsession", grip_speed=0.05, hold_s=1.0, check_held=False)
    try:
        e.world.place("kiwi/real")
        e.seq.start("kiwi/real")
        assert wait_for(lambda: e.seq.phase == "HOLD", 15)
        e.rig.gripper.slip()
        assert e.seq.join(10.0).status == "completed"
    finally:
        e.close()


def test_closing_on_an_empty_table_fails_with_a_clear_reason(env):
    env.world.place(None)
    env.seq.start("kiwi/real")
    result = env.seq.join(15.0)
    assert result.status == "failed" and "without touching an object" in result.reason


def test_a_phase_that_takes_too_long_fails_and_stops_the_arm(tmp_path):
    e = Env(tmp_path / "slow.sgsession", speed_m_s=0.1, timeouts_s={"HOME": 0.3})
    try:
        e.seq.start("kiwi/real")
        result = e.seq.join(10.0)
        assert result.status == "failed" and result.phase == "HOME"
        assert "did not reach HOME within 0.3 s" in result.reason
        assert not e.rig.arm.state().moving
        assert e.seq.needs_confirmation
    finally:
        e.close()


def test_next_action_tells_the_operator_what_comes_next(env):
    assert env.seq.next_action.startswith("Start the grasp")
    env.world.place("kiwi/real")
    env.seq.start("kiwi/real")
    assert env.seq.join(20).status == "completed"
    actions = {m: a for _, m, a in env.changes}
    assert actions["GRASP"] == "Close the fingers on the object"
    assert actions["LIFT"] == "Hold the object still"
    messages = [m for _, m, _ in env.changes]
    assert messages[0].startswith("grasp of kiwi/real started")
    assert [m for m in messages if m.isupper()] == [
        "HOME",
        "PRE_GRASP",
        "GRASP",
        "CLOSE",
        "LIFT",
        "HOLD",
        "LOWER",
        "RELEASE",
        "HOME",
    ]
    assert messages[-1] == "grasp completed"
    assert env.seq.events.qsize() == len(messages)


def test_bad_settings_are_refused_naming_the_setting():
    rig = build_sim_rig()
    with pytest.raises(ValueError, match="poll_hz"):
        GraspSequence(rig.arm, rig.gripper, config=SequenceConfig(poll_hz=10))
    with pytest.raises(ValueError, match="speed_m_s"):
        GraspSequence(rig.arm, rig.gripper, config=SequenceConfig(speed_m_s=5.0))
    with pytest.raises(ValueError, match="GRASP"):
        GraspSequence(
            rig.arm,
            rig.gripper,
            config=SequenceConfig(
                waypoints={"HOME": [0, 0, 0.3, 0, 0, 0], "PRE_GRASP": [0, 0, 0.2, 0, 0, 0]}
            ),
        )
    with pytest.raises(ValueError, match="trial_from"):
        GraspSequence(rig.arm, rig.gripper, config=SequenceConfig(trial_from="HOME"))
