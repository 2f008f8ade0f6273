"""Simulated UR3e: linear TCP moves at the commanded speed, stop, protective stop.

No thread: the pose is computed from the elapsed time of the current move whenever anyone
asks (:meth:`SimArm.state`, or the world on behalf of the spectrometer and cameras).
"""

from __future__ import annotations

import math
import threading
import time

import numpy as np

from spectrogui.devices.base import (
    Arm,
    ArmState,
    DeviceConfigError,
    DeviceFault,
    DeviceIdentity,
    DeviceState,
)
from spectrogui.devices.sim.motion import Motion
from spectrogui.devices.sim.world import SimWorld

__all__ = ["SimArm", "fake_joints"]

_L_UPPER = 0.24355  # UR3e upper arm, m
_L_FORE = 0.2132  # UR3e forearm, m
_BASE_H = 0.15185  # shoulder height above the base, m


def fake_joints(pose) -> np.ndarray:
    """Plausible UR3e joint angles (6,) in radians for a TCP ``pose`` (6,), tool down.

    A two-link planar solution for shoulder and elbow, the base turned towards the TCP and
    the wrist keeping the tool vertical. Not the real UR kinematics; good enough for plots.
    """
    x, y, z = float(pose[0]), float(pose[1]), float(pose[2])
    base = math.atan2(y, x)
    r = math.hypot(x, y)
    zw = z + 0.0921 - _BASE_H  # wrist centre above the shoulder (tool pointing down)
    d = min(_L_UPPER + _L_FORE - 1e-6, math.hypot(r, zw))
    cos_elbow = (d * d - _L_UPPER**2 - _L_FORE**2) / (2 * _L_UPPER * _L_FORE)
    elbow = math.acos(max(-1.0, min(1.0, cos_elbow)))
    shoulder = -(
        math.atan2(zw, r)
        + math.atan2(_L_FORE * math.sin(elbow), _L_UPPER + _L_FORE * math.cos(elbow))
    )
    wrist1 = -(shoulder + elbow) - math.pi / 2
    wrist2 = -math.pi / 2
    wrist3 = float(pose[5]) + base
    return np.array([base, shoulder, elbow, wrist1, wrist2, wrist3])


