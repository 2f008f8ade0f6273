"""RobotiqModbusGripper (real pymodbus serial client, RTU framing over a loopback socket)
against the Robotiq emulator: activation, grasping, faults, silence, keep-alive, the hub."""

from __future__ import annotations

import time

import pytest
from pymodbus import FramerType
from pymodbus.client import ModbusSerialClient

from spectrogui.core.acquisition.hub import GRIPPER, SPECTRUM, AcquisitionHub
from spectrogui.devices.base import (
    DeviceConfigError,
    DeviceDisconnected,
    DeviceError,
    DeviceFault,
    DeviceNotFound,
    DeviceState,
    DeviceTimeout,
    GripperStatus,
    ObjectDetection,
)
from spectrogui.devices.emulators.robotiq import RobotiqEmulator
from spectrogui.devices.robotiq import registers as R
from spectrogui.devices.robotiq.modbus import RobotiqModbusGripper
from spectrogui.devices.sim import build_sim_rig

from .emulator_helpers import answers, status_timeout
from .waiting import wait_for

FAULT_CODES = [0x05, 0x07, 0x08, 0x09, *range(0x0A, 0x10)]


def url(emu: RobotiqEmulator) -> str:
    return f"socket://127.0.0.1:{emu.modbus_port}"


@pytest.fixture
def emu():
    with RobotiqEmulator(object_width_mm=None, activation_s=0.2) as e:
        yield e


@pytest.fixture
def grip(emu):
    g = RobotiqModbusGripper(url(emu))
    g.open()
    yield g
    g.close()
    assert not g.poll_thread_alive


def settled(g, timeout: float = 5.0) -> GripperStatus:
    """Wait for the fingers to stop after the command just issued; return that status."""
    since = time.monotonic_ns()  # only a status read after the command counts
    got = []

    def done():
        s = g.status()
        got[:] = [s]
        return s.device_time_ns > since and not s.moving

    assert wait_for(done, timeout)
    return got[0]


def raw_client(emu: RobotiqEmulator) -> ModbusSerialClient:
    c = ModbusSerialClient(url(emu), framer=FramerType.RTU, baudrate=115200, timeout=0.5, retries=0)
    assert c.connect()
    return c


# --------------------------------------------------------------------------- life cycle
def test_open_reports_identity_and_a_decoded_status(grip, emu):
    ident = grip.identity
    assert ident.model == "Robotiq 2F-85" and ident.backend == "modbus-rtu"
    assert str(emu.modbus_port) in ident.serial and "id 9" in ident.serial
    assert grip.state is DeviceState.OPEN and grip.poll_thread_alive
    s = grip.status()
    assert isinstance(s, GripperStatus)
    assert not s.activated and s.position_mm == pytest.approx(85.0) and s.fault == 0


def test_activation_waits_for_gsta_3(grip, emu):
    assert not emu.state.activated
    t0 = time.monotonic()
    grip.activate()
    assert time.monotonic() - t0 >= 0.15  # the emulator's routine takes 0.2 s
    assert emu.state.activated and emu.state.command.rACT
    assert grip.status().activated
    grip.activate()  # already activated: returns at once, nothing is reset
    assert emu.state.activated


def test_a_slow_activation_is_a_timeout_and_activating_again_waits_for_it():
    with RobotiqEmulator(activation_s=1.0) as emu:
        g = RobotiqModbusGripper(url(emu))
        g.open()
        try:
            with pytest.raises(DeviceTimeout, match="may still be finishing") as info:
                g.activate(timeout_s=0.3)
            assert "activate again" in info.value.hint
            assert emu.state.activating
            requests = emu.state.command
            g.activate()  # waits for the routine still running: no new reset
            assert g.status().activated and emu.state.command == requests
        finally:
            g.close()


def test_the_default_activation_timeout_is_generous():
    import inspect

    # The manual gives no bound: the driver waits 20 s before giving up, not 5 s.
    default = inspect.signature(RobotiqModbusGripper.activate).parameters["timeout_s"].default
    assert default >= 20.0


