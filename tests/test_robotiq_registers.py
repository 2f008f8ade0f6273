"""Robotiq 2F-85 register encoding: command/status bytes, units, fault table."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from spectrogui.devices.base import DeviceFault, ObjectDetection
from spectrogui.devices.robotiq import registers as R
from spectrogui.devices.robotiq.status import StatusTracker, fault_error

byte = st.integers(0, 255)


def test_activation_and_move_commands_have_the_documented_bytes():
    assert R.encode_command(R.Command()) == [0, 0, 0]
    assert R.encode_command(R.Command(rACT=True)) == [0x0100, 0, 0]
    # rACT + rGTO, close fully (255), full speed (255), force byte 6 (the paper's 2.5 %).
    assert R.encode_command(R.Command(rACT=True, rGTO=True, rPR=255, rSP=255, rFR=6)) == [
        0x0900,
        0x00FF,
        0xFF06,
    ]
    assert R.encode_command(R.Command(rACT=True, rATR=True, rARD=True)) == [0x3100, 0, 0]


@given(
    act=st.booleans(),
    gto=st.booleans(),
    atr=st.booleans(),
    ard=st.booleans(),
    pr=byte,
    sp=byte,
    fr=byte,
)
def test_command_round_trips(act, gto, atr, ard, pr, sp, fr):
    cmd = R.Command(rACT=act, rGTO=gto, rATR=atr, rARD=ard, rPR=pr, rSP=sp, rFR=fr)
    regs = R.encode_command(cmd)
    assert all(0 <= r <= 0xFFFF for r in regs)
    assert R.decode_command(regs) == cmd


def test_status_bytes_decode_as_the_manual_says():
    # 0x11 -> activation in progress, 0x31 -> activated (hardware.md).
    assert R.decode_status([0x1100, 0, 0]).gSTA == 1
    activated = R.decode_status([0x3100, 0, 0])
    assert activated.gACT and activated.gSTA == 3 and activated.activated
    # gGTO, gOBJ=2 (contact while closing), fault 0x0E with kFLT 0x2, gPR 255, gPO 75, gCU 3.
    st_ = R.decode_status([0xB900, 0x2EFF, 0x4B03])
    assert st_.gGTO and st_.gOBJ == 2 and st_.gFLT == 0x0E and st_.kFLT == 2
    assert (st_.gPR, st_.gPO, st_.gCU) == (255, 75, 3)
    # gPO 75 on a typical unit (3 open .. 230 closed): (230 - 75) / 227 * 85 mm.
    assert st_.position_mm() == pytest.approx(58.04, abs=0.01) and st_.current_ma == 30.0


@given(
    act=st.booleans(),
    gto=st.booleans(),
    sta=st.integers(0, 3),
    obj=st.integers(0, 3),
    flt=st.integers(0, 15),
    kflt=st.integers(0, 15),
    pr=byte,
    po=byte,
    cu=byte,
)
def test_status_round_trips(act, gto, sta, obj, flt, kflt, pr, po, cu):
    status = R.Status(
        gACT=act, gGTO=gto, gSTA=sta, gOBJ=obj, gFLT=flt, kFLT=kflt, gPR=pr, gPO=po, gCU=cu
    )
    assert R.decode_status(R.encode_status(status)) == status


def test_bad_register_values_are_refused_with_a_clear_message():
    with pytest.raises(ValueError, match="rPR must be an integer from 0 to 255"):
        R.encode_command(R.Command(rPR=256))
    with pytest.raises(ValueError, match="3 16-bit registers"):
        R.decode_status([0, 0])
    with pytest.raises(ValueError, match="3 16-bit registers"):
        R.decode_command([0, 0x10000, 0])


def test_position_counts_run_between_the_units_ends_not_0_to_255():
    # A typical 2F-85: about 3 fully open (85 mm), about 230 fully closed (0 mm).
    assert R.position_to_mm(3) == pytest.approx(85.0) and R.position_to_mm(230) == 0.0
    assert R.position_to_mm(0) == 85.0 and R.position_to_mm(255) == 0.0  # beyond the ends
    # Fully open / closed requests go to the ends of the register so any unit gets there.
    assert R.mm_to_position(85.0) == 0 and R.mm_to_position(0.0) == 255
    assert R.mm_to_position(40.0) == 123  # 230 - 40 * 227 / 85
    assert R.mm_to_position(120.0) == 0 and R.mm_to_position(-3.0) == 255
    with pytest.raises(ValueError, match="finite"):
        R.mm_to_position(float("nan"))


def test_a_calibrated_unit_reads_its_own_ends_as_85_and_0_mm():
    unit = R.OpeningScale(open_count=6, closed_count=226)
    assert R.position_to_mm(6, unit) == pytest.approx(85.0)
    assert R.position_to_mm(226, unit) == 0.0
    assert R.position_to_mm(226) == pytest.approx(1.5, abs=0.01)  # the typical scale is off
    assert R.mm_to_position(42.5, unit) == 116
    with pytest.raises(ValueError, match="at least 100 counts"):
        R.OpeningScale(open_count=100, closed_count=150)


@given(st.floats(0.5, 84.5))
def test_position_round_trip_is_within_half_a_count(mm):
    half_count_mm = 85.0 / 227 / 2
    assert abs(R.position_to_mm(R.mm_to_position(mm)) - mm) <= half_count_mm + 1e-9


def test_force_runs_from_20_to_235_n_and_the_papers_2_5_percent_is_about_25_n():
    assert R.byte_to_force(0) == 20.0 and R.byte_to_force(255) == 235.0  # 0 = minimum force
    assert R.force_to_byte(235.0) == 255 and R.force_to_byte(20.0) == 0
    assert R.force_to_byte(5.9) == 0  # below the minimum: the minimum
    threshold = R.force_from_percent(2.5)
    assert R.force_to_byte(threshold) == 6  # the paper's rFR
    assert threshold == pytest.approx(25.06, abs=0.01)
    assert R.force_to_percent(threshold) == pytest.approx(2.35, abs=0.01)  # 6 / 255
    assert R.force_to_percent(235.0) == pytest.approx(100.0)


def test_speed_scale():
    assert R.speed_to_byte(1.0) == 255 and R.speed_to_byte(0.0) == 0
    assert R.byte_to_speed_mm_s(0) == 20.0 and R.byte_to_speed_mm_s(255) == 150.0
    assert R.byte_to_speed(R.speed_to_byte(0.5)) == pytest.approx(0.5, abs=0.003)


@pytest.mark.parametrize("code", [0x05, 0x07, 0x08, 0x09, *range(0x0A, 0x10)])
def test_every_fault_code_has_a_message_and_an_error(code):
    message = R.fault_message(code)
    assert message and "unknown" not in message
    err = fault_error(code, "gripper")
    assert isinstance(err, DeviceFault) and err.code == code
    text = str(err)
    assert text.startswith(f"gripper: fault 0x{code:02X}: {message}.")
    assert err.hint and err.hint in text
    assert (code in R.MAJOR_FAULTS) == (code >= 0x0A)


def test_specific_fault_meanings():
    assert "activate first" in R.fault_message(0x07)
    assert "temperature" in R.fault_message(0x08)
    assert "no communication" in R.fault_message(0x09)
    assert "overcurrent" in R.fault_message(0x0E)
    assert R.fault_message(0) == ""
    assert R.fault_message(0x03) == "unknown fault 0x03"


def test_tracker_keeps_a_grip_across_a_stop_and_ignores_gobj_without_gto():
    tr = StatusTracker()
    tr.commanded(R.force_to_byte(25.0))
    closing = R.Status(gACT=True, gGTO=True, gSTA=3, gOBJ=0, gPR=255, gPO=30, gCU=27)
    s = tr.convert(closing, 1)
    assert s.moving and s.object is ObjectDetection.MOVING and s.force_n == 0
    held = tr.convert(R.Status(gACT=True, gGTO=True, gSTA=3, gOBJ=2, gPR=255, gPO=75, gCU=3), 2)
    assert held.object_held and not held.moving and held.force_n == pytest.approx(25.06, abs=0.01)
    assert held.position_mm == pytest.approx(58.04, abs=0.01) and held.current_ma == 30.0
    # After rGTO=0 gOBJ means nothing (here 0): the grip made before the stop is kept.
    stopped = tr.convert(R.Status(gACT=True, gGTO=False, gSTA=3, gOBJ=0, gPO=75), 3)
    assert stopped.object_held and not stopped.moving
    tr.reset()
    after_reset = tr.convert(R.Status(gACT=True, gGTO=False, gSTA=3, gOBJ=0, gPO=0), 4)
    assert after_reset.object is ObjectDetection.AT_POSITION and not after_reset.object_held
    assert tr.convert(R.Status(gACT=True, gSTA=1), 5).moving  # activation moves the fingers
