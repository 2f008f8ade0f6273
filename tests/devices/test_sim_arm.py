"""The simulated UR3e: linear moves at speed, stop, protective stop."""

from __future__ import annotations

import time

import numpy as np
import pytest

from spectrogui.devices.base import Arm, DeviceConfigError, DeviceDisconnected, DeviceFault
from spectrogui.devices.sim import SimArm, SimWorld


@pytest.fixture
def world():
    return SimWorld(seed=0, target="orange/real")


@pytest.fixture
def arm(world):
    a = SimArm(world)
    a.open()
    yield a
    a.close()


def wait_until_still(arm, timeout_s=3.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        st = arm.state()
        if not st.moving:
            return st
        time.sleep(0.01)
    raise AssertionError("still moving")


def test_starts_at_grasp_with_plausible_joints(arm, world):
    assert isinstance(arm, Arm)
    assert arm.identity.model == "UR3e (simulated)" and arm.identity.backend == "sim"
    st = arm.state()
    np.testing.assert_allclose(st.tcp_pose, world.GRASP)
    assert st.joints.shape == (6,) and np.all(np.isfinite(st.joints))
    assert not st.moving and not st.protective_stop and st.mode == "running"


def test_moves_in_a_straight_line_at_the_commanded_speed(arm, world):
    arm.move_linear(world.PRE_GRASP, speed=0.25)
    time.sleep(0.05)
    a = arm.state()
    time.sleep(0.1)
    b = arm.state()
    assert a.moving and b.moving
    dist = np.linalg.norm(b.tcp_pose[:3] - a.tcp_pose[:3])
    assert dist / ((b.device_time_ns - a.device_time_ns) / 1e9) == pytest.approx(0.25, rel=0.02)
    np.testing.assert_allclose(b.tcp_pose[:2], world.GRASP[:2])  # straight up
    assert not np.allclose(a.joints, b.joints)
    np.testing.assert_allclose(world.tcp_pose[:3], arm.state().tcp_pose[:3], atol=0.01)
    st = wait_until_still(arm)
    np.testing.assert_allclose(st.tcp_pose, world.PRE_GRASP)
    assert world.probe_distance_mm() > 90  # the probe left the object


def test_stop_halts_at_once(arm, world):
    arm.move_linear(world.HOME, speed=0.2)
    time.sleep(0.1)
    arm.stop()
    a = arm.state()
    time.sleep(0.1)
    b = arm.state()
    assert not a.moving and not b.moving
    np.testing.assert_array_equal(a.tcp_pose, b.tcp_pose)
    travelled = np.linalg.norm(b.tcp_pose[:3] - world.GRASP[:3])
    assert 0.01 < travelled < np.linalg.norm(world.HOME[:3] - world.GRASP[:3])


def test_protective_stop_halts_and_refuses_moves(arm, world):
    arm.move_linear(world.PRE_GRASP, speed=0.2)
    time.sleep(0.05)
    arm.inject_protective_stop()
    st = arm.state()
    assert st.protective_stop and not st.moving and st.mode == "protective_stop"
    with pytest.raises(DeviceFault, match="protective stop"):
        arm.move_linear(world.HOME, speed=0.2)
    arm.clear_protective_stop()
    arm.move_linear(world.GRASP, speed=0.5)
    assert arm.state().moving


def test_out_of_reach_and_bad_speeds_are_refused(arm, world):
    with pytest.raises(DeviceConfigError, match="workspace"):
        arm.move_linear([0.6, 0.0, 0.3, np.pi, 0, 0])
    with pytest.raises(DeviceConfigError, match="workspace"):
        arm.move_linear([0.3, 0.0, -0.01, np.pi, 0, 0])  # into the table
    with pytest.raises(DeviceConfigError):
        arm.move_linear(world.HOME, speed=0.0)
    with pytest.raises(DeviceConfigError):
        arm.move_linear([0.3, 0.0])
    assert not arm.state().moving


def test_needs_to_be_open(world):
    a = SimArm(world, initial_pose=world.HOME)
    np.testing.assert_allclose(world.tcp_pose, world.HOME)
    with pytest.raises(DeviceDisconnected):
        a.state()
    with pytest.raises(DeviceDisconnected):
        a.move_linear(world.GRASP)


@pytest.mark.parametrize("scale", [1.0, 4.0])
def test_a_time_scaled_arm_moves_that_many_times_faster_than_commanded(world, scale):
    arm = SimArm(world, time_scale=scale)
    arm.open()
    start = arm.state().tcp_pose
    target = start.copy()
    target[2] += 0.1
    t_before = time.monotonic_ns()
    arm.move_linear(target, speed=0.05)
    t_after = time.monotonic_ns()
    st = arm.state()
    arm.stop()
    arm.close()
    # The pose at the state's own time lies where the scaled speed puts it (the move began
    # between t_before and t_after), whatever the load on the machine.
    travelled = float(np.linalg.norm(st.tcp_pose[:3] - start[:3]))
    v = 0.05 * scale
    lo = min(0.1, v * (st.device_time_ns - t_after) / 1e9)
    hi = min(0.1, v * (st.device_time_ns - t_before) / 1e9)
    assert lo - 1e-9 <= travelled <= hi + 1e-9


def test_time_scale_must_be_positive(world):
    with pytest.raises(ValueError, match="time_scale"):
        SimArm(world, time_scale=0)
