"""What both Robotiq drivers share: decoded registers -> :class:`GripperStatus`, fault
errors, and the range checks of a move request (same messages as the simulated gripper)."""

from __future__ import annotations

import math
import threading

from spectrogui.devices.base import DeviceConfigError, DeviceFault, GripperStatus, ObjectDetection
from spectrogui.devices.robotiq.registers import (
    CURRENT_MA_PER_UNIT,
    MAX_FORCE_N,
    MAX_OPENING_MM,
    MIN_FORCE_N,
    OpeningScale,
    Status,
    byte_to_force,
    fault_hint,
    fault_message,
    position_to_mm,
)

__all__ = ["StatusTracker", "fault_error", "check_move_args"]


def fault_error(code: int, device: str) -> DeviceFault:
    """The :class:`DeviceFault` for gFLT ``code``: ``"<device>: fault 0x0E: overcurrent
    triggered. Clear the fault ..."``, with ``.code`` set."""
    return DeviceFault(
        f"fault 0x{code:02X}: {fault_message(code)}.",
        code=code,
        device=device,
        hint=fault_hint(code),
    )


def check_move_args(device: str, opening_mm, speed, force_n) -> tuple[float, float, float]:
    """Validate a move request; returns floats or raises :class:`DeviceConfigError`."""
    out = []
    for label, value, lo, hi, unit in (
        ("opening", opening_mm, 0.0, MAX_OPENING_MM, "mm"),
        ("speed", speed, 0.0, 1.0, ""),
        # The 2F-85 cannot grip more gently than its minimum: refuse rather than round up.
        ("force", force_n, MIN_FORCE_N, MAX_FORCE_N, "N"),
    ):
        try:
            ok = math.isfinite(float(value)) and lo <= float(value) <= hi
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise DeviceConfigError(
                f"{label} {value!r} {unit} is outside the allowed range {lo:g}-{hi:g} {unit}.",
                device=device,
                hint=f"Choose a {label} from {lo:g} to {hi:g} {unit}.",
            )
        out.append(float(value))
    return out[0], out[1], out[2]


class StatusTracker:
    """Turns successive decoded :class:`Status` into :class:`GripperStatus`.

    The gripper's gOBJ is meaningless while gGTO=0 (after a stop), so the tracker keeps the
    last contact seen while gGTO=1: a grip made before :meth:`Gripper.stop` still reads as
    held, as on the simulated gripper. ``force_n`` is the commanded force while the fingers
    rest on an object (the 2F-85 has no force sensor), else 0.
    """

    def __init__(self, scale: OpeningScale | None = None) -> None:
        #: This unit's position counts at its ends (see :class:`OpeningScale`).
        self.scale = scale or OpeningScale()
        self._lock = threading.Lock()
        self._kept: ObjectDetection | None = None
        self._force_byte = 0

    def commanded(self, force_byte: int) -> None:
        """A new motion was commanded with force byte ``force_byte``: forget the old grip."""
        with self._lock:
            self._force_byte = int(force_byte)
            self._kept = None

    def reset(self) -> None:
        """The gripper was reset or re-activated: no grip."""
        with self._lock:
            self._kept = None

    def convert(self, st: Status, t_ns: int, *, current: bool = True) -> GripperStatus:
        """``st`` read at ``t_ns`` -> :class:`GripperStatus` (``current=False``: the
        protocol does not report current, ``current_ma`` is 0)."""
        with self._lock:
            if st.gGTO:
                obj = ObjectDetection(st.gOBJ)
                self._kept = (
                    obj
                    if obj in (ObjectDetection.CONTACT_CLOSING, ObjectDetection.CONTACT_OPENING)
                    else None
                )
                moving = obj is ObjectDetection.MOVING
            else:
                obj = self._kept or ObjectDetection.AT_POSITION
                moving = False
            force = (
                byte_to_force(self._force_byte)
                if obj in (ObjectDetection.CONTACT_CLOSING, ObjectDetection.CONTACT_OPENING)
                else 0.0
            )
        moving = moving or st.gSTA == 1  # the activation routine moves the fingers
        return GripperStatus(
            activated=st.activated,
            moving=moving,
            object=obj,
            position_mm=position_to_mm(st.gPO, self.scale),
            requested_mm=position_to_mm(st.gPR, self.scale),
            force_n=force,
            current_ma=st.gCU * CURRENT_MA_PER_UNIT if current else 0.0,
            fault=st.gFLT,
            fault_message=fault_message(st.gFLT),
            device_time_ns=t_ns,
        )
