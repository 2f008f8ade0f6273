"""URArm (ur_rtde) against the RTDE emulator in a subprocess, and in the acquisition hub.

One emulator process serves the whole module (reset to a fresh controller before each
test); the tests that kill the controller start their own."""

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


@pytest.fixture(scope="module")
def shared_emu():
    yield from running_rtde_emulator()


@pytest.fixture
def emu(shared_emu):
    """The module's emulator as a fresh controller."""
    shared_emu.reset()
    yield shared_emu


@pytest.fixture
def own_emu():
    """An emulator of this test's own, for tests that kill or replace the controller."""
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
    arm.move_linear(target, speed=0.1, acceleration=1.0)
    assert arm.state().moving  # returned while the ~0.7 s move goes on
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


def test_killing_the_emulator_mid_move_gives_device_error_quickly(own_emu):
    emu = own_emu
    arm = URArm(emu.host, workspace=BOX)
    arm.open()
    try:
        _kill_mid_move(arm, emu)
    finally:
        arm.close()


def _kill_mid_move(arm, emu):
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


def test_hub_survives_a_dying_controller_and_resumes_when_it_is_back(own_emu):
    emu = own_emu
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


# ------------------------------------------------------------------ PolyScope versions
@pytest.mark.parametrize("version", ["5.4.3.77777", "10.7.0.1234"])
def test_opens_and_moves_on_polyscope_versions_without_the_remote_control_query(emu, version):
    """ur_rtde's isInRemoteControl() is False below 5.6 and on other major versions: that
    is "cannot tell", not "Local Control" (ur_rtde's control interface skips the check)."""
    emu.set_version(version)
    arm = URArm(emu.host, workspace=BOX)
    try:
        arm.open()
        assert arm.identity.firmware.startswith(version.rsplit(".", 2)[0])
        assert arm.remote_control is None
        arm.move_linear(pose_at(dz=0.02), speed=0.25, acceleration=1.2)
        assert abs(wait_still(arm).tcp_pose[2] - HOME[2] - 0.02) < 1e-3
    finally:
        arm.close()


def test_on_5_6_and_later_remote_control_is_checked(arm):
    assert arm.remote_control is True


# ------------------------------------------------------------------ safety modes
def test_a_safeguard_stop_is_reported_as_a_safeguard_stop_and_the_move_resumes(arm, emu):
    target = pose_at(dx=0.08)
    arm.move_linear(target, speed=0.1, acceleration=1.0)
    assert wait_for(lambda: arm.state().moving, timeout=5)
    emu.safeguard_stop(True)
    assert wait_for(lambda: arm.state().mode == "safeguard_stop", timeout=5)
    s = arm.state()
    assert "safeguard stop" in s.stop_reason and "light curtain" in s.stop_reason
    assert not s.moving and not s.protective_stop
    sent = len(emu.state()["commands"])
    with pytest.raises(DeviceFault, match="safeguard stop") as info:  # not a timeout
        arm.move_linear(HOME)
    assert "reset the input" in info.value.hint
    assert len(emu.state()["commands"]) == sent  # refused here, nothing sent
    emu.safeguard_stop(False)  # the input is reset: the program and the move resume
    assert wait_for(lambda: arm.state().mode == "running", timeout=5)
    s = wait_still(arm)
    assert s.stop_reason == "" and np.linalg.norm(s.tcp_pose[:3] - target[:3]) < 1e-3


@pytest.mark.parametrize(
    "inject, words",
    [
        ("safety_violation", "violation"),
        ("safety_fault", "safety system reports a fault"),
        ("power_off", "powered off"),
    ],
)
def test_safety_faults_and_power_off_each_have_their_message(arm, emu, inject, words):
    getattr(emu, inject)()
    assert wait_for(lambda: words in arm.state().stop_reason, timeout=2)
    with pytest.raises(DeviceFault, match=words) as info:
        arm.move_linear(HOME)
    assert info.value.hint
    assert emu.state()["moves_started"] == 0


def test_reduced_mode_is_shown_and_moves_still_run(arm, emu):
    emu.set_reduced(True)
    assert wait_for(lambda: arm.state().mode == "reduced", timeout=2)
    assert arm.state().stop_reason == ""
    arm.move_linear(pose_at(dy=0.02), speed=0.25, acceleration=1.2)
    assert abs(wait_still(arm).tcp_pose[1] - HOME[1] - 0.02) < 1e-3


