"""The grasp waypoints a technician teaches: HOME, PRE_GRASP and GRASP.

A :class:`WaypointBook` holds one TCP pose per waypoint (x, y, z in metres, rx, ry, rz
axis-angle in radians, robot base frame). A waypoint is set from numbers or "from the robot"
(the arm's newest reported pose, so teaching is: jog there, press *Set from robot*); every
pose is checked against the workspace before it is accepted, and every change is saved at
once through ``save`` (the rig config file on a real rig, a file in the app's home on the
simulated one). The grasp sequence reads :meth:`WaypointBook.poses` when a run starts.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np

from spectrogui.atomic_file import atomic_write_text

__all__ = ["WAYPOINT_NAMES", "WaypointError", "WaypointBook", "json_saver"]

#: The waypoints the grasp sequence moves to, in the order it visits them.
WAYPOINT_NAMES: tuple[str, ...] = ("HOME", "PRE_GRASP", "GRASP")


class WaypointError(ValueError):
    """A pose that cannot be a waypoint; ``str(err)`` is one line for the operator."""


def _pose(value, name: str) -> np.ndarray:
    try:
        arr = np.array(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise WaypointError(
            f"{name}: a pose is 6 numbers (x, y, z, rx, ry, rz), got {value!r}."
        ) from None
    if arr.shape != (6,) or not np.all(np.isfinite(arr)):
        raise WaypointError(
            f"{name}: a pose is 6 finite numbers (x, y, z, rx, ry, rz), got {value!r}."
        )
    return arr


def json_saver(path: str | Path) -> Callable[[dict[str, list[float]]], None]:
    """A ``save`` callback that writes the waypoints as JSON to ``path`` (atomically)."""

    def save(poses: dict[str, list[float]]) -> None:
        atomic_write_text(path, json.dumps({"waypoints": poses}, indent=2) + "\n")

    return save


def load_json(path: str | Path) -> dict[str, list[float]] | None:
    """Waypoints saved by :func:`json_saver`, or None if the file is missing or unreadable."""
    try:
        data = json.loads(Path(path).read_text("utf-8"))
        return {str(k): [float(x) for x in v] for k, v in data["waypoints"].items()}
    except (OSError, ValueError, KeyError, TypeError, AttributeError, RecursionError):
        return None


class WaypointBook:
    """Waypoint poses, checked by ``check(pose)`` and saved by ``save(poses)``.

    ``defaults``: ``{name: (6,) pose}`` for every name of :data:`WAYPOINT_NAMES`;
    ``stored``: poses saved earlier (override the defaults; invalid ones are ignored and
    reported in :attr:`load_problems`). ``check`` raises an exception whose message says
    why a pose is outside the workspace (e.g. ``WorkspaceBox.check``); ``save`` is called
    with ``{name: [6 floats]}`` after every change and may raise ``OSError``.
    """

    def __init__(
        self,
        defaults: Mapping[str, object],
        *,
        stored: Mapping[str, object] | None = None,
        check: Callable[[np.ndarray], None] | None = None,
        save: Callable[[dict[str, list[float]]], None] | None = None,
    ) -> None:
        self._check = check
        self._save = save
        self.load_problems: list[str] = []
        self._poses: dict[str, np.ndarray] = {}
        for name in WAYPOINT_NAMES:
            if name not in defaults:
                raise WaypointError(f"no default pose for waypoint {name}.")
            self._poses[name] = _pose(defaults[name], name)
        for name, value in (stored or {}).items():
            if name not in WAYPOINT_NAMES:
                self.load_problems.append(f"unknown waypoint {name!r} ignored.")
                continue
            try:
                self._poses[name] = self._checked(name, value)
            except WaypointError as err:
                self.load_problems.append(f"{err} The default is used.")
        self._listeners: list[Callable[[str, np.ndarray], None]] = []

    def _checked(self, name: str, value) -> np.ndarray:
        pose = _pose(value, name)
        if self._check is not None:
            try:
                self._check(pose)
            except Exception as err:  # the workspace says why, in its own words
                raise WaypointError(f"{name} is refused: {err}") from None
        return pose

    def add_listener(self, fn: Callable[[str, np.ndarray], None]) -> Callable[[], None]:
        """Call ``fn(name, pose)`` after every change; returns a remover."""
        self._listeners.append(fn)
        return lambda: self._listeners.remove(fn) if fn in self._listeners else None

    def pose(self, name: str) -> np.ndarray:
        """A copy of waypoint ``name``'s pose (6,)."""
        return self._poses[name].copy()

    def poses(self) -> dict[str, np.ndarray]:
        """Every waypoint's pose (copies), for ``SequenceConfig(waypoints=...)``."""
        return {k: v.copy() for k, v in self._poses.items()}

    def set(self, name: str, pose) -> None:
        """Set waypoint ``name`` to ``pose`` after the workspace check; saved at once.

        Raises :class:`WaypointError` for an unknown name, a malformed pose, a pose outside
        the workspace, or a save that failed (the old pose is kept then).
        """
        if name not in self._poses:
            raise WaypointError(f"unknown waypoint {name!r}: one of {', '.join(WAYPOINT_NAMES)}.")
        new = self._checked(name, pose)
        old = self._poses[name]
        self._poses[name] = new
        if self._save is not None:
            try:
                self._save({k: [float(x) for x in v] for k, v in self._poses.items()})
            except OSError as err:
                self._poses[name] = old
                raise WaypointError(
                    f"{name} could not be saved ({err.strerror or err}); it keeps its old pose."
                ) from None
        for fn in list(self._listeners):
            fn(name, new.copy())

    def set_from_robot(self, name: str, arm_state) -> np.ndarray:
        """Set waypoint ``name`` to the arm's reported TCP pose (an ``ArmState``, e.g. the
        hub's newest ARM sample); returns the pose. Refused while the arm is moving or in a
        protective stop, and when no state has arrived (``arm_state`` None)."""
        if arm_state is None:
            raise WaypointError("no arm pose has arrived yet: is the arm connected?")
        if getattr(arm_state, "protective_stop", False) or getattr(
            arm_state, "emergency_stop", False
        ):
            raise WaypointError("the arm is stopped for safety; clear the stop first.")
        if getattr(arm_state, "moving", False):
            raise WaypointError("the arm is still moving; wait until it stands still.")
        pose = np.asarray(arm_state.tcp_pose, dtype=np.float64)
        self.set(name, pose)
        return pose.copy()

    @staticmethod
    def describe(pose) -> str:
        """``"x 300.0  y 0.0  z 130.0 mm, rx 180.0 ry 0.0 rz 0.0 deg"``."""
        p = np.asarray(pose, dtype=np.float64)
        mm = " ".join(f"{a} {v * 1000:.1f}" for a, v in zip("xyz", p[:3]))
        deg = " ".join(f"{a} {math.degrees(v):.1f}" for a, v in zip(("rx", "ry", "rz"), p[3:]))
        return f"{mm} mm, {deg} deg"