class SimArm(Arm):
    """A simulated UR3e acting on a :class:`SimWorld`.

    ``SimArm(world, *, name="arm", seed=0, initial_pose=None, reach_m=0.5, min_z_m=0.025,
    max_speed=1.0, max_angular_speed=1.0, time_scale=1.0)``. It starts at ``initial_pose``
    (default the world's GRASP pose, fingers either side of the object) and puts the world's
    TCP there. ``time_scale`` > 1 makes every move that many times faster than commanded
    (tests run simulated grasps faster than real time; 1 is the real arm's timing).

    :meth:`move_linear` interpolates the pose linearly at ``speed`` m/s (rotations at up to
    ``max_angular_speed`` rad/s; acceleration is accepted but not modelled). The workspace
    is a sphere of ``reach_m`` around the base, above ``min_z_m`` (fingertips above the
    table). :meth:`stop` halts at once where the arm is. Fault injection for tests:
    :meth:`inject_protective_stop` (moves raise :class:`DeviceFault` until
    :meth:`clear_protective_stop`).
    """

    def __init__(
        self,
        world: SimWorld,
        *,
        name: str = "arm",
        seed: int = 0,
        initial_pose=None,
        reach_m: float = 0.5,
        min_z_m: float = 0.025,
        max_speed: float = 1.0,
        max_angular_speed: float = 1.0,
        time_scale: float = 1.0,
    ) -> None:
        super().__init__(name)
        if not (math.isfinite(time_scale) and time_scale > 0):
            raise ValueError(f"time_scale must be a positive number, not {time_scale!r}")
        self._world = world
        self._time_scale = float(time_scale)
        self._lock = threading.Lock()
        self._reach = float(reach_m)
        self._min_z = float(min_z_m)
        self._max_speed = float(max_speed)
        self._max_omega = float(max_angular_speed)
        pose = world.GRASP if initial_pose is None else initial_pose
        self._check_pose(pose)
        self._motion = Motion.still(pose)
        world.set_arm_motion(self._motion)
        self._protective = False
        self._identity = DeviceIdentity(
            kind="arm",
            model="UR3e (simulated)",
            serial=f"SIM-UR3E-{int(seed) % 9999 + 1:04d}",
            backend="sim",
            firmware="sim-5.15",
        )

    @property
    def identity(self) -> DeviceIdentity:
        """Model "UR3e (simulated)", backend "sim"."""
        return self._identity

    def open(self) -> None:
        """Connect (the arm keeps its pose and safety state across reconnects)."""
        with self._lock:
            self._state = DeviceState.FAULT if self._protective else DeviceState.OPEN

    def close(self) -> None:
        """Disconnect; a move under way runs to its end (URArm stops it: see its close())."""
        with self._lock:
            self._state = DeviceState.CLOSED

    def _check_pose(self, pose) -> np.ndarray:
        arr = np.array(pose, dtype=np.float64)
        if arr.shape != (6,) or not np.all(np.isfinite(arr)):
            raise DeviceConfigError(
                f"a pose is 6 finite numbers (x, y, z, rx, ry, rz), got {pose!r}.", device=self.name
            )
        reach = float(np.linalg.norm(arr[:3]))
        if reach > self._reach or arr[2] < self._min_z:
            raise DeviceConfigError(
                f"target ({arr[0]:.3f}, {arr[1]:.3f}, {arr[2]:.3f}) m is outside the workspace "
                f"(within {self._reach:g} m of the base, z >= {self._min_z:g} m).",
                device=self.name,
                hint="Choose a pose the arm can reach above the table.",
            )
        return arr

    def move_linear(self, pose, *, speed: float = 0.1, acceleration: float = 0.5) -> None:
        """Start a linear move of the TCP to ``pose`` (6,) at ``speed`` m/s; returns at once.

        Raises :class:`DeviceConfigError` for a target outside the workspace or a speed
        outside (0, max_speed] m/s, :class:`DeviceFault` during a protective stop.
        """
        target = self._check_pose(pose)
        for label, value, hi in (
            ("speed", speed, self._max_speed),
            ("acceleration", acceleration, 15.0),
        ):
            try:
                ok = math.isfinite(float(value)) and 0.0 < float(value) <= hi
            except (TypeError, ValueError):
                ok = False
            if not ok:
                raise DeviceConfigError(
                    f"{label} {value!r} is outside the allowed range (0, {hi:g}].", device=self.name
                )
        v = float(speed)
        omega = self._max_omega

        def metric(a, b):
            return max(
                float(np.linalg.norm(b[:3] - a[:3])),
                float(np.linalg.norm(b[3:] - a[3:])) * v / omega,
            )

        with self._lock:
            self._require_open()
            if self._protective:
                raise DeviceFault(
                    "is in a protective stop.",
                    device=self.name,
                    hint="Check the arm's surroundings, then release the "
                    "protective stop on the teach pendant.",
                )
            now = time.monotonic_ns()
            start = self._motion.at(now)
            self._motion = Motion.linear(start, target, v * self._time_scale, now, metric=metric)
            self._world.set_arm_motion(self._motion)

    def _halt(self) -> None:
        now = time.monotonic_ns()
        self._motion = Motion.still(self._motion.at(now), now)
        self._world.set_arm_motion(self._motion)

    def stop(self, deceleration: float = 2.0) -> None:
        """Stop now. The sim halts at once where the arm is (no deceleration ramp)."""
        with self._lock:
            self._require_open()
            self._halt()

    def state(self) -> ArmState:
        """Actual pose (6,), fake joints (6,), whether moving, and the safety state."""
        with self._lock:
            self._require_open()
            now = time.monotonic_ns()
            pose = self._motion.at(now)
            return ArmState(
                tcp_pose=pose,
                joints=fake_joints(pose),
                moving=self._motion.moving(now),
                protective_stop=self._protective,
                emergency_stop=False,
                mode="protective_stop" if self._protective else "running",
                device_time_ns=now,
            )

    def inject_protective_stop(self) -> None:
        """Simulate a protective stop: the arm halts at once and moves raise DeviceFault."""
        with self._lock:
            self._halt()
            self._protective = True
            if self._state is not DeviceState.CLOSED:
                self._state = DeviceState.FAULT

    def clear_protective_stop(self) -> None:
        """Release the protective stop (what the operator does on the teach pendant)."""
        with self._lock:
            self._protective = False
            if self._state is not DeviceState.CLOSED:
                self._state = DeviceState.OPEN