def test_move_on_a_gripper_never_activated_is_refused_without_sending(grip, emu):
    before = emu.state.command
    with pytest.raises(DeviceFault, match="fault 0x07: activate first") as info:
        grip.close_fingers()
    assert info.value.code == 0x07
    assert emu.state.command == before and emu.state.fault == 0  # nothing was sent
    s = grip.status()
    assert not s.moving and not s.activated
    grip.activate()
    grip.close_fingers()
    assert settled(grip).position_mm < 1.0


# --------------------------------------------------------------------------- grasping
def test_close_on_an_object_stops_at_its_width_and_holds_it(grip, emu):
    emu.place_object(60.0)
    grip.activate()
    grip.close_fingers(speed=1.0)  # the paper's "2.5 %"
    assert wait_for(lambda: grip.status().moving, 2)  # on the way: gOBJ = 0
    assert grip.status().object is ObjectDetection.MOVING
    s = settled(grip)
    assert s.object is ObjectDetection.CONTACT_CLOSING and s.object_held
    assert s.position_mm == pytest.approx(60.0, abs=0.4)
    assert s.requested_mm == pytest.approx(0.0)
    assert s.force_n == pytest.approx(25.0, abs=0.5)  # rFR 6 on the 20-235 N scale
    assert emu.state.command.rFR == 6
    assert s.current_ma > 0
    assert emu.state.object == 2 and emu.state.position_mm == pytest.approx(60.0)


def test_an_object_slipping_out_shows_as_no_longer_held_and_the_fingers_close(grip, emu):
    grip.activate()
    grip.close_fingers(speed=1.0)
    settled(grip)
    with pytest.raises(RuntimeError, match="holds no object"):
        emu.slip()  # nothing between the fingers: nothing to slip
    grip.open_fingers()
    settled(grip)
    emu.place_object(60.0)
    grip.close_fingers(speed=1.0)
    assert settled(grip).object_held
    emu.slip()
    assert wait_for(lambda: not grip.status().object_held, 1)  # gOBJ 0: they move on
    s = settled(grip)
    assert s.object is ObjectDetection.AT_POSITION and not s.object_held
    assert s.position_mm <= 1.0


def test_a_harder_squeeze_draws_more_current_and_soft_objects_give_a_little(grip, emu):
    emu.place_object(60.0, hardness=0.2)
    grip.activate()
    grip.close_fingers(force_n=20.0)
    gentle = settled(grip)
    grip.open_fingers()
    settled(grip)
    grip.close_fingers(force_n=200.0)
    firm = settled(grip)
    assert gentle.object_held and firm.object_held
    assert 54.0 < firm.position_mm < gentle.position_mm < 60.0
    assert firm.current_ma > gentle.current_ma > 0


def test_close_without_an_object_closes_fully_and_open_opens(grip, emu):
    grip.activate()
    grip.close_fingers()
    s = settled(grip)
    assert s.object is ObjectDetection.AT_POSITION and not s.object_held
    assert s.position_mm <= 1.0
    grip.open_fingers()
    s = settled(grip)
    assert s.object is ObjectDetection.AT_POSITION and s.position_mm == pytest.approx(85.0)
    assert s.current_ma == 0


def test_opening_inside_a_hollow_object_is_contact_while_opening(grip, emu):
    grip.activate()
    grip.move(10.0)
    settled(grip)
    emu.place_object(40.0, inside=True)
    grip.open_fingers()
    s = settled(grip)
    assert s.object is ObjectDetection.CONTACT_OPENING
    assert s.position_mm == pytest.approx(40.0, abs=0.4)


