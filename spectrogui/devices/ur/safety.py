"""What a UR controller's safety and robot state mean for the operator, Qt- and I/O-free.

The RTDE ``safety_status_bits``, ``safety_mode`` and ``robot_mode`` tables (RTDE guide) and
:func:`stop_reason`, which turns one sample of them into the stop the app reports: a mode
name for :class:`~spectrogui.devices.base.ArmState`, a reason ("is in a protective stop.")
and the one-line hint saying how to clear it on the teach pendant.
"""

from __future__ import annotations

__all__ = [
    "SAFETY_BITS",
    "SAFETY_MODES",
    "ROBOT_MODES",
    "REMOTE_HINT",
    "PSTOP_HINT",
    "ESTOP_HINT",
    "SAFEGUARD_HINT",
    "SAFETY_FAULT_HINT",
    "POWER_HINT",
    "stop_reason",
]

#: RTDE ``safety_status_bits`` (RTDE guide).
SAFETY_BITS = {
    "normal": 0,
    "reduced": 1,
    "protective": 2,
    "recovery": 3,
    "safeguard": 4,
    "system_estop": 5,
    "robot_estop": 6,
    "estop": 7,
    "violation": 8,
    "fault": 9,
    "stopped_by_safety": 10,
}
#: RTDE ``safety_mode`` values that stop the arm, with the ArmState mode name.
SAFETY_MODES = {
    2: "reduced",
    3: "protective_stop",
    4: "recovery",
    5: "safeguard_stop",
    6: "system_emergency_stop",
    7: "robot_emergency_stop",
    8: "violation",
    9: "fault",
    12: "automatic_mode_safeguard_stop",
    13: "three_position_enabling_stop",
}

#: RTDE ``robot_mode`` values.
ROBOT_MODES = {
    -1: "no_controller",
    0: "disconnected",
    1: "confirm_safety",
    2: "booting",
    3: "power_off",
    4: "power_on",
    5: "idle",
    6: "backdrive",
    7: "running",
    8: "updating_firmware",
}

REMOTE_HINT = "Switch the pendant to Remote Control (top right of the teach pendant)."
PSTOP_HINT = (
    "Check the arm's surroundings, then release the protective stop (teach "
    "pendant, or Clear protective stop in the app)."
)
ESTOP_HINT = "Release the emergency stop button, then re-enable the arm on the teach pendant."
SAFEGUARD_HINT = (
    "A safeguard input (door switch, light curtain, enabling device) stopped the arm: clear "
    "what tripped it and reset the input; the program resumes by itself."
)
SAFETY_FAULT_HINT = (
    "Read the pendant's log, fix the cause, then restart the safety system on the pendant "
    "(or power-cycle the controller) and reconnect."
)
POWER_HINT = "Power the arm on and release the brakes on the teach pendant, then reconnect."


def stop_reason(link: dict) -> tuple[str, str, str]:
    """``(mode name, stop reason, hint)`` from one controller sample ``link`` (a dict with
    ``safety_bits``, ``safety_mode``, ``robot_mode`` and the ``estop`` / ``protective``
    flags; missing keys read as normal); ``("", "", "")`` when the arm may move. Mode and
    reason follow the safety status bits, then the safety mode, then the robot mode
    (reduced mode does not stop the arm: it is not a stop here)."""
    bits = int(link.get("safety_bits") or 0)
    smode = int(link.get("safety_mode") or 1)
    rmode = link.get("robot_mode")

    def bit(name: str) -> bool:
        return bool(bits >> SAFETY_BITS[name] & 1)

    if link.get("estop") or bit("estop") or bit("robot_estop") or bit("system_estop"):
        return "emergency_stop", "is in an emergency stop.", ESTOP_HINT
    if bit("violation") or smode == 8:
        return "violation", "the safety system reports a violation.", SAFETY_FAULT_HINT
    if bit("fault") or smode == 9:
        return "fault", "the safety system reports a fault.", SAFETY_FAULT_HINT
    if link.get("protective") or bit("protective") or smode == 3:
        return "protective_stop", "is in a protective stop.", PSTOP_HINT
    if bit("safeguard") or smode in (5, 12):
        return "safeguard_stop", "is in a safeguard stop.", SAFEGUARD_HINT
    if smode == 13:
        return (
            "three_position_enabling_stop",
            "the three-position enabling device stopped the arm.",
            "Hold the enabling device in its middle position to move.",
        )
    if bit("recovery") or smode == 4:
        return (
            "recovery",
            "is in recovery mode (a joint is outside its safety limits).",
            "Move the arm back inside its limits on the teach pendant.",
        )
    if rmode is not None and int(rmode) != 7 and int(rmode) in ROBOT_MODES:
        name = ROBOT_MODES[int(rmode)]
        if int(rmode) in (3, 4, 5):
            what = {3: "is powered off", 4: "is powering on", 5: "has its brakes engaged"}
            return name, f"{what[int(rmode)]} (robot mode {name}).", POWER_HINT
        return name, f"is not ready (robot mode {name}).", "Check the teach pendant."
    return "", "", ""
