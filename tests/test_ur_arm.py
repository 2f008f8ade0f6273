"""URArm (ur_rtde) against the RTDE emulator in a subprocess, and in the acquisition hub."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from spectrogui.core.acquisition.hub import ARM, SPECTRUM, AcquisitionHub
from spectrogui.devices.base import (
    Arm,
    ArmState,
    DeviceConfigError,
    DeviceDisconnected,
    DeviceError,
    DeviceFault,
    DeviceIdentity,
    DeviceNotFound,
)
from spectrogui.devices.emulators.rtde_process import (
    RTDEEmulatorProcess,
    pick_free_host,
)
from spectrogui.devices.sim import build_sim_rig
from spectrogui.devices.ur import URArm
from spectrogui.devices.workspace import WorkspaceBox
from tests.emulator_helpers import running_rtde_emulator
from tests.waiting import wait_for

pytest.importorskip("rtde_control")

pytestmark = pytest.mark.timeout(60)

HOME = np.array([0.30, -0.10, 0.20, 0.0, math.pi, 0.0])
BOX = WorkspaceBox((0.10, -0.40, 0.05), (0.50, 0.40, 0.45))


def pose_at(dx=0.0, dy=0.0, dz=0.0) -> np.ndarray:
    return HOME + np.array([dx, dy, dz, 0, 0, 0])


@pytest.fixture
def emu():
    yield from running_rtde_emulator()


@pytest.fixture
def arm(emu):
    a = URArm(emu.host, workspace=BOX, max_speed_m_s=0.25, max_acceleration_m_s2=1.2)
    a.open()
    yield a
    a.close()


def wait_still(arm: URArm, timeout: float = 10.0) -> ArmState:
    assert wait_for(lambda: not arm.state().moving, timeout=timeout), "arm never stood still"
    return arm.state()


def test_connects_and_reports_state(arm, emu):
    ident = arm.identity
    assert (ident.model, ident.backend, ident.serial) == ("UR3e", "ur-rtde", "20235300042")
    assert ident.firmware.startswith("5.15")
    s = arm.state()
    np.testing.assert_allclose(s.tcp_pose, HOME, atol=1e-9)
    assert s.joints.shape == (6,)
    assert (s.moving, s.protective_stop, s.emergency_stop, s.mode) == (
        False,
        False,
        False,
        "running",
    )


def test_move_linear_is_asynchronous_and_reaches_target(arm, emu):
    target = pose_at(dx=0.05, dz=0.03)
    t0 = time.monotonic()
    arm.move_linear(target, speed=0.1, acceleration=1.0)
    assert time.monotonic() - t0 < 0.5  # returned long before the ~0.7 s move ends
    assert arm.state().moving
    s = wait_still(arm)
    assert np.linalg.norm(s.tcp_pose[:3] - target[:3]) < 1e-3
    assert emu.state()["commands"][-1] == 3  # moveL


def test_stop_during_move_halts_it(arm, emu):
    target = pose_at(dx=0.10)
    arm.move_linear(target, speed=0.1, acceleration=1.0)
    time.sleep(0.4)
    arm.stop()
    s = wait_still(arm, timeout=3)
    time.sleep(0.3)
    later = arm.state().tcp_pose
    assert np.linalg.norm(later[:3] - s.tcp_pose[:3]) < 1e-4  # no longer changes
    assert np.linalg.norm(later[:3] - target[:3]) > 0.02  # stopped well before the target
    assert 33 in emu.state()["commands"]  # stopL


def test_killing_the_emulator_mid_move_gives_device_error_quickly(arm, emu):
    arm.move_linear(pose_at(dz=0.1), speed=0.05, acceleration=1.0)
    assert wait_for(lambda: arm.state().moving, timeout=2)
    emu.kill()
    t0 = time.monotonic()
    with pytest.raises(DeviceDisconnected, match=arm.host):
        while time.monotonic() - t0 < 5:
            arm.state()
            time.sleep(0.01)
    assert time.monotonic() - t0 < 1.0
    with pytest.raises(DeviceError):
        arm.move_linear(HOME)
    t0 = time.monotonic()
    with pytest.raises(DeviceNotFound):
        arm.open()
    assert time.monotonic() - t0 < 2.0


def test_silent_link_is_detected_within_a_second(arm, emu):
    arm.state()
    emu.mute(3.0)
    t0 = time.monotonic()
    with pytest.raises(DeviceDisconnected):
        while time.monotonic() - t0 < 5:
            arm.state()
            time.sleep(0.01)
    assert time.monotonic() - t0 < 1.0


def test_target_outside_workspace_is_refused_before_anything_moves(arm, emu):
    before = arm.state().tcp_pose
    with pytest.raises(DeviceConfigError, match=r"z = 0\.0100 m is below .* 0\.05"):
        arm.move_linear(pose_at(dz=-0.19))
    with pytest.raises(DeviceConfigError, match="x = 0.9000"):
        arm.move_linear([0.9, 0, 0.2, 0, math.pi, 0])
    time.sleep(0.2)
    np.testing.assert_allclose(arm.state().tcp_pose, before, atol=1e-9)
    st = emu.state()
    assert st["moves_started"] == 0 and 3 not in st["commands"]


def test_bad_pose_and_speed_are_refused(arm, emu):
    with pytest.raises(DeviceConfigError, match="6 finite numbers"):
        arm.move_linear([0.3, 0.1, 0.2])
    with pytest.raises(DeviceConfigError, match="speed"):
        arm.move_linear(HOME, speed=0.0)
    with pytest.raises(DeviceConfigError, match="acceleration"):
        arm.move_linear(HOME, acceleration=float("nan"))
    assert emu.state()["moves_started"] == 0


def test_speed_above_limit_is_clamped(arm, emu):
    arm.move_linear(pose_at(dx=0.15), speed=2.0, acceleration=20.0)
    assert arm.last_clamp == (2.0, 20.0, 0.25, 1.2)
    speeds = []
    wait_for(lambda: speeds.append(emu.state()["speed"]) or speeds[-1] >= 0.2499, timeout=3)
    time.sleep(0.1)
    speeds.append(emu.state()["speed"])
    assert max(speeds) <= 0.25 + 1e-9
    wait_still(arm)


def test_protective_stop_mid_move_then_clear(arm, emu):
    arm.move_linear(pose_at(dx=0.1), speed=0.1, acceleration=1.0)
    assert wait_for(lambda: arm.state().moving, timeout=2)
    emu.protective_stop()
    assert wait_for(lambda: arm.state().protective_stop, timeout=2)
    s = arm.state()
    assert s.mode == "protective_stop" and not s.moving
    time.sleep(0.2)
    np.testing.assert_allclose(arm.state().tcp_pose, s.tcp_pose, atol=1e-6)
    with pytest.raises(DeviceFault, match="protective stop"):
        arm.move_linear(HOME)
    arm.clear_protective_stop()
    assert not arm.state().protective_stop
    arm.move_linear(HOME, speed=0.25, acceleration=1.2)
    s = wait_still(arm)
    assert np.linalg.norm(s.tcp_pose[:3] - HOME[:3]) < 1e-3


def test_open_during_protective_stop_is_a_fault_and_clear_recovers(emu):
    emu.protective_stop()
    arm = URArm(emu.host, workspace=BOX)
    try:
        with pytest.raises(DeviceFault, match="protective stop"):
            arm.open()
        arm.clear_protective_stop()  # works on the closed arm through the dashboard
        arm.open()
        assert arm.state().mode == "running"
    finally:
        arm.close()


def test_wrong_host_is_device_not_found_within_timeout():
    host = pick_free_host()  # nothing listens there
    arm = URArm(host, connect_timeout_s=1.0)
    t0 = time.monotonic()
    with pytest.raises(DeviceNotFound, match=host.replace(".", r"\.")):
        arm.open()
    assert time.monotonic() - t0 < 1.5
    arm.close()


def test_local_control_is_a_config_error_with_hint(emu):
    emu.set_remote_control(False)
    arm = URArm(emu.host)
    with pytest.raises(DeviceConfigError, match="Remote Control"):
        arm.open()
    arm.close()


def test_emergency_stop_cannot_be_cleared_remotely(arm, emu):
    emu.emergency_stop()
    assert wait_for(lambda: arm.state().emergency_stop, timeout=2)
    assert arm.state().mode == "emergency_stop"
    with pytest.raises(DeviceFault, match="emergency stop"):
        arm.move_linear(HOME)
    with pytest.raises(DeviceFault, match="emergency"):
        arm.clear_protective_stop()


def test_bad_construction_arguments_are_config_errors():
    with pytest.raises(DeviceConfigError, match="host"):
        URArm("")
    with pytest.raises(DeviceConfigError, match="max_speed_m_s"):
        URArm("127.0.0.2", max_speed_m_s=-1)


def test_base_arm_clear_protective_stop_defaults_to_not_supported():
    class Bare(Arm):
        identity = DeviceIdentity("arm", "bare", "0", "test")

        def open(self): ...

        def close(self): ...

        def move_linear(self, pose, *, speed=0.1, acceleration=0.5): ...

        def stop(self, deceleration=2.0): ...

        def state(self): ...

    with pytest.raises(DeviceError, match="not supported"):
        Bare("arm").clear_protective_stop()


# --------------------------------------------------------------------------- workspace box
def test_workspace_box_contains_and_check():
    assert BOX.contains(HOME) and BOX.contains(HOME[:3])
    assert not BOX.contains([0.3, 0.5, 0.2, 0, 0, 0])
    with pytest.raises(
        DeviceConfigError,
        match=r"y = 0\.5000 m is above the workspace limit "
        r"0\.4 m \(box x 0\.1\.\.0\.5",
    ):
        BOX.check([0.3, 0.5, 0.2, 0, 0, 0])


def test_workspace_box_from_mapping_and_errors():
    box = WorkspaceBox.from_mapping({"min_xyz": [0, 0, 0], "max_xyz": [1, 1, 1]})
    assert box.max_xyz == (1.0, 1.0, 1.0)
    with pytest.raises(DeviceConfigError, match="both min_xyz and max_xyz"):
        WorkspaceBox.from_mapping({"min_xyz": [0, 0, 0]})
    with pytest.raises(DeviceConfigError, match="3 finite numbers"):
        WorkspaceBox.from_mapping({"min_xyz": [0, 0], "max_xyz": [1, 1, 1]})
    with pytest.raises(DeviceConfigError, match="min z"):
        WorkspaceBox((0, 0, 1), (1, 1, 0.5))


# --------------------------------------------------------------------------- acquisition hub
def test_urarm_in_acquisition_hub_faults_and_reconnects(emu):
    rig = build_sim_rig(seed=3)
    rig.arm = URArm(emu.host, workspace=BOX)
    hub = AcquisitionHub(rig, poll_hz=50.0, reconnect_interval_s=0.3)
    with hub:
        assert wait_for(lambda: hub.stats()[ARM].state == "running", timeout=10)
        assert wait_for(lambda: hub.latest(ARM) is not None, timeout=5)
        np.testing.assert_allclose(hub.latest(ARM).data.tcp_pose, HOME, atol=1e-9)
        rig.arm.move_linear(pose_at(dy=0.05), speed=0.25, acceleration=1.2)
        assert wait_for(
            lambda: abs(hub.latest(ARM).data.tcp_pose[1] - (HOME[1] + 0.05)) < 1e-4, timeout=5
        )
        emu.drop_connections(1.5)
        assert wait_for(lambda: hub.stats()[ARM].state == "reconnecting", timeout=3)
        assert "lost the connection" in hub.stats()[ARM].error
        assert hub.running
        spectra_before = hub.stats()[SPECTRUM].count
        assert wait_for(lambda: hub.stats()[SPECTRUM].count > spectra_before + 5, timeout=5)
        count = hub.stats()[ARM].count
        assert wait_for(
            lambda: hub.stats()[ARM].state == "running" and hub.stats()[ARM].count > count + 5,
            timeout=10,
        )
        np.testing.assert_allclose(
            hub.latest(ARM).data.tcp_pose[:3], pose_at(dy=0.05)[:3], atol=1e-4
        )


def test_hub_survives_a_dying_controller_and_resumes_when_it_is_back(emu):
    rig = build_sim_rig(seed=4)
    rig.arm = URArm(emu.host, workspace=BOX)
    hub = AcquisitionHub(rig, poll_hz=50.0, reconnect_interval_s=0.3)
    with hub:
        assert wait_for(lambda: hub.stats()[ARM].state == "running", timeout=10)
        emu.kill()
        assert wait_for(lambda: hub.stats()[ARM].state == "reconnecting", timeout=3)
        time.sleep(1.0)  # several failed reconnects while nothing answers
        assert hub.running and hub.stats()[ARM].state == "reconnecting"
        assert "127.0.0" in hub.stats()[ARM].error
        with RTDEEmulatorProcess(emu.host) as again:
            count = hub.stats()[ARM].count
            assert wait_for(
                lambda: hub.stats()[ARM].state == "running" and hub.stats()[ARM].count > count + 5,
                timeout=10,
            )
            np.testing.assert_allclose(hub.latest(ARM).data.tcp_pose, HOME, atol=1e-9)
            rig.arm.move_linear(pose_at(dz=0.02), speed=0.25, acceleration=1.2)
            assert wait_for(lambda: abs(again.state()["pose"][2] - HOME[2] - 0.02) < 1e-4, 5)
            hub.stop()


def test_move_on_a_silent_link_fails_fast_and_the_arm_recovers(arm, emu):
    arm.state()
    emu.mute(2.0)
    t0 = time.monotonic()
    with pytest.raises(DeviceError):  # the command never gets its answer
        arm.move_linear(pose_at(dx=0.02), speed=0.1, acceleration=1.0)
        while time.monotonic() - t0 < 5:
            arm.state()
            time.sleep(0.01)
    assert time.monotonic() - t0 < 2.0
    arm.close()
    assert wait_for(lambda: _try_open(arm), timeout=10)
    arm.move_linear(pose_at(dz=0.02), speed=0.25, acceleration=1.2)
    s = wait_still(arm)
    assert abs(s.tcp_pose[2] - HOME[2] - 0.02) < 1e-3


def _try_open(arm: URArm) -> bool:
    try:
        arm.open()
        return True
    except DeviceError:
        time.sleep(0.2)
        return False


# ------------------------------------------------------------------ ur_rtde in its own process
def test_a_crash_inside_ur_rtde_ends_only_its_worker(arm, emu):
    """ur_rtde runs in a worker process: its segfault is a lost connection, not our crash."""
    import os
    import signal

    arm.move_linear(pose_at(dz=0.05), speed=0.05, acceleration=1.0)
    first = arm.worker_pid
    assert first is not None and first != os.getpid()
    os.kill(first, signal.SIGSEGV)  # what a ur_rtde bug does to the process it runs in
    t0 = time.monotonic()
    with pytest.raises(DeviceDisconnected, match=r"crashed \(signal 11\)"):
        while time.monotonic() - t0 < 5:
            arm.state()
            time.sleep(0.01)
    assert time.monotonic() - t0 < 1.0
    assert arm.worker_pid is None
    arm.close()
    arm.open()  # a fresh worker
    assert arm.worker_pid not in (None, first)
    wait_still(arm)
    arm.move_linear(pose_at(dy=0.02), speed=0.25, acceleration=1.2)
    s = wait_still(arm)
    assert abs(s.tcp_pose[1] - HOME[1] - 0.02) < 1e-3


def test_controller_dropping_and_reaccepting_at_once_never_takes_the_app_down(arm, emu):
    """The case that made ur_rtde 1.6.5 segfault in-process: drop RTDE, accept again at once."""
    for _ in range(3):
        emu.drop_connections(0.0)
        time.sleep(0.3)
        try:
            arm.state()  # either ur_rtde reconnected by itself, or the link is reported lost
        except DeviceDisconnected:
            pass
        arm.close()
        assert wait_for(lambda: _try_open(arm), timeout=10)
    arm.move_linear(pose_at(dx=0.02), speed=0.25, acceleration=1.2)
    s = wait_still(arm)
    assert abs(s.tcp_pose[0] - HOME[0] - 0.02) < 1e-3


def test_closing_the_arm_ends_its_worker(emu):
    import os

    arm = URArm(emu.host)
    arm.open()
    pid = arm.worker_pid
    arm.close()
    assert arm.worker_pid is None
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)  # reaped, not left running


# ------------------------------------------------------------------ the controller's watchdog
def test_the_controller_stops_the_arm_when_its_worker_dies_mid_move(arm, emu):
    """The RTDE watchdog the worker kicks: when nobody is left to watch a move (the app or
    its ur_rtde worker died), the controller stops the program and the arm brakes."""
    import os
    import signal

    assert emu.state()["watchdog_hz"] == 2.0
    target = pose_at(dz=0.15)  # 3 s at 0.05 m/s
    arm.move_linear(target, speed=0.05, acceleration=1.0)
    assert wait_for(lambda: emu.state()["moving"], timeout=2)
    time.sleep(0.2)
    os.kill(arm.worker_pid, signal.SIGKILL)
    t0 = time.monotonic()
    assert wait_for(lambda: not emu.state()["moving"], timeout=3)
    assert time.monotonic() - t0 < 1.0  # the watchdog's 0.5 s, then braking
    st = emu.state()
    assert st["watchdog_trips"] == 1 and not st["script_running"]
    assert target[2] - st["pose"][2] > 0.05  # stopped well short of the target
    time.sleep(0.3)
    assert not emu.state()["moving"]
    with pytest.raises(DeviceDisconnected):  # and the app side knows
        arm.state()
    arm.close()
    arm.open()  # a fresh worker, a fresh program, the watchdog armed again
    st = emu.state()
    assert st["script_running"] and st["watchdog_hz"] == 2.0
    arm.move_linear(pose_at(dz=0.02), speed=0.25, acceleration=1.2)
    assert abs(wait_still(arm).tcp_pose[2] - HOME[2] - 0.02) < 1e-3


def test_with_the_watchdog_off_a_move_runs_to_its_end_when_the_worker_dies(emu):
    import os
    import signal

    arm = URArm(emu.host, workspace=BOX, watchdog_hz=0)
    arm.open()
    try:
        assert emu.state()["watchdog_hz"] is None
        target = pose_at(dz=0.05)
        arm.move_linear(target, speed=0.1, acceleration=1.0)
        assert wait_for(lambda: emu.state()["moving"], timeout=2)
        os.kill(arm.worker_pid, signal.SIGKILL)
        assert wait_for(lambda: not emu.state()["moving"], timeout=5)
        st = emu.state()
        assert st["watchdog_trips"] == 0
        assert abs(st["pose"][2] - target[2]) < 1e-3
    finally:
        arm.close()


def test_watchdog_setting_is_checked(emu):
    with pytest.raises(DeviceConfigError, match="watchdog_hz"):
        URArm(emu.host, watchdog_hz=-1)