def test_stop_freezes_the_fingers_mid_way_and_keeps_a_grip(grip, emu):
    grip.activate()
    grip.move(0.0, speed=0.0)  # 20 mm/s: 4 s for the full stroke
    assert wait_for(lambda: grip.status().position_mm < 80.0, 3)
    grip.stop()
    first = settled(grip)
    time.sleep(0.3)
    later = grip.status()
    assert 5.0 < first.position_mm < 80.0
    assert later.position_mm == pytest.approx(first.position_mm, abs=0.4)
    assert not later.moving and not later.object_held
    # A grip made before stop() is kept.
    emu.place_object(50.0)
    grip.close_fingers()
    assert settled(grip).object_held
    grip.stop()
    time.sleep(0.1)
    assert grip.status().object_held and emu.state.position_mm == pytest.approx(50.0)


def test_bad_move_values_are_config_errors(grip):
    with pytest.raises(DeviceConfigError, match="opening 90 mm is outside"):
        grip.move(90)
    with pytest.raises(DeviceConfigError, match="force 300 N"):
        grip.move(10, force_n=300)
    with pytest.raises(DeviceConfigError, match="force 5.9 N is outside the allowed range 20-235"):
        grip.move(10, force_n=5.9)  # the old "2.5 % of 235 N": below the 2F-85's minimum


# --------------------------------------------------------------------------- faults
@pytest.mark.parametrize("code", FAULT_CODES, ids=[f"0x{c:02X}" for c in FAULT_CODES])
def test_each_fault_surfaces_with_its_code_and_message_and_clears(grip, emu, code):
    grip.activate()
    emu.inject_fault(code)
    with pytest.raises(DeviceFault) as info:
        grip.move(40.0)
    err = info.value
    assert err.code == code
    assert f"fault 0x{code:02X}: {R.FAULT_MESSAGES[code]}" in str(err)
    assert grip.last_error is err
    assert wait_for(lambda: grip.status().fault == code)
    s = grip.status()
    assert s.fault_message == R.FAULT_MESSAGES[code] and grip.state is DeviceState.FAULT
    if code in R.MAJOR_FAULTS:
        assert not s.activated
        with pytest.raises(DeviceFault):
            grip.activate()  # a major fault needs clear_fault, not activate
    if code == 0x08:
        with pytest.raises(DeviceFault, match="cool down"):
            grip.clear_fault()  # still hot: nothing to do but wait
        emu.cool_down()
    grip.clear_fault()
    s = grip.status()
    assert s.fault == 0 and s.activated and grip.state is DeviceState.OPEN
    grip.move(40.0)
    assert settled(grip).position_mm == pytest.approx(40.0, abs=0.4)


@pytest.mark.parametrize("code", [0x05, 0x07, 0x08, 0x09])
def test_clearing_a_minor_fault_does_not_move_the_fingers_or_drop_the_object(grip, emu, code):
    emu.place_object(40.0)
    grip.activate()
    grip.close_fingers()
    assert settled(grip).object_held
    emu.inject_fault(code)
    assert wait_for(lambda: grip.status().fault == code)
    if code == 0x08:
        with pytest.raises(DeviceFault, match="0x08"):
            grip.clear_fault()
        emu.cool_down()
    grip.clear_fault()
    time.sleep(0.1)
    st = emu.state
    assert st.fault == 0 and st.activated and not st.moving and not st.activating
    assert st.position_mm == pytest.approx(40.0)  # no activation sweep: still held
    assert grip.status().object_held


def test_activation_in_progress_refuses_a_move_with_0x05():
    with RobotiqEmulator(activation_s=1.0) as emu:
        g = RobotiqModbusGripper(url(emu))
        g.open()
        other = raw_client(emu)  # another master starts the activation routine
        try:
            other.write_registers(
                R.COMMAND_ADDRESS, R.encode_command(R.Command(rACT=True)), device_id=9
            )
            with pytest.raises(DeviceFault, match="0x05") as info:
                g.move(20.0)
            assert info.value.code == 0x05
            g.activate()  # waits for the routine already running
            assert g.status().activated
        finally:
            other.close()
            g.close()


