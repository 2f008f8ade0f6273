"""The RTDE emulator against the real ur_rtde client (receive and control interfaces).

Every emulator runs in its own process on its own 127.0.0.x address and is reaped after.
One emulator serves the module (reset to a fresh controller before each test); tests that
kill it start their own.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from spectrogui.devices.emulators.rtde import fake_pose
from spectrogui.devices.emulators.rtde_motion import Profile as _Profile
from spectrogui.devices.emulators.rtde_process import (
    EmulatorError,
    RTDEEmulatorProcess,
    pick_free_host,
)
from spectrogui.devices.sim.arm import fake_joints
from tests.emulator_helpers import running_rtde_emulator
from tests.waiting import wait_for

rtde_receive = pytest.importorskip("rtde_receive")
rtde_control = pytest.importorskip("rtde_control")

pytestmark = pytest.mark.timeout(60)

HOME = [0.30, -0.10, 0.20, 0.0, math.pi, 0.0]


@pytest.fixture(scope="module")
def shared_emu():
    yield from running_rtde_emulator()


@pytest.fixture
def emu(shared_emu):
    shared_emu.reset()
    yield shared_emu


@pytest.fixture
def own_emu():
    yield from running_rtde_emulator()


@pytest.fixture
def receive(emu):
    r = rtde_receive.RTDEReceiveInterface(emu.host, 125.0)
    yield r
    r.disconnect()


@pytest.fixture
def control(emu):
    c = rtde_control.RTDEControlInterface(emu.host, 125.0)
    yield c
    c.disconnect()


def test_receive_interface_streams_pose_and_state(emu, receive):
    assert receive.isConnected()
    np.testing.assert_allclose(receive.getActualTCPPose(), HOME, atol=1e-9)
    np.testing.assert_allclose(receive.getActualQ(), fake_joints(HOME), atol=1e-9)
    assert receive.getRobotMode() == 7
    assert receive.getSafetyMode() == 1
    assert not receive.isProtectiveStopped() and not receive.isEmergencyStopped()
    t0 = receive.getTimestamp()
    assert wait_for(lambda: receive.getTimestamp() > t0 + 0.05, timeout=5)


def test_receive_interface_sees_protective_stop(emu, receive):
    emu.protective_stop()
    assert wait_for(receive.isProtectiveStopped, timeout=5)
    assert receive.getSafetyMode() == 3
    emu.clear_protective_stop()
    assert wait_for(lambda: not receive.isProtectiveStopped(), timeout=5)


def test_control_interface_connects_and_runs_script(emu, control):
    assert control.isConnected()
    assert control.isProgramRunning()
    assert control.getAsyncOperationProgress() < 0
    assert emu.state()["scripts_received"] >= 1


def test_synchronous_movel_reaches_target(emu, control, receive):
    target = [0.35, -0.05, 0.22, 0.0, math.pi, 0.0]
    t0 = time.monotonic()
    assert control.moveL(target, 0.25, 1.2) is True
    # 7 cm at 0.25 m/s with 1.2 m/s^2 ramps takes about 0.49 s; moveL blocked until done.
    assert time.monotonic() - t0 > 0.3
    assert wait_for(lambda: np.allclose(receive.getActualTCPPose(), target, atol=1e-4), 2)
    assert emu.state()["moving"] is False


def test_asynchronous_movel_reports_progress_and_stopl_halts(emu, control, receive):
    target = [0.30, -0.10, 0.30, 0.0, math.pi, 0.0]
    assert control.moveL(target, 0.1, 1.0, True) is True
    assert wait_for(lambda: control.getAsyncOperationProgress() > 0, timeout=2)
    time.sleep(0.3)
    control.stopL(2.0)
    assert wait_for(lambda: not emu.state()["moving"], timeout=2)
    assert control.getAsyncOperationProgress() < 0
    z = receive.getActualTCPPose()[2]
    assert 0.2 < z < 0.29  # stopped part-way
    time.sleep(0.2)
    assert abs(receive.getActualTCPPose()[2] - z) < 1e-4


def test_movej_moves_joints_and_pose_follows(emu, control, receive):
    q = [0.2, -1.2, 1.4, -1.8, -math.pi / 2, 0.1]
    assert control.moveJ(q, 1.0, 1.4) is True
    assert wait_for(lambda: np.allclose(receive.getActualQ(), q, atol=1e-6), timeout=2)
    np.testing.assert_allclose(receive.getActualTCPPose(), fake_pose(q), atol=1e-6)


def test_move_during_protective_stop_is_refused(emu, control, receive):
    emu.protective_stop()
    assert wait_for(receive.isProtectiveStopped, timeout=5)
    assert control.moveL([0.32, -0.1, 0.2, 0.0, math.pi, 0.0], 0.1, 1.0, True) is False
    assert emu.state()["moves_started"] == 0


def test_dropped_link_disconnects_both_interfaces_and_reconnect_resumes(emu, control, receive):
    emu.drop_connections(1.0)
    assert wait_for(lambda: not receive.isConnected() and not control.isConnected(), 5)
    time.sleep(1.2)  # the emulator accepts connections again
    assert receive.reconnect()
    t0 = receive.getTimestamp()
    assert wait_for(lambda: receive.getTimestamp() > t0, timeout=5)
    assert control.reconnect()
    assert control.isConnected() and control.isProgramRunning()
    target = [0.32, -0.10, 0.20, 0.0, math.pi, 0.0]
    assert control.moveL(target, 0.25, 1.2) is True
    assert wait_for(lambda: np.allclose(receive.getActualTCPPose(), target, atol=1e-4), 2)


def test_killed_controller_shows_as_disconnected(own_emu):
    receive = rtde_receive.RTDEReceiveInterface(own_emu.host, 125.0)
    control = rtde_control.RTDEControlInterface(own_emu.host, 125.0)
    try:
        own_emu.kill()
        assert wait_for(lambda: not receive.isConnected() and not control.isConnected(), 5)
    finally:
        control.disconnect()
        receive.disconnect()


def test_profile_is_trapezoidal():
    p = _Profile(0.1, 0.0, 0.1, 1.0, 1.0)
    assert p.duration == pytest.approx(0.1 / 0.1 + 0.1 / 1.0)
    assert p.sample(p.duration / 2) == pytest.approx((0.05, 0.1))
    assert p.sample(10.0) == (0.1, 0.0)
    tri = _Profile(0.01, 0.0, 1.0, 1.0, 1.0)  # too short to reach 1 m/s
    assert tri.duration == pytest.approx(2 * math.sqrt(0.01))


def test_fake_pose_inverts_fake_joints():
    pose = np.array([0.25, 0.12, 0.18, 0.0, math.pi, 0.3])
    np.testing.assert_allclose(fake_pose(fake_joints(pose)), pose, atol=1e-9)


def test_second_emulator_on_same_host_fails_clearly(emu):
    with pytest.raises(EmulatorError, match="cannot listen"):
        RTDEEmulatorProcess(emu.host, startup_timeout_s=5).start()


def test_unknown_control_command_is_an_error(emu):
    with pytest.raises(EmulatorError, match="unknown command"):
        emu.command("levitate")


def test_kill_reaps_the_process():
    proc = RTDEEmulatorProcess(pick_free_host()).start()
    pid = proc.pid
    proc.kill()
    assert not proc.running
    assert not os.path.exists(f"/proc/{pid}")
    proc.stop()  # idempotent


def test_standalone_module_stops_cleanly_on_sigterm():
    host = pick_free_host()
    p = subprocess.Popen(
        [sys.executable, "-u", "-m", "spectrogui.devices.emulators.rtde", "--host", host],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        line = p.stdout.readline()
        assert line.strip() == f"RTDE emulator ready on {host}"
        r = rtde_receive.RTDEReceiveInterface(host, 125.0)
        try:
            assert r.getRobotMode() == 7
        finally:
            r.disconnect()
        p.send_signal(signal.SIGTERM)
        out, err = p.communicate(timeout=10)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    assert p.returncode == 0, err
    assert "RTDE emulator stopped" in out


# --------------------------------------------------------------------------- as the manuals say
def _dashboard(host: str, *lines: str) -> list[str]:
    import socket

    with socket.create_connection((host, 29999), timeout=2) as s:
        f = s.makefile("rwb")
        f.readline()  # greeting
        out = []
        for line in lines:
            f.write(line.encode() + b"\n")
            f.flush()
            out.append(f.readline().decode().strip())
        return out


def test_polyscope_below_5_6_does_not_understand_the_remote_control_query(emu):
    emu.set_version("5.4.3.77777")
    version, remote = _dashboard(emu.host, "PolyscopeVersion", "is in remote control")
    assert "5.4.3.77777" in version and remote.startswith("could not understand")
    emu.set_version("5.15.0.1")
    assert _dashboard(emu.host, "is in remote control") == ["true"]


def test_the_control_script_answers_is_pose_within_safety_limits(emu, control):
    emu.set_safety_box((0.1, -0.4, 0.1), (0.5, 0.4, 0.45))
    assert control.isPoseWithinSafetyLimits(HOME) is True
    assert control.isPoseWithinSafetyLimits([0.3, -0.1, 0.05, 0.0, math.pi, 0.0]) is False
    assert control.isPoseWithinSafetyLimits([0.6, 0.3, 0.2, 0.0, math.pi, 0.0]) is False


def test_a_safeguard_stop_pauses_the_program_and_its_reset_resumes_the_move(emu, control, receive):
    target = [0.38, -0.10, 0.20, 0.0, math.pi, 0.0]
    assert control.moveL(target, 0.1, 1.0, True)
    assert wait_for(lambda: emu.state()["moving"], 2)
    emu.safeguard_stop(True)
    assert wait_for(lambda: receive.getSafetyMode() == 5, 2)
    assert receive.getSafetyStatusBits() >> 4 & 1 and receive.getRuntimeState() == 4
    time.sleep(0.2)
    assert not emu.state()["moving"] and emu.state()["script_running"]
    emu.safeguard_stop(False)
    assert wait_for(lambda: np.allclose(receive.getActualTCPPose(), target, atol=1e-4), 3)
    assert receive.getSafetyMode() == 1


def test_a_watchdog_trip_stops_the_program_and_a_new_script_starts_it_again(emu, control):
    assert control.setWatchdog(5.0)  # 0.2 s; nobody kicks it here
    assert wait_for(lambda: emu.state()["watchdog_trips"] == 1, 2)
    assert wait_for(lambda: not control.isProgramRunning(), 2)  # the client's view lags
    assert control.reuploadScript()
    assert wait_for(control.isProgramRunning, 3)
    assert emu.state()["watchdog_hz"] is None  # the new program has no watchdog yet


def test_reset_gives_a_fresh_controller(emu):
    emu.protective_stop()
    emu.set_remote_control(False)
    emu.reset()
    st = emu.state()
    assert not st["protective_stop"] and st["remote"] and st["moves_started"] == 0
    np.testing.assert_allclose(st["pose"], HOME, atol=1e-9)
