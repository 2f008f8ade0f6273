"""RobotiqSocketGripper (URCap text protocol on TCP) against the Robotiq emulator."""

from __future__ import annotations

import socket
import time

import pytest

from spectrogui.devices.base import (
    DeviceConfigError,
    DeviceError,
    DeviceFault,
    DeviceNotFound,
    DeviceState,
    GripperStatus,
    ObjectDetection,
)
from spectrogui.devices.emulators.robotiq import RobotiqEmulator
from spectrogui.devices.robotiq import registers as R
from spectrogui.devices.robotiq.urcap import RobotiqSocketGripper

from .emulator_helpers import answers, status_timeout
from .waiting import wait_for


@pytest.fixture
def emu():
    with RobotiqEmulator(modbus_port=None, socket_port=0, activation_s=0.2) as e:
        yield e


@pytest.fixture
def grip(emu):
    g = RobotiqSocketGripper("127.0.0.1", emu.socket_port)
    g.open()
    yield g
    g.close()
    assert not g.poll_thread_alive


def settled(g, timeout: float = 5.0) -> GripperStatus:
    since = time.monotonic_ns()
    got = []

    def done():
        s = g.status()
        got[:] = [s]
        return s.device_time_ns > since and not s.moving

    assert wait_for(done, timeout)
    return got[0]


def ask(sock: socket.socket, line: bytes) -> bytes:
    sock.sendall(line + b"\n")
    time.sleep(0.05)
    return sock.recv(256)


def test_emulator_speaks_the_urcap_protocol(emu):
    with socket.create_connection(("127.0.0.1", emu.socket_port), timeout=2) as s:
        assert ask(s, b"SET ACT 1") == b"ack"
        assert wait_for(lambda: emu.state.activated, 2)
        assert ask(s, b"GET STA") == b"STA 3\n"
        assert ask(s, b"SET POS 128 SPE 255 FOR 6 GTO 1") == b"ack"
        assert ask(s, b"GET PRE") == b"PRE 128\n"
        assert wait_for(lambda: not emu.state.moving, 2)
        assert ask(s, b"GET POS") == b"POS 128\n"
        assert ask(s, b"GET OBJ") == b"OBJ 3\n"
        assert ask(s, b"GET NOPE") == b"?"
        assert ask(s, b"SET POS 300") == b"?"


def test_activation_close_on_object_and_open(grip, emu):
    assert grip.identity.backend == "robotiq-urcap"
    assert not grip.status().activated
    grip.activate()
    assert grip.status().activated and emu.state.activated
    emu.place_object(45.0)
    grip.close_fingers()
    s = settled(grip)
    assert s.object is ObjectDetection.CONTACT_CLOSING and s.object_held
    assert s.position_mm == pytest.approx(45.0, abs=0.4)
    assert s.force_n == pytest.approx(25.0, abs=0.5)
    assert s.current_ma == 0.0 and emu.state.current_ma > 0  # the protocol hides current
    grip.stop()
    assert grip.status().object_held  # stop keeps the grip
    grip.open_fingers()
    s = settled(grip)
    assert s.object is ObjectDetection.AT_POSITION and s.position_mm == pytest.approx(85.0)


def test_move_before_activation_is_fault_07(grip, emu):
    with pytest.raises(DeviceFault, match="0x07: activate first") as info:
        grip.move(20.0)
    assert info.value.code == 0x07 and emu.state.fault == 0  # refused before sending
    assert not grip.status().moving
    grip.activate()
    assert grip.status().fault == 0


@pytest.mark.parametrize("code", [0x08, 0x09, 0x0A, 0x0E], ids=["0x08", "0x09", "0x0A", "0x0E"])
def test_faults_surface_and_clear(grip, emu, code):
    grip.activate()
    emu.inject_fault(code)
    with pytest.raises(DeviceFault) as info:
        grip.move(30.0)
    assert info.value.code == code and R.FAULT_MESSAGES[code] in str(info.value)
    assert wait_for(lambda: grip.status().fault == code)
    assert grip.state is DeviceState.FAULT
    if code == 0x08:
        emu.cool_down()  # over temperature clears by itself once cool
    grip.clear_fault()
    assert grip.status().fault == 0 and grip.status().activated
    grip.move(30.0)
    assert settled(grip).position_mm == pytest.approx(30.0, abs=0.4)


def test_silence_is_a_timeout_and_the_link_recovers(grip, emu):
    grip.activate()
    emu.set_silent(True)
    err = status_timeout(grip)
    assert f"127.0.0.1:{emu.socket_port}" in str(err)
    emu.set_silent(False)
    assert wait_for(lambda: answers(grip), 4)
    grip.move(50.0)
    assert settled(grip).position_mm == pytest.approx(50.0, abs=0.4)


def test_refused_connection_and_bad_settings():
    with RobotiqEmulator(modbus_port=None, socket_port=0) as emu:
        port = emu.socket_port
    with pytest.raises(
        DeviceNotFound, match=f"cannot connect to the Robotiq URCap at 127.0.0.1:{port}"
    ):
        RobotiqSocketGripper("127.0.0.1", port).open()
    with pytest.raises(DeviceConfigError, match="port 0 is outside"):
        RobotiqSocketGripper("127.0.0.1", 0)
    with pytest.raises(DeviceConfigError, match="poll rate"):
        RobotiqSocketGripper("127.0.0.1", poll_hz=1.0)


def test_an_emergency_stop_reply_says_what_it_means(grip, emu):
    emu.set_emergency_stop(True)

    def failing():
        try:
            grip.status()
        except DeviceError as err:
            failing.err = err
            return True
        return False

    assert wait_for(failing, 3)
    assert "emergency stop" in str(failing.err) and "unexpected reply" not in str(failing.err)
    emu.set_emergency_stop(False)
    assert wait_for(lambda: not failing(), 3)
