"""The simulated Robotiq 2F-85: activation, closing on objects, faults."""

from __future__ import annotations

import time

import pytest

from spectrogui.devices.base import (
    DeviceConfigError,
    DeviceDisconnected,
    DeviceFault,
    DeviceState,
    Gripper,
    ObjectDetection,
)
from spectrogui.devices.sim import SimGripper, SimWorld


def wait_until_still(g: SimGripper, timeout_s: float = 3.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        st = g.status()
        if not st.moving:
            return st
        time.sleep(0.01)
    raise AssertionError(f"still moving: {g.status()}")


@pytest.fixture
def world():
    return SimWorld(seed=0, target="green apple/real")  # 72 mm across, arm at GRASP


@pytest.fixture
def gripper(world):
    g = SimGripper(world, activation_s=0.05)
    g.open()
    g.activate()
    yield g
    g.close()


def test_identity_and_initial_state(world):
    g = SimGripper(world)
    assert isinstance(g, Gripper)
    assert g.identity.model == "Robotiq 2F-85 (simulated)" and g.identity.backend == "sim"
    with pytest.raises(DeviceDisconnected):
        g.status()
    g.open()
    st = g.status()
    assert not st.activated and st.position_mm == pytest.approx(85.0) and st.fault == 0
    g.close()


def test_moving_before_activation_is_refused_with_code_7(world):
    g = SimGripper(world)
    g.open()
    with pytest.raises(DeviceFault, match="activate first") as exc:
        g.close_fingers()
    assert exc.value.code == 0x07
    assert g.status().fault == 0x07 and g.state is DeviceState.FAULT
    assert world.finger_opening_mm == pytest.approx(85.0)  # nothing moved
    g.close()


def test_activation_takes_about_half_a_second(world):
    g = SimGripper(world)  # the default 0.5 s routine
    g.open()
    t0 = time.monotonic()
    g.activate()
    assert time.monotonic() - t0 >= 0.45
    st = g.status()
    assert st.activated and st.fault == 0 and g.state is DeviceState.OPEN
    g.close()


def test_closing_on_an_object_stops_at_its_width_and_grips(gripper, world):
    gripper.close_fingers(speed=1.0, force_n=25.0)
    assert gripper.status().moving
    st = wait_until_still(gripper)
    assert st.object is ObjectDetection.CONTACT_CLOSING and st.object_held
    assert st.position_mm == pytest.approx(72.0)
    assert st.requested_mm == 0.0
    time.sleep(0.2)  # the force builds up to the request
    st = gripper.status()
    assert st.force_n == pytest.approx(25.0) and st.current_ma > 0
    assert world.is_held() and world.probe_distance_mm() == pytest.approx(10.0)
    gripper.open_fingers()
    st = wait_until_still(gripper)
    assert st.object is ObjectDetection.AT_POSITION and st.position_mm == pytest.approx(85.0)
    assert not world.is_held() and st.force_n == 0.0


def test_closing_on_nothing_reaches_zero(gripper, world):
    world.place(None)
    gripper.close_fingers(speed=1.0)
    st = wait_until_still(gripper)
    assert st.object is ObjectDetection.AT_POSITION and st.position_mm == pytest.approx(0.0)
    assert world.finger_opening_mm == pytest.approx(0.0)


def test_closing_above_the_object_finds_nothing(gripper, world):
    world.tcp_pose = world.PRE_GRASP
    gripper.close_fingers(speed=1.0)
    st = wait_until_still(gripper)
    assert st.object is ObjectDetection.AT_POSITION and st.position_mm == pytest.approx(0.0)


def test_fingers_move_at_the_commanded_speed(gripper, world):
    world.place(None)
    for speed, mm_s in ((1.0, 150.0), (0.0, 20.0)):
        gripper.move(85.0, speed=1.0)
        wait_until_still(gripper)
        gripper.move(0.0, speed=speed)
        time.sleep(0.05)
        a = gripper.status()
        time.sleep(0.1)
        b = gripper.status()
        measured = (a.position_mm - b.position_mm) / ((b.device_time_ns - a.device_time_ns) / 1e9)
        assert measured == pytest.approx(mm_s, rel=0.02)
        assert world.finger_opening_mm <= b.position_mm  # the world follows the fingers
        gripper.stop()


def test_stop_keeps_the_fingers_where_they_are(gripper, world):
    gripper.close_fingers(speed=0.2)
    time.sleep(0.1)
    gripper.stop()
    a = gripper.status()
    time.sleep(0.1)
    b = gripper.status()
    assert not b.moving and b.position_mm == a.position_mm
    assert 72.0 < b.position_mm < 85.0


def test_faults_surface_as_device_faults_and_clear(gripper):
    gripper.inject_fault(0x08)
    st = gripper.status()
    assert st.fault == 0x08 and "temperature" in st.fault_message
    assert gripper.state is DeviceState.FAULT
    with pytest.raises(DeviceFault) as exc:
        gripper.move(40.0)
    assert exc.value.code == 0x08 and "0x08" in str(exc.value)
    gripper.clear_fault()
    assert gripper.status().fault == 0 and gripper.state is DeviceState.OPEN
    gripper.move(40.0)


def test_major_fault_needs_reactivation(gripper):
    gripper.inject_fault(0x0E)
    st = gripper.status()
    assert st.fault == 0x0E and not st.activated
    with pytest.raises(DeviceFault):
        gripper.move(10.0)
    gripper.clear_fault()  # re-activates
    st = gripper.status()
    assert st.activated and st.fault == 0
    gripper.move(10.0)


def test_out_of_range_commands_are_refused(gripper):
    with pytest.raises(DeviceConfigError, match="0-85"):
        gripper.move(90.0)
    with pytest.raises(DeviceConfigError, match="speed"):
        gripper.move(10.0, speed=2.0)
    with pytest.raises(DeviceConfigError, match="force"):
        gripper.move(10.0, force_n=500.0)
    with pytest.raises(ValueError):
        gripper.inject_fault(0x42)


@pytest.mark.parametrize("scale", [1.0, 4.0])
def test_time_scaled_fingers_move_that_many_times_faster(world, scale):
    g = SimGripper(world, activation_s=0.0, time_scale=scale)
    g.open()
    g.activate()
    start = g.status().position_mm
    t_before = time.monotonic_ns()
    g.move(start - 5.0, speed=0.0)  # 20 mm/s at speed 0, 5 mm: a quarter second unscaled
    t_after = time.monotonic_ns()
    st = g.status()
    g.close()
    travelled = start - st.position_mm
    v = 20.0 * scale  # mm/s
    lo = min(5.0, v * (st.device_time_ns - t_after) / 1e9)
    hi = min(5.0, v * (st.device_time_ns - t_before) / 1e9)
    assert lo - 1e-9 <= travelled <= hi + 1e-9
