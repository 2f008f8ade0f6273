"""The 2F-85's real scales against the emulator as the manual describes the gripper:
position counts between per-unit ends (calibrated, stored in the rig file), force on the
20-235 N scale, the FC03 fallback, and CLOSE on nothing ending at once."""

from __future__ import annotations

import argparse
import time

import pytest

from spectrogui.commands import calibrate_gripper
from spectrogui.core.grasp.sequence import GraspSequence, SequenceConfig
from spectrogui.devices.base import DeviceError, GripperStatus
from spectrogui.devices.config import RigConfig
from spectrogui.devices.emulators.robotiq import RobotiqEmulator
from spectrogui.devices.factory import build_device
from spectrogui.devices.robotiq.modbus import RobotiqModbusGripper
from spectrogui.devices.robotiq.registers import OpeningScale
from spectrogui.devices.sim import build_sim_rig

from .waiting import wait_for

#: A unit whose ends differ from the typical 3 / 230 (as real ones do).
UNIT = dict(open_count=7, closed_count=224)


def url(emu: RobotiqEmulator) -> str:
    return f"socket://127.0.0.1:{emu.modbus_port}"


@pytest.fixture
def emu():
    with RobotiqEmulator(activation_s=0.05, **UNIT) as e:
        yield e


@pytest.fixture
def grip(emu):
    g = RobotiqModbusGripper(url(emu))
    g.open()
    g.activate()
    yield g
    g.close()


@pytest.fixture
def calibrated(emu):
    """The gripper as a calibrated rig file builds it: this unit's counts given."""
    g = RobotiqModbusGripper(url(emu), scale=OpeningScale(**UNIT))
    g.open()
    g.activate()
    yield g
    g.close()


def settled(g, timeout: float = 5.0) -> GripperStatus:
    since = time.monotonic_ns()
    got = []

    def done():
        s = g.status()
        got[:] = [s]
        return s.device_time_ns > since and not s.moving

    assert wait_for(done, timeout)
    return got[0]


def test_calibration_measures_the_units_own_ends(grip, emu):
    assert grip.scale == OpeningScale()  # typical until measured
    scale = grip.calibrate()
    assert (scale.open_count, scale.closed_count) == (7, 224)
    assert grip.scale == scale
    assert settled(grip).position_mm == pytest.approx(85.0)  # left open


def test_holding_a_40_mm_object_reads_40_mm(calibrated, emu):
    emu.place_object(40.0)
    calibrated.close_fingers(speed=1.0)
    s = settled(calibrated)
    assert s.object_held
    assert s.position_mm == pytest.approx(40.0, abs=1.5)


def test_asking_for_40_mm_opens_to_40_mm(calibrated, emu):
    calibrated.move(40.0)
    settled(calibrated)
    assert emu.state.position_mm == pytest.approx(40.0, abs=0.5)


def test_closing_on_nothing_reads_at_most_1_mm(calibrated, emu):
    calibrated.close_fingers(speed=1.0)
    s = settled(calibrated)
    assert not s.object_held and s.position_mm <= 1.0


def test_without_calibration_the_typical_scale_is_off_on_this_unit(grip, emu):
    grip.close_fingers(speed=1.0)
    s = settled(grip)  # the control: why the counts must be measured per unit
    assert s.position_mm > 1.0


def test_calibration_with_something_between_the_fingers_is_refused(grip, emu):
    emu.place_object(30.0)
    with pytest.raises(DeviceError, match="touched something"):
        grip.calibrate()
    assert grip.scale == OpeningScale()


def test_the_papers_2_5_percent_reads_about_25_n(grip, emu, tmp_path):
    cfg = RigConfig.load(_rig_file(tmp_path, emu, "force_percent = 2.5\n"))
    emu.place_object(50.0)
    grip.close_fingers(force_n=cfg.force_threshold_n)
    s = settled(grip)
    assert emu.state.command.rFR == 6  # the register the paper meant
    assert s.object_held and s.force_n == pytest.approx(25.0, abs=0.2)
    assert s.force_n >= cfg.force_threshold_n  # CLOSE's force test can become true


def test_a_gripper_without_fc04_is_read_with_fc03():
    with RobotiqEmulator(activation_s=0.05, fc04=False) as emu:
        g = RobotiqModbusGripper(url(emu), timeout_s=0.2)
        g.open()
        try:
            assert g.status_function_code == 3
            g.activate()
            g.move(30.0)
            assert settled(g).position_mm == pytest.approx(30.0, abs=0.5)
        finally:
            g.close()


def test_a_gripper_with_fc04_keeps_fc04(grip):
    assert grip.status_function_code == 4


def _rig_file(tmp_path, emu, extra: str = ""):
    path = tmp_path / "rig.toml"
    path.write_text(
        f'[gripper]\nbackend = "robotiq-modbus"\nport = "{url(emu)}"\n{extra}',
        encoding="utf-8",
    )
    return path


def test_calibrate_gripper_stores_the_counts_in_the_rig_file_and_the_rig_uses_them(
    emu, tmp_path, capsys
):
    path = _rig_file(tmp_path, emu, "force_percent = 2.5\n")
    assert calibrate_gripper.run(argparse.Namespace(rig=str(path), dry_run=False)) == 0
    assert "open_count=7 closed_count=224" in capsys.readouterr().out
    cfg = RigConfig.load(path)
    assert (cfg.gripper.params["open_count"], cfg.gripper.params["closed_count"]) == (7, 224)
    assert cfg.force_percent == 2.5  # the rest of the file is kept
    assert build_device(cfg, "gripper").scale == OpeningScale(7, 224)


def test_calibrate_gripper_on_a_silent_port_is_one_line(tmp_path, capsys):
    with RobotiqEmulator() as emu:
        path = _rig_file(tmp_path, emu, "timeout_s = 0.1\n")
        emu.set_silent(True)
        assert calibrate_gripper.run(argparse.Namespace(rig=str(path), dry_run=False)) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: gripper:") and "\n" not in err


def test_close_on_nothing_ends_the_grasp_at_once_with_closed_without_touching_an_object(emu):
    sim = build_sim_rig(seed=2, spectrometer_rate_hz=20.0, camera_fps=5.0)
    gripper = RobotiqModbusGripper(url(emu), scale=OpeningScale(**UNIT))
    gripper.open()
    sim.arm.open()
    seq = GraspSequence(
        sim.arm,
        gripper,
        config=SequenceConfig(speed_m_s=1.0, grip_speed=1.0, hold_s=0.0),
    )
    try:
        seq.start("kiwi/real")
        result = seq.join(30.0)
        assert result is not None and result.status == "failed"
        assert "CLOSE: the fingers closed fully without touching an object" in result.reason
        assert "did not reach" not in result.reason  # not the 10 s timeout
    finally:
        seq.close()
        gripper.close()
        sim.arm.close()