def test_clear_fault_without_a_fault_does_not_reset(grip, emu):
    grip.activate()
    emu.place_object(30.0)
    grip.close_fingers()
    assert settled(grip).object_held
    command_before = emu.state.command
    grip.clear_fault()
    assert emu.state.command == command_before and grip.status().object_held


# --------------------------------------------------------------------------- link problems
def test_silence_is_a_timeout_within_a_second_and_recovers(grip, emu):
    grip.activate()
    emu.set_silent(True)
    err = status_timeout(grip)
    assert str(emu.modbus_port) in str(err) and "no answer" in str(err)
    t0 = time.monotonic()
    with pytest.raises(DeviceTimeout):
        grip.move(30.0)  # a command does not hang either
    assert time.monotonic() - t0 < 2.0
    emu.set_silent(False)
    assert wait_for(lambda: answers(grip), 3)
    grip.move(30.0)
    assert settled(grip).position_mm == pytest.approx(30.0, abs=0.4)


def test_a_cut_cable_longer_than_1s_leaves_the_no_communication_fault(grip, emu):
    grip.activate()
    emu.set_silent(True, deaf=True)
    time.sleep(1.3)
    emu.set_silent(False)
    assert wait_for(lambda: _status_or_none(grip) is not None and grip.status().fault == 0x09, 3)
    with pytest.raises(DeviceFault, match="0x09: no communication for 1 s"):
        grip.move(20.0)
    grip.clear_fault()
    assert grip.status().fault == 0 and grip.status().activated


def _status_or_none(g):
    try:
        return g.status()
    except DeviceError:
        return None


def test_the_poll_thread_keeps_the_comm_fault_away_while_idle(emu):
    g = RobotiqModbusGripper(url(emu), poll_hz=20.0)
    g.open()
    g.activate()
    before = emu.state.requests
    time.sleep(1.6)  # idle: no command for longer than the gripper's 1 s watchdog
    assert emu.state.fault == 0 and g.status().fault == 0
    assert emu.state.requests - before >= 10  # ~20 Hz of status reads
    g.close()
    # Control: without the poll thread the same idle time trips the watchdog.
    c = raw_client(emu)
    try:
        c.read_input_registers(R.STATUS_ADDRESS, count=3, device_id=9)
        time.sleep(1.3)
        rr = c.read_input_registers(R.STATUS_ADDRESS, count=3, device_id=9)
        assert R.decode_status(rr.registers).gFLT == 0x09
    finally:
        c.close()


def test_emulator_gone_is_a_disconnect_naming_the_port(emu):
    g = RobotiqModbusGripper(url(emu))
    g.open()
    port = emu.modbus_port
    try:
        emu.stop()

        def disconnected():
            try:
                g.status()
            except DeviceDisconnected as err:
                disconnected.err = err
                return True
            except DeviceTimeout:
                return False
            return False

        assert wait_for(disconnected, 3)
        assert f"socket://127.0.0.1:{port}" in str(disconnected.err)
    finally:
        g.close()
    with pytest.raises(DeviceDisconnected, match="is not open"):
        g.status()


def test_open_failures_say_what_is_wrong(emu):
    port = emu.modbus_port
    emu.stop()
    with pytest.raises(DeviceNotFound, match=f"cannot open socket://127.0.0.1:{port}"):
        RobotiqModbusGripper(f"socket://127.0.0.1:{port}").open()
    with pytest.raises(DeviceNotFound, match="does not exist"):
        RobotiqModbusGripper("/dev/ttyNO_SUCH_ADAPTER").open()


def test_wrong_device_id_is_not_found():
    with RobotiqEmulator() as emu:
        g = RobotiqModbusGripper(url(emu), device_id=3)
        with pytest.raises(DeviceNotFound, match="device id 3"):
            g.open()
        assert not g.is_open


