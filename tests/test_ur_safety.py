"""What the app tells the operator for each safety state a UR controller reports."""

from __future__ import annotations

import pytest

from spectrogui.devices.ur.safety import SAFETY_BITS, stop_reason


def bits(*names: str) -> int:
    return sum(1 << SAFETY_BITS[n] for n in names)


@pytest.mark.parametrize(
    ("link", "mode", "reason", "hint"),
    [
        ({"safety_bits": bits("protective")}, "protective_stop", "protective stop", "release"),
        ({"safety_mode": 5}, "safeguard_stop", "safeguard stop", "safeguard input"),
        ({"safety_mode": 12}, "safeguard_stop", "safeguard stop", "safeguard input"),
        ({"safety_bits": bits("robot_estop")}, "emergency_stop", "emergency stop", "button"),
        ({"safety_mode": 9}, "fault", "fault", "restart the safety system"),
        ({"safety_mode": 13}, "three_position_enabling_stop", "enabling device", "middle"),
        ({"safety_bits": bits("recovery")}, "recovery", "recovery mode", "inside its limits"),
        ({"robot_mode": 3}, "power_off", "powered off", "Power the arm on"),
        ({"robot_mode": 5}, "idle", "brakes engaged", "release the brakes"),
    ],
)
def test_each_stop_the_controller_reports_is_named_with_how_to_clear_it(link, mode, reason, hint):
    got_mode, got_reason, got_hint = stop_reason({"robot_mode": 7, **link})
    assert got_mode == mode
    assert reason in got_reason and hint in got_hint


def test_an_emergency_stop_is_reported_before_a_protective_stop_it_causes():
    mode, _, _ = stop_reason({"safety_bits": bits("protective", "estop"), "robot_mode": 7})
    assert mode == "emergency_stop"


def test_a_running_arm_in_normal_or_reduced_mode_may_move():
    assert stop_reason({"safety_bits": 0, "safety_mode": 1, "robot_mode": 7}) == ("", "", "")
    assert stop_reason({"safety_bits": bits("reduced"), "robot_mode": 7}) == ("", "", "")
    assert stop_reason({}) == ("", "", "")  # nothing reported yet: nothing stops it
