"""The simulated table that every simulated device shares.

:class:`SimWorld` holds what is on the table, where the arm's TCP is and how far the fingers
are open, and derives from those the one thing the spectrometer and endoscope care about:
how far the probe is from the object and how much of the lamp light the object sends back
into the fibre (:meth:`SimWorld.coupling`).

Geometry (base frame of the UR3e, metres and radians; the table top is z = 0 and the object
sits at the GRASP position). The fingers close along y; the spectrometer probe sits in one
finger and the endoscope in the other. With the fingers at ``opening`` mm around an object
``width`` mm across, each fingertip is ``max(0, (opening - width) / 2)`` mm from the surface;
the probe is recessed ``GRASP_GAP_MM`` (10 mm, the paper's 1 cm) behind the fingertip, so the
probe-to-surface distance is never below 10 mm. Moving the TCP away from the GRASP pose adds
that offset (Euclidean) to the distance, unless the object is held, in which case it
travels with the fingers.

Thread-safe: every method may be called from any thread. Motions (set by the simulated arm
and gripper) are evaluated from the clock, so the world needs no thread of its own.
"""

from __future__ import annotations

import math
import threading
import time
import zlib
from dataclasses import dataclass

import numpy as np

from spectrogui.devices.sim.materials import (
    CALIBRATION_TARGETS,
    MATERIALS,
    CalibrationTarget,
    Material,
    get_target,
)
from spectrogui.devices.sim.motion import Motion

__all__ = [
    "MAX_OPENING_MM",
    "GRASP_GAP_MM",
    "COUPLING_SCALE_MM",
    "AMBIENT_SHADOW",
    "coupling_at",
    "Placement",
    "WorldSnapshot",
    "SimWorld",
]

#: Full opening of the 2F-85's fingers, mm.
MAX_OPENING_MM = 85.0
#: Probe-to-surface distance when the fingers touch the object (the paper: 1 cm), mm.
GRASP_GAP_MM = 10.0
#: Distance beyond the grasp gap at which the coupling has fallen to one half, mm.
COUPLING_SCALE_MM = 15.0
#: Fraction of the room light the object shadows from the probe at full coupling.
AMBIENT_SHADOW = 0.4

# Tolerances for "the object is between the fingers" relative to the GRASP pose, metres.
_BETWEEN_XY_M = 0.012
_BETWEEN_Z_M = (-0.015, 0.02)


def coupling_at(distance_mm: float) -> float:
    """Fraction in [0, 1] of the object's reflected lamp light that reaches the detector.

    ``1 / (1 + ((d - 10) / 15)^2)`` for a probe-to-surface distance ``d`` in mm: 1.0 at the
    10 mm grasp distance, 0.5 at 25 mm, 0.18 at 42 mm, 0.027 at 100 mm; strictly decreasing
    for d >= 10 mm (the closest the probe gets), 1.0 below. ``inf`` gives 0.0.
    """
    if not math.isfinite(distance_mm):
        return 0.0
    x = max(0.0, distance_mm - GRASP_GAP_MM) / COUPLING_SCALE_MM
    return 1.0 / (1.0 + x * x)


@dataclass(frozen=True)
class Placement:
    """How one placement of an object differs from the last (the object is never put down
    exactly the same way twice).

    ``index`` counts placements (0 = the first). ``gain``: multiplies the coupling (surface
    a bit closer or tilted), around 1.0. ``tilt``: fractional spectral slope per 400 nm
    around 750 nm (curvature of the surface under the probe), around 0.0.
    """

    index: int
    gain: float = 1.0
    tilt: float = 0.0


@dataclass(frozen=True)
class WorldSnapshot:
    """The world at one instant, as a spectrometer scan or camera frame needs it.

    ``t_ns``: when (monotonic ns). ``target``: what is on the table or at the probe (None =
    empty table). ``tcp_pose``: (6,) metres/radians. ``opening_mm``: finger opening, mm.
    ``held``: fingers closed on the object. ``distance_mm``: probe to surface, mm (``inf``
    with nothing there, 0 for a target held at the probe). ``coupling``: in [0, 1], see
    :func:`coupling_at`. ``ambient``: fraction in [0, 1] of the room light reaching the
    probe. ``placement``: per-placement variation.
    """

    t_ns: int
    target: Material | CalibrationTarget | None
    tcp_pose: np.ndarray
    opening_mm: float
    held: bool
    distance_mm: float
    coupling: float
    ambient: float
    placement: Placement

    @property
    def target_id(self) -> str | None:
        """Id of the target, or None for an empty table."""
        return None if self.target is None else self.target.id


def _pose(*values: float) -> np.ndarray:
    arr = np.array(values, dtype=np.float64)
    arr.setflags(write=False)
    return arr