def test_a_pose_outside_the_controllers_safety_limits_is_refused_before_sending(arm, emu):
    emu.set_safety_box((0.1, -0.4, 0.12), (0.5, 0.4, 0.45))  # a plane above our box's floor
    low = pose_at(dz=-0.12)  # z = 0.08 m: inside the workspace box, below the safety plane
    with pytest.raises(DeviceConfigError, match="outside the controller's safety limits"):
        arm.move_linear(low)
    far = [0.48, 0.35, 0.2, 0.0, math.pi, 0.0]  # inside the box, out of the UR3e's reach
    with pytest.raises(DeviceConfigError, match="out of reach"):
        arm.move_linear(far)
    st = emu.state()
    assert st["moves_started"] == 0 and 3 not in st["commands"] and 36 in st["commands"]
    arm.move_linear(pose_at(dz=0.02), speed=0.25, acceleration=1.2)  # a good one still goes
    assert abs(wait_still(arm).tcp_pose[2] - HOME[2] - 0.02) < 1e-3


def test_a_move_that_ends_without_arriving_is_reported_and_the_next_move_recovers(arm, emu):
    target = pose_at(dx=0.1)
    arm.move_linear(target, speed=0.1, acceleration=1.0)
    assert wait_for(lambda: arm.state().moving, timeout=2)
    emu.halt_script()  # the program halts mid-move (a singularity, a runtime error)
    assert wait_for(lambda: "short of its target" in arm.state().stop_reason, timeout=3)
    arm.move_linear(target, speed=0.25, acceleration=1.2)
    s = wait_still(arm)
    assert s.stop_reason == "" and np.linalg.norm(s.tcp_pose[:3] - target[:3]) < 1e-3
    assert "a runtime error halted it" in arm.notice and "watchdog" not in arm.notice
    assert "control script was sent again" in arm.notice


# ------------------------------------------------------------------ watchdog recovery
def test_after_a_watchdog_trip_the_next_move_resends_the_script_and_says_why(arm, emu):
    import os
    import signal

    scripts = emu.state()["scripts_received"]
    os.kill(arm.worker_pid, signal.SIGSTOP)  # the worker stalls: no kicks for 1 s
    try:
        assert wait_for(lambda: emu.state()["watchdog_trips"] == 1, timeout=3)
    finally:
        os.kill(arm.worker_pid, signal.SIGCONT)
    assert not emu.state()["script_running"]
    assert wait_for(lambda: arm.state().mode == "program_stopped", timeout=2)
    arm.move_linear(pose_at(dz=0.03), speed=0.25, acceleration=1.2)
    assert abs(wait_still(arm).tcp_pose[2] - HOME[2] - 0.03) < 1e-3
    st = emu.state()
    assert st["script_running"] and st["watchdog_hz"] == 2.0  # armed again
    assert st["scripts_received"] > scripts and st["watchdog_trips"] == 1
    assert "RTDE watchdog stopped the arm" in arm.notice


# ------------------------------------------------------------------ connection hints
def test_a_controller_without_port_30003_is_named_with_the_security_setting():
    import socket

    host = pick_free_host()
    with socket.socket() as dashboard:  # only the dashboard answers; 30003 is closed
        dashboard.bind((host, 29999))
        dashboard.listen()
        arm = URArm(host, connect_timeout_s=1.0)
        with pytest.raises(DeviceNotFound, match="port 30003") as info:
            arm.open()
    assert "Security" in info.value.hint


def test_failed_to_start_control_script_comes_with_a_hint():
    from spectrogui.devices.ur.rtde_client import RemoteError

    arm = URArm("127.0.0.2")
    err = arm._map_error(
        RemoteError("RuntimeError", "ur_rtde: Failed to start control script, before timeout"),
        "connecting",
        connecting=True,
    )
    for words in ("powered on", "brakes", "30003", "upper_range_registers"):
        assert words in err.hint


def test_the_upper_register_range_works_end_to_end(emu):
    arm = URArm(emu.host, workspace=BOX, upper_range_registers=True)
    try:
        arm.open()
        assert emu.state()["register_offset"] == 24
        arm.move_linear(pose_at(dx=0.02), speed=0.25, acceleration=1.2)
        assert abs(wait_still(arm).tcp_pose[0] - HOME[0] - 0.02) < 1e-3
    finally:
        arm.close()
