"""Robotiq 2F-85 register map: pure encode/decode, no I/O.

The gripper has three 16-bit command (output) registers at ``0x03E8..0x03EA`` and three
status (input) registers at ``0x07D0..0x07D2``. Each register carries two bytes, big-endian
(the first byte of a pair is the high byte of its register):

=========  ====================================  =====================================
byte       command (0x03E8..)                    status (0x07D0..)
=========  ====================================  =====================================
0          action: bit0 rACT, bit3 rGTO,         gripper status: bit0 gACT, bit3 gGTO,
           bit4 rATR, bit5 rARD                  bits4-5 gSTA, bits6-7 gOBJ
1          reserved                              reserved
2          reserved                              fault: low nibble gFLT (high: kFLT)
3          rPR position request 0..255           gPR echo of the position request
4          rSP speed 0..255                      gPO actual position 0..255
5          rFR force 0..255                      gCU motor current, about 10 mA per unit
=========  ====================================  =====================================

Unit conventions (from the 2F-85 manual and hardware.md; the driver and the emulator each
apply them, the simulated gripper works in mm):

* position: the counts are not millimetres. An activated 2F-85 travels from about
  :data:`DEFAULT_OPEN_COUNT` (3, fully open, 85 mm) to about :data:`DEFAULT_CLOSED_COUNT`
  (230, fingertips touching); the exact ends vary per unit, so an :class:`OpeningScale`
  measured on the gripper (``spectrogui calibrate-gripper``, stored in the rig file) maps
  counts to mm, linearly between the two ends. A request of 0 mm is rPR 255 and 85 mm is
  rPR 0: the fingers stop at their mechanical end either way.
* speed: 0..255 maps linearly to 20..150 mm/s; the driver's ``speed`` 0..1 is ``rSP/255``.
* force: 0..255 maps linearly to 20..235 N; 0 is the *minimum* force, not zero. The paper's
  "2.5 %" is 2.5 % of the register range (rFR 6), which applies about 25 N:
  :func:`force_from_percent` ``(2.5)``.
* current: ``gCU`` * 10 mA.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

__all__ = [
    "COMMAND_ADDRESS",
    "STATUS_ADDRESS",
    "REGISTER_COUNT",
    "MAX_OPENING_MM",
    "MIN_FORCE_N",
    "MAX_FORCE_N",
    "DEFAULT_OPEN_COUNT",
    "DEFAULT_CLOSED_COUNT",
    "OpeningScale",
    "MIN_SPEED_MM_S",
    "MAX_SPEED_MM_S",
    "CURRENT_MA_PER_UNIT",
    "FAULT_MESSAGES",
    "MAJOR_FAULTS",
    "GripperActivity",
    "Command",
    "Status",
    "encode_command",
    "decode_command",
    "encode_status",
    "decode_status",
    "mm_to_position",
    "position_to_mm",
    "force_to_byte",
    "byte_to_force",
    "force_from_percent",
    "force_to_percent",
    "speed_to_byte",
    "byte_to_speed",
    "byte_to_speed_mm_s",
    "fault_message",
    "fault_hint",
]

#: First command (output) register; three registers follow.
COMMAND_ADDRESS = 0x03E8
#: First status (input) register; three registers follow.
STATUS_ADDRESS = 0x07D0
#: Registers in each block.
REGISTER_COUNT = 3

MAX_OPENING_MM = 85.0
MIN_FORCE_N = 20.0  # rFR 0: the gripper's minimum grip force
MAX_FORCE_N = 235.0  # rFR 255
#: Typical gPO of an activated 2F-85 fully open / fully closed (each unit differs a little).
DEFAULT_OPEN_COUNT = 3
DEFAULT_CLOSED_COUNT = 230
MIN_SPEED_MM_S = 20.0
MAX_SPEED_MM_S = 150.0
CURRENT_MA_PER_UNIT = 10.0

#: gFLT codes and what a technician should read (Robotiq 2F-85 manual, hardware.md).
FAULT_MESSAGES: dict[int, str] = {
    0x00: "",
    0x05: "action delayed: activation must complete first",
    0x07: "activate first",
    0x08: "maximum operating temperature exceeded: let the gripper cool down",
    0x09: "no communication for 1 s",
    0x0A: "under minimum operating voltage",
    0x0B: "automatic release in progress",
    0x0C: "internal fault: contact Robotiq support",
    0x0D: "activation fault: check that nothing obstructs the fingers",
    0x0E: "overcurrent triggered",
    0x0F: "automatic release completed",
}

#: Faults that need a reset (a rising edge of rACT) to clear.
MAJOR_FAULTS = frozenset(range(0x0A, 0x10))


class GripperActivity(enum.IntEnum):
    """gSTA: where the activation routine is."""

    RESET = 0  # gripper is in reset (or automatic release)
    ACTIVATING = 1  # activation in progress
    UNUSED = 2
    ACTIVATED = 3  # activation completed


@dataclass(frozen=True)
class Command:
    """The three command registers, decoded. Positions, speed, force are raw bytes 0..255."""

    rACT: bool = False
    rGTO: bool = False
    rATR: bool = False
    rARD: bool = False
    rPR: int = 0
    rSP: int = 0
    rFR: int = 0


@dataclass(frozen=True)
class Status:
    """The three status registers, decoded. ``gPR``, ``gPO``, ``gCU`` are raw bytes 0..255."""

    gACT: bool = False
    gGTO: bool = False
    gSTA: int = 0
    gOBJ: int = 0
    gFLT: int = 0
    kFLT: int = 0
    gPR: int = 0
    gPO: int = 0
    gCU: int = 0

    @property
    def activated(self) -> bool:
        """True once the activation routine completed (gSTA = 3)."""
        return self.gSTA == GripperActivity.ACTIVATED

    def position_mm(self, scale: OpeningScale | None = None) -> float:
        """Actual finger opening in mm on ``scale`` (default: the typical unit)."""
        return position_to_mm(self.gPO, scale)

    def requested_mm(self, scale: OpeningScale | None = None) -> float:
        """Requested finger opening in mm (the gPR echo) on ``scale``."""
        return position_to_mm(self.gPR, scale)

    @property
    def current_ma(self) -> float:
        """Motor current in mA."""
        return self.gCU * CURRENT_MA_PER_UNIT


def _byte(name: str, value: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= 255:
        raise ValueError(f"{name} must be an integer from 0 to 255, got {value!r}")
    return value


def _regs(name: str, registers) -> list[int]:
    regs = list(registers)
    if len(regs) != REGISTER_COUNT or any(
        not isinstance(r, int) or not 0 <= r <= 0xFFFF for r in regs
    ):
        raise ValueError(f"{name} must be {REGISTER_COUNT} 16-bit registers, got {registers!r}")
    return regs


def encode_command(cmd: Command) -> list[int]:
    """The three register values to write at :data:`COMMAND_ADDRESS` for ``cmd``."""
    action = int(cmd.rACT) | int(cmd.rGTO) << 3 | int(cmd.rATR) << 4 | int(cmd.rARD) << 5
    return [action << 8, _byte("rPR", cmd.rPR), _byte("rSP", cmd.rSP) << 8 | _byte("rFR", cmd.rFR)]


def decode_command(registers) -> Command:
    """Decode the three command registers (as written to the gripper)."""
    r0, r1, r2 = _regs("command registers", registers)
    action = r0 >> 8
    return Command(
        rACT=bool(action & 0x01),
        rGTO=bool(action & 0x08),
        rATR=bool(action & 0x10),
        rARD=bool(action & 0x20),
        rPR=r1 & 0xFF,
        rSP=r2 >> 8,
        rFR=r2 & 0xFF,
    )


def encode_status(st: Status) -> list[int]:
    """The three status register values a gripper reports for ``st`` (used by the emulator)."""
    if not 0 <= st.gSTA <= 3 or not 0 <= st.gOBJ <= 3:
        raise ValueError(f"gSTA and gOBJ are 2-bit fields, got {st.gSTA}, {st.gOBJ}")
    if not 0 <= st.gFLT <= 0x0F or not 0 <= st.kFLT <= 0x0F:
        raise ValueError(f"gFLT and kFLT are 4-bit fields, got {st.gFLT}, {st.kFLT}")
    status = int(st.gACT) | int(st.gGTO) << 3 | st.gSTA << 4 | st.gOBJ << 6
    return [
        status << 8,
        (st.kFLT << 4 | st.gFLT) << 8 | _byte("gPR", st.gPR),
        _byte("gPO", st.gPO) << 8 | _byte("gCU", st.gCU),
    ]


def decode_status(registers) -> Status:
    """Decode the three status registers read at :data:`STATUS_ADDRESS`."""
    r0, r1, r2 = _regs("status registers", registers)
    status = r0 >> 8
    fault = r1 >> 8
    return Status(
        gACT=bool(status & 0x01),
        gGTO=bool(status & 0x08),
        gSTA=(status >> 4) & 0x03,
        gOBJ=(status >> 6) & 0x03,
        gFLT=fault & 0x0F,
        kFLT=fault >> 4,
        gPR=r1 & 0xFF,
        gPO=r2 >> 8,
        gCU=r2 & 0xFF,
    )


# --------------------------------------------------------------------------- units
def _finite(name: str, value: float) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return v


@dataclass(frozen=True)
class OpeningScale:
    """One gripper's position counts at its ends: ``open_count`` (fully open,
    :data:`MAX_OPENING_MM`) and ``closed_count`` (fingertips touching, 0 mm).

    Measure them per unit (open and close fully after activation with nothing between the
    fingers and read gPO at each end); the defaults are typical of a 2F-85."""

    open_count: int = DEFAULT_OPEN_COUNT
    closed_count: int = DEFAULT_CLOSED_COUNT

    def __post_init__(self) -> None:
        for name in ("open_count", "closed_count"):
            _byte(name, getattr(self, name))
        if self.closed_count - self.open_count < 100:
            raise ValueError(
                f"closed_count {self.closed_count} must be at least 100 counts above "
                f"open_count {self.open_count} (a 2F-85 spans about 227)"
            )

    @property
    def counts_per_mm(self) -> float:
        """Position counts per mm of opening."""
        return (self.closed_count - self.open_count) / MAX_OPENING_MM


_TYPICAL = OpeningScale()


def mm_to_position(opening_mm: float, scale: OpeningScale | None = None) -> int:
    """Finger opening in mm (0..85, clamped) -> position request rPR on ``scale``.

    0 mm asks for 255 and 85 mm for 0 (the fingers stop at their ends), so "close fully"
    and "open fully" do not depend on the calibration."""
    sc = scale or _TYPICAL
    mm = min(MAX_OPENING_MM, max(0.0, _finite("opening", opening_mm)))
    if mm <= 0.0:
        return 255
    if mm >= MAX_OPENING_MM:
        return 0
    return int(round(sc.closed_count - mm * sc.counts_per_mm))


def position_to_mm(position: int, scale: OpeningScale | None = None) -> float:
    """Position count (gPO or gPR) -> finger opening in mm on ``scale``, clamped to 0..85."""
    sc = scale or _TYPICAL
    mm = (sc.closed_count - _byte("position", position)) / sc.counts_per_mm
    return min(MAX_OPENING_MM, max(0.0, mm))


def force_to_byte(force_n: float) -> int:
    """Grip force in N (20..235, clamped) -> force byte rFR 0..255."""
    f = min(MAX_FORCE_N, max(MIN_FORCE_N, _finite("force", force_n)))
    return int(round((f - MIN_FORCE_N) / (MAX_FORCE_N - MIN_FORCE_N) * 255))


def byte_to_force(value: int) -> float:
    """Force byte rFR 0..255 -> grip force in N (20..235)."""
    return MIN_FORCE_N + (MAX_FORCE_N - MIN_FORCE_N) * _byte("force", value) / 255.0


def force_from_percent(percent: float) -> float:
    """Percent of the force *register* range -> the newtons the gripper applies.

    ``force_from_percent(2.5)`` is rFR 6 = 25.1 N (the paper's "2.5 %"; not 5.9 N)."""
    pct = min(100.0, max(0.0, _finite("force percent", percent)))
    return byte_to_force(int(round(pct / 100.0 * 255)))


def force_to_percent(force_n: float) -> float:
    """Newtons -> percent of the force register range (20 N = 0 %, 235 N = 100 %)."""
    return 100.0 * force_to_byte(force_n) / 255.0


def speed_to_byte(speed: float) -> int:
    """Speed as a fraction of maximum (0..1, clamped) -> speed byte 0..255."""
    s = min(1.0, max(0.0, _finite("speed", speed)))
    return int(round(s * 255))


def byte_to_speed(value: int) -> float:
    """Speed byte 0..255 -> fraction of maximum 0..1."""
    return _byte("speed", value) / 255.0


def byte_to_speed_mm_s(value: int) -> float:
    """Speed byte 0..255 -> finger speed in mm/s (20..150)."""
    return MIN_SPEED_MM_S + (MAX_SPEED_MM_S - MIN_SPEED_MM_S) * byte_to_speed(value)


def fault_message(code: int) -> str:
    """Human meaning of gFLT ``code`` ("" for 0, "unknown fault 0xNN" for unlisted codes)."""
    if code in FAULT_MESSAGES:
        return FAULT_MESSAGES[code]
    return f"unknown fault 0x{code:02X}"


def fault_hint(code: int) -> str:
    """What the technician should do about gFLT ``code``."""
    if code in (0x05, 0x07):
        return "Activate the gripper first."
    if code == 0x08:
        return "Let the gripper cool down, then clear the fault."
    if code == 0x09:
        return "Check the cable, then clear the fault (the driver polls faster than 1 Hz)."
    if code == 0x0A:
        return "Check the 24 V supply, then clear the fault."
    return (
        "Clear the fault (this re-activates the gripper: the fingers open fully), then try again."
    )