def test_bad_settings_are_config_errors():
    with pytest.raises(DeviceConfigError, match="device id 0"):
        RobotiqModbusGripper("/dev/ttyUSB0", device_id=0)
    with pytest.raises(DeviceConfigError, match="poll rate 0.5 Hz is too low"):
        RobotiqModbusGripper("/dev/ttyUSB0", poll_hz=0.5)
    with pytest.raises(DeviceConfigError, match="not a port name"):
        RobotiqModbusGripper("  ")


def test_close_is_idempotent_and_reopen_works(grip, emu):
    grip.activate()
    grip.close()
    grip.close()
    assert grip.state is DeviceState.CLOSED and not grip.poll_thread_alive
    grip.open()
    assert grip.status().activated  # the gripper kept its activation


# --------------------------------------------------------------------------- emulator details
def test_emulator_refuses_writes_to_status_registers_and_runs_automatic_release(emu):
    c = raw_client(emu)
    try:
        rr = c.write_registers(R.STATUS_ADDRESS, [0, 0, 0], device_id=9)
        assert rr.isError()
        c.write_registers(R.COMMAND_ADDRESS, R.encode_command(R.Command(rACT=True)), device_id=9)
        assert wait_for(lambda: emu.state.activated, 2)
        c.write_registers(
            R.COMMAND_ADDRESS,
            R.encode_command(R.Command(rACT=True, rGTO=True, rPR=60, rSP=255)),
            device_id=9,
        )
        assert wait_for(lambda: not emu.state.moving, 2)
        c.write_registers(
            R.COMMAND_ADDRESS,
            R.encode_command(R.Command(rACT=True, rATR=True, rARD=True)),
            device_id=9,
        )

        def fault():
            return R.decode_status(
                c.read_input_registers(R.STATUS_ADDRESS, count=3, device_id=9).registers
            ).gFLT

        assert fault() == 0x0B  # automatic release in progress
        assert wait_for(lambda: fault() == 0x0F, 5)  # completed: fingers fully open
        assert emu.state.position_mm == pytest.approx(85.0)
        rr = c.read_holding_registers(R.COMMAND_ADDRESS, count=3, device_id=9)
        assert R.decode_command(rr.registers).rATR
    finally:
        c.close()


# --------------------------------------------------------------------------- in the hub
def test_driver_runs_as_the_hub_gripper_stream_through_silence(emu):
    emu.place_object(55.0)
    rig = build_sim_rig(seed=3, spectrometer_rate_hz=20.0, camera_fps=5.0)
    rig.gripper = RobotiqModbusGripper(url(emu), name="gripper")
    hub = AcquisitionHub(rig, reconnect_interval_s=0.5)
    try:
        hub.start()
        assert wait_for(lambda: hub.stats()[GRIPPER].count > 10, 5)
        assert isinstance(hub.latest(GRIPPER).data, GripperStatus)
        rig.gripper.activate()
        rig.gripper.close_fingers()
        assert wait_for(lambda: hub.latest(GRIPPER).data.object_held, 5)
        assert hub.latest(GRIPPER).data.position_mm == pytest.approx(55.0, abs=0.4)
        assert hub.stats()[GRIPPER].state == "running"

        emu.set_silent(True)
        assert wait_for(lambda: hub.stats()[GRIPPER].state in ("error", "reconnecting"), 3)
        stats = hub.stats()[GRIPPER]
        assert "no answer" in stats.error and str(emu.modbus_port) in stats.error
        spectra = hub.stats()[SPECTRUM].count
        time.sleep(0.5)
        assert hub.stats()[SPECTRUM].count > spectra  # the other streams keep running
        events = hub.drain_events()
        assert any(e.stream == GRIPPER and e.kind == "error" for e in events)

        emu.set_silent(False)
        assert wait_for(lambda: hub.stats()[GRIPPER].state == "running", 5)
        count = hub.stats()[GRIPPER].count
        assert wait_for(lambda: hub.stats()[GRIPPER].count > count + 5, 3)
        assert hub.latest(GRIPPER).data.object_held  # the grip survived the silence
    finally:
        hub.stop()
    assert not rig.gripper.poll_thread_alive