class SimWorld:
    """One shared, thread-safe simulated table.

    ``SimWorld(seed=0, *, target=None, opening_mm=85.0, tcp_pose=None)``: ``seed`` drives every
    random choice (placement variation, and the seeds :meth:`derive_seed` hands to devices);
    ``target`` is what is on the table at the start; the fingers start at ``opening_mm`` and
    the TCP at ``tcp_pose`` (default :attr:`GRASP`, fingers either side of the object).
    """

    #: Named poses, (6,) x, y, z in metres and rx, ry, rz axis-angle in radians (tool down).
    HOME = _pose(0.12, -0.25, 0.30, math.pi, 0.0, 0.0)
    PRE_GRASP = _pose(0.30, 0.0, 0.13, math.pi, 0.0, 0.0)  # 100 mm above the object
    GRASP = _pose(0.30, 0.0, 0.03, math.pi, 0.0, 0.0)  # fingers either side of the object
    RELEASE = _pose(0.30, 0.0, 0.035, math.pi, 0.0, 0.0)  # set it down on its spot

    def __init__(
        self,
        seed: int = 0,
        *,
        target: str | None = None,
        opening_mm: float = MAX_OPENING_MM,
        tcp_pose=None,
    ) -> None:
        self.seed = int(seed)
        self._lock = threading.RLock()
        self._rng = np.random.default_rng([self.seed, 0x5EED])
        self._target: Material | CalibrationTarget | None = None
        self._placement = Placement(index=-1)
        self._changed = 0
        now = time.monotonic_ns()
        pose = self.GRASP if tcp_pose is None else tcp_pose
        self._arm = Motion.still(_checked_pose(pose), now)
        self._fingers = Motion.still([float(opening_mm)], now)
        self._contact_ns: int | None = None
        self.place(target)

    # ------------------------------------------------------------------ what is there
    @property
    def materials(self) -> list[Material]:
        """The 32 fruit materials that can be placed (real and fake of 16 varieties)."""
        return list(MATERIALS)

    @property
    def calibration_targets(self) -> list[CalibrationTarget]:
        """The white tile and the dark cap."""
        return list(CALIBRATION_TARGETS)

    @property
    def target_ids(self) -> list[str]:
        """Every id :meth:`place` accepts (32 materials, then "white_tile", "dark_cap")."""
        return [m.id for m in MATERIALS] + [t.id for t in CALIBRATION_TARGETS]

    def place(self, target_id: str | None) -> None:
        """Put ``target_id`` on the table (or hold a calibration target at the probe).

        ``None`` (or "") empties the table. A material id ("kiwi/real"), "white_tile" or
        "dark_cap".
        Releases any grip on the previous object. Raises ``KeyError`` for unknown ids.
        """
        target = None if not target_id else get_target(target_id)
        with self._lock:
            index = self._placement.index + 1
            gain = float(np.clip(self._rng.normal(1.0, 0.04), 0.88, 1.12))
            tilt = float(np.clip(self._rng.normal(0.0, 0.02), -0.06, 0.06))
            self._target = target
            self._placement = (
                Placement(index, gain, tilt) if isinstance(target, Material) else Placement(index)
            )
            self._contact_ns = None
            self._changed += 1

    @property
    def target(self) -> str | None:
        """Id of what is on the table now ("kiwi/real", "white_tile", ...); None = empty."""
        t = self._target
        return None if t is None else t.id

    @property
    def target_object(self) -> Material | CalibrationTarget | None:
        """The :class:`Material` or :class:`CalibrationTarget` on the table (None = empty)."""
        return self._target

    @property
    def placement(self) -> Placement:
        """Variation of the current placement."""
        return self._placement

    @property
    def changed(self) -> int:
        """Counter that increases on every change (placement, arm or finger motion)."""
        return self._changed

    def derive_seed(self, name: str) -> int:
        """A seed for the device called ``name``, derived from the world's seed."""
        return (self.seed * 1_000_003 + zlib.crc32(name.encode("utf-8"))) % (2**63)

    # ------------------------------------------------------------------ geometry
    @property
    def poses(self) -> dict[str, np.ndarray]:
        """``{"HOME", "PRE_GRASP", "GRASP", "RELEASE"}`` -> (6,) pose (metres, radians)."""
        return {
            "HOME": self.HOME.copy(),
            "PRE_GRASP": self.PRE_GRASP.copy(),
            "GRASP": self.GRASP.copy(),
            "RELEASE": self.RELEASE.copy(),
        }

    def set_arm_motion(self, motion: Motion) -> None:
        """Called by the simulated arm: the TCP follows ``motion`` ((6,) poses)."""
        with self._lock:
            self._arm = motion
            self._changed += 1

    def set_finger_motion(self, motion: Motion, *, contact_ns: int | None = None) -> None:
        """Called by the simulated gripper: the opening follows ``motion`` ((1,), mm).

        ``contact_ns``: when the fingers touch the object (it is held from then on, and
        travels with the fingers); None if this motion does not end on the object.
        """
        with self._lock:
            self._fingers = motion
            self._contact_ns = contact_ns
            self._changed += 1

    def pose_at(self, t_ns: int | None = None) -> np.ndarray:
        """TCP pose (6,) at ``t_ns`` (default now), metres and radians."""
        return self._arm.at(time.monotonic_ns() if t_ns is None else t_ns)

    def opening_at(self, t_ns: int | None = None) -> float:
        """Finger opening at ``t_ns`` (default now), mm."""
        return float(self._fingers.at(time.monotonic_ns() if t_ns is None else t_ns)[0])

    @property
    def tcp_pose(self) -> np.ndarray:
        """TCP pose (6,) now. Setting it places the TCP there at once (no motion)."""
        return self.pose_at()

    @tcp_pose.setter
    def tcp_pose(self, pose) -> None:
        self.set_arm_motion(Motion.still(_checked_pose(pose)))

    @property
    def finger_opening_mm(self) -> float:
        """Finger opening now, mm (0 closed, 85 open). Setting it moves them there at once."""
        return self.opening_at()

    @finger_opening_mm.setter
    def finger_opening_mm(self, opening_mm: float) -> None:
        value = float(opening_mm)
        if not 0.0 <= value <= MAX_OPENING_MM:
            raise ValueError(f"finger opening {value} mm outside 0-{MAX_OPENING_MM:g} mm")
        self.set_finger_motion(Motion.still([value]))

    def object_between_fingers(self, t_ns: int | None = None) -> bool:
        """True when a material is on the table and the TCP is at the grasp position."""
        t = time.monotonic_ns() if t_ns is None else t_ns
        with self._lock:
            if not isinstance(self._target, Material):
                return False
            if self._held(t):
                return True
            d = self._arm.at(t)[:3] - self.GRASP[:3]
        return (
            math.hypot(d[0], d[1]) <= _BETWEEN_XY_M and _BETWEEN_Z_M[0] <= d[2] <= _BETWEEN_Z_M[1]
        )

    def contact_width_mm(self, t_ns: int | None = None) -> float | None:
        """Width at which closing fingers meet the object, mm; None if nothing is between."""
        if not self.object_between_fingers(t_ns):
            return None
        target = self._target
        return None if target is None else float(target.width_mm)  # a Material here

    def is_held(self, t_ns: int | None = None) -> bool:
        """True once the closing fingers have touched the object (until they open again)."""
        with self._lock:
            return self._held(time.monotonic_ns() if t_ns is None else t_ns)

    def _held(self, t_ns: int) -> bool:
        return self._contact_ns is not None and t_ns >= self._contact_ns

    def probe_distance_mm(self, t_ns: int | None = None) -> float:
        """Probe-to-surface distance at ``t_ns`` (default now), mm.

        ``max(0, (opening - width) / 2) + 10`` across the fingers, combined (Euclidean) with
        the TCP's offset from the GRASP position unless the object is held. ``inf`` with an
        empty table; 0.0 for a calibration target held at the probe.
        """
        return self.snapshot(t_ns).distance_mm

    def coupling(self, t_ns: int | None = None) -> float:
        """Geometric coupling in [0, 1] at ``t_ns`` (default now), see :func:`coupling_at`."""
        return self.snapshot(t_ns).coupling

    def ambient_fraction(self, t_ns: int | None = None) -> float:
        """Fraction in [0, 1] of the room light reaching the probe (the object shadows it)."""
        return self.snapshot(t_ns).ambient

    def snapshot(self, t_ns: int | None = None) -> WorldSnapshot:
        """Everything a device needs about the world at ``t_ns`` (default now), consistently."""
        t = time.monotonic_ns() if t_ns is None else int(t_ns)
        with self._lock:
            target = self._target
            placement = self._placement
            pose = self._arm.at(t)
            opening = float(self._fingers.at(t)[0])
            held = self._held(t)
        if target is None:
            distance, coupling, ambient = math.inf, 0.0, 1.0
        elif target.held_at_probe:
            distance, coupling, ambient = 0.0, 1.0, 0.0
        else:
            lateral = max(0.0, (opening - target.width_mm) / 2.0) + GRASP_GAP_MM
            if held:
                offset = 0.0
            else:
                d = pose[:3] - self.GRASP[:3]
                offset = 1000.0 * math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
            distance = math.hypot(lateral, offset)
            coupling = coupling_at(distance)
            ambient = 1.0 - AMBIENT_SHADOW * coupling
        return WorldSnapshot(t, target, pose, opening, held, distance, coupling, ambient, placement)


def _checked_pose(pose) -> np.ndarray:
    arr = np.array(pose, dtype=np.float64)
    if arr.shape != (6,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"a pose is 6 finite numbers (x, y, z, rx, ry, rz), got {pose!r}")
    arr.setflags(write=False)
    return arr
