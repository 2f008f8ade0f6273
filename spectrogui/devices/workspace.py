"""An axis-aligned box the arm's TCP must stay inside, checked before any move is sent."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from spectrogui.devices.base import DeviceConfigError

__all__ = ["WorkspaceBox"]

_AXES = "xyz"


def _vec3(value, what: str) -> tuple[float, float, float]:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        arr = np.array([])
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise DeviceConfigError(
            f"workspace {what} must be 3 finite numbers (x, y, z) in metres, got {value!r}."
        )
    return float(arr[0]), float(arr[1]), float(arr[2])


@dataclass(frozen=True)
class WorkspaceBox:
    """Box ``min_xyz`` .. ``max_xyz`` (each (3,), metres, robot base frame), inclusive.

    Only the TCP position is checked; orientation is free.
    """

    min_xyz: tuple[float, float, float]
    max_xyz: tuple[float, float, float]

    def __post_init__(self) -> None:
        lo, hi = _vec3(self.min_xyz, "min_xyz"), _vec3(self.max_xyz, "max_xyz")
        for axis, a, b in zip(_AXES, lo, hi):
            if a >= b:
                raise DeviceConfigError(
                    f"workspace min {axis} ({a:g} m) must be below max {axis} ({b:g} m)."
                )
        object.__setattr__(self, "min_xyz", lo)
        object.__setattr__(self, "max_xyz", hi)

    @classmethod
    def from_mapping(cls, data: Mapping) -> WorkspaceBox:
        """From config: ``{"min_xyz": [x, y, z], "max_xyz": [x, y, z]}`` (``min``/``max``
        accepted too). Raises :class:`DeviceConfigError` naming what is missing or wrong."""
        if not isinstance(data, Mapping):
            raise DeviceConfigError(
                f"workspace must be a table with min_xyz and max_xyz, got {data!r}."
            )
        lo = data.get("min_xyz", data.get("min"))
        hi = data.get("max_xyz", data.get("max"))
        if lo is None or hi is None:
            raise DeviceConfigError(
                "workspace needs both min_xyz and max_xyz (metres, robot base frame)."
            )
        return cls(_vec3(lo, "min_xyz"), _vec3(hi, "max_xyz"))

    def describe(self) -> str:
        """``"x 0.1..0.5, y -0.3..0.3, z 0.02..0.4 m"``."""
        return (
            ", ".join(f"{a} {lo:g}..{hi:g}" for a, lo, hi in zip(_AXES, self.min_xyz, self.max_xyz))
            + " m"
        )

    def _violation(self, pose) -> str | None:
        try:
            arr = np.asarray(pose, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            return f"a pose is 6 numbers (x, y, z, rx, ry, rz), got {pose!r}"
        if arr.shape[0] not in (3, 6) or not np.all(np.isfinite(arr)):
            return f"a pose is 6 finite numbers (x, y, z, rx, ry, rz), got {pose!r}"
        for i, axis in enumerate(_AXES):
            v = float(arr[i])
            if v < self.min_xyz[i] or v > self.max_xyz[i]:
                bound = self.min_xyz[i] if v < self.min_xyz[i] else self.max_xyz[i]
                side = "below" if v < self.min_xyz[i] else "above"
                return (
                    f"{axis} = {v:.4f} m is {side} the workspace limit {bound:g} m "
                    f"(box {self.describe()})"
                )
        return None

    def contains(self, pose) -> bool:
        """True if the position of ``pose`` ((6,) or (3,)) is inside the box."""
        return self._violation(pose) is None

    def check(self, pose, what: str = "target") -> None:
        """Raise :class:`DeviceConfigError` if ``pose`` is outside, naming the coordinate."""
        problem = self._violation(pose)
        if problem is not None:
            if problem.startswith("a pose"):
                raise DeviceConfigError(f"{what}: {problem}.")
            raise DeviceConfigError(
                f"{what} refused: {problem}.", hint="Choose a pose inside the configured workspace."
            )