def test_hub_reconnects_the_gripper_after_the_link_comes_back(emu):
    port = emu.modbus_port
    rig = build_sim_rig(seed=4, spectrometer_rate_hz=20.0, camera_fps=5.0)
    rig.gripper = RobotiqModbusGripper(url(emu), name="gripper")
    hub = AcquisitionHub(rig, reconnect_interval_s=0.3)
    second = None
    try:
        hub.start()
        assert wait_for(lambda: hub.stats()[GRIPPER].state == "running", 5)
        emu.stop()  # the forwarder went away: connection refused from now on
        assert wait_for(lambda: hub.stats()[GRIPPER].state == "reconnecting", 5)
        assert f"127.0.0.1:{port}" in hub.stats()[GRIPPER].error
        second = RobotiqEmulator(modbus_port=port, activation_s=0.1).start()
        assert wait_for(lambda: hub.stats()[GRIPPER].state == "running", 8)
        assert any(
            e.kind == "info" and "reconnected" in e.message
            for e in hub.drain_events()
            if e.stream == GRIPPER
        )
        rig.gripper.activate()
        assert wait_for(lambda: hub.latest(GRIPPER).data.activated, 3)
    finally:
        hub.stop()
        if second is not None:
            second.stop()


# --------------------------------------------------------------------------- the model alone
class FakeClock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def test_model_moves_at_the_commanded_speed_and_delays_a_move_during_activation():
    from spectrogui.devices.emulators.robotiq import GripperModel

    clock = FakeClock()
    m = GripperModel(activation_s=0.5, clock=clock)
    m.write_command(R.Command(rACT=True, rGTO=True, rPR=255, rSP=0))  # go-to while activating
    assert m.read_status().gFLT == 0x05 and m.read_status().gSTA == 1
    clock.t += 0.5
    assert m.read_status().gSTA == 3 and m.read_status().gFLT == 0  # the delayed move starts
    clock.t += 1.0
    assert m.state.position_mm == pytest.approx(85.0 - 20.0)  # rSP 0: 20 mm/s
    m.write_command(R.Command(rACT=True, rGTO=True, rPR=0, rSP=255))
    clock.t += 0.1
    assert m.state.position_mm == pytest.approx(65.0 + 15.0)  # rSP 255: 150 mm/s
    assert m.read_status().gOBJ == 0
    clock.t += 1.0
    assert m.read_status().gOBJ == 3 and m.state.position_mm == 85.0


def test_model_watchdog_trips_after_the_gap_and_can_be_disabled():
    from spectrogui.devices.emulators.robotiq import GripperModel

    clock = FakeClock()
    on = GripperModel(clock=clock)
    off = GripperModel(clock=clock, comm_timeout_s=None)
    for m in (on, off):
        m.note_request()
    clock.t += 0.9
    for m in (on, off):
        m.note_request()
    assert on.read_status().gFLT == 0
    clock.t += 1.1
    for m in (on, off):
        m.note_request()
    assert on.read_status().gFLT == 0x09 and off.read_status().gFLT == 0
    on.write_command(R.Command(rACT=True))  # rising edge of rACT clears it
    assert on.read_status().gFLT == 0


def test_the_ur_tool_port_hints_name_the_urcap_conflict_and_tool_io_settings():
    g = RobotiqModbusGripper("socket://192.168.1.10:54321")
    hint = g._no_answer_hint()
    for words in ("Tool Communication Forwarder", "Robotiq Grippers URCap", "63352", "115200"):
        assert words in hint
    for words in ("RX idle 1.5", "TX idle 3.5", "24 V", "security settings"):
        assert words in hint
    assert "Forwarder" not in RobotiqModbusGripper("/dev/ttyUSB0")._no_answer_hint()
