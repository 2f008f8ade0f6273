"""The RTDE emulator's motion model: trapezoidal speed profiles for moveL/moveJ and
stopping, and the simulated arm's two-link pose <-> joints mapping."""

from __future__ import annotations

import math

import numpy as np

from spectrogui.devices.sim.arm import fake_joints

__all__ = ["Profile", "Motion", "fake_pose", "path_length"]

_L_UPPER, _L_FORE, _BASE_H = 0.24355, 0.2132, 0.15185  # as in sim.arm.fake_joints


def fake_pose(q, rx_ry=(0.0, math.pi)) -> np.ndarray:
    """Inverse of :func:`fake_joints`: the TCP pose (6,) for joints ``q`` (6,) in radians.

    Base angle, shoulder and elbow place the wrist (two-link planar model), the tool points
    down; ``rz = wrist3 - base``. ``rx_ry`` are kept from the current pose.
    """
    base, shoulder, elbow, wrist3 = float(q[0]), float(q[1]), float(q[2]), float(q[5])
    a1 = -shoulder
    r = _L_UPPER * math.cos(a1) + _L_FORE * math.cos(a1 - elbow)
    zw = _L_UPPER * math.sin(a1) + _L_FORE * math.sin(a1 - elbow)
    z = zw - 0.0921 + _BASE_H
    return np.array(
        [r * math.cos(base), r * math.sin(base), z, float(rx_ry[0]), float(rx_ry[1]), wrist3 - base]
    )


class Profile:
    """1-D trapezoidal motion over ``length`` from speed ``v0``; ``sample(t) -> (s, v)``."""

    def __init__(self, length: float, v0: float, vmax: float, acc: float, dec: float) -> None:
        length = max(0.0, float(length))
        v0 = max(0.0, float(v0))
        vmax = max(1e-9, float(vmax))
        v0 = min(v0, vmax)  # a slower new move starts at its own speed
        acc, dec = max(1e-9, float(acc)), max(1e-9, float(dec))
        if length <= 0.0:
            self.t1 = self.t2 = self.t3 = 0.0
            self.v0 = self.vp = 0.0
            self.a = self.d = 1.0
            self.length = 0.0
            return
        if v0 * v0 / (2 * dec) >= length:  # cannot even stop in time: brake harder
            vp, dec = v0, v0 * v0 / (2 * length) if v0 > 0 else dec
            t1, d1 = 0.0, 0.0
        else:
            vp = max(vmax, v0)
            d1 = (vp * vp - v0 * v0) / (2 * acc)
            if d1 + vp * vp / (2 * dec) > length:
                vp = math.sqrt((2 * acc * dec * length + dec * v0 * v0) / (acc + dec))
                d1 = (vp * vp - v0 * v0) / (2 * acc)
            t1 = (vp - v0) / acc
        d3 = vp * vp / (2 * dec)
        d2 = max(0.0, length - d1 - d3)
        self.v0, self.vp, self.a, self.d = v0, vp, acc, dec
        self.t1, self.t2, self.t3 = t1, d2 / vp if vp > 0 else 0.0, vp / dec
        self.d1, self.d2, self.length = d1, d2, length

    @property
    def duration(self) -> float:
        """Total time of the profile in seconds."""
        return self.t1 + self.t2 + self.t3

    def sample(self, t: float) -> tuple[float, float]:
        """Distance travelled and speed ``t`` seconds after the start."""
        if self.length <= 0.0 or t >= self.duration:
            return self.length, 0.0
        t = max(0.0, t)
        if t < self.t1:
            return self.v0 * t + 0.5 * self.a * t * t, self.v0 + self.a * t
        if t < self.t1 + self.t2:
            return self.d1 + self.vp * (t - self.t1), self.vp
        tau = t - self.t1 - self.t2
        s = self.d1 + self.d2 + self.vp * tau - 0.5 * self.d * tau * tau
        return min(s, self.length), max(0.0, self.vp - self.d * tau)


class Motion:
    """A straight path from ``start`` to ``end`` (6,) in pose or joint space, timed."""

    def __init__(
        self, space: str, start, end, profile: Profile, t0: float, rx_ry=(0.0, math.pi)
    ) -> None:
        self.space = space  # "pose" or "joints"
        self.start = np.array(start, dtype=np.float64)
        self.end = np.array(end, dtype=np.float64)
        self.profile = profile
        self.t0 = t0
        self.rx_ry = rx_ry
        diff = self.end - self.start
        self.length = path_length(space, diff)
        self.unit = diff / self.length if self.length > 0 else np.zeros(6)

    def point(self, s: float) -> np.ndarray:
        """The path point (6,) at arc length ``s``."""
        if self.length <= 0:
            return self.end.copy()
        return self.start + (self.end - self.start) * min(1.0, s / self.length)

    def at(self, now: float) -> tuple[np.ndarray, np.ndarray, float, bool]:
        """(pose, joints, speed along the path, moving) at time ``now``."""
        s, v = self.profile.sample(now - self.t0)
        p = self.point(s)
        moving = now - self.t0 < self.profile.duration
        if self.space == "joints":
            return fake_pose(p, self.rx_ry), p, v, moving
        return p, fake_joints(p), v, moving

    def progress(self, now: float) -> float:
        """Fraction of the path done, 0..1."""
        if self.length <= 0:
            return 1.0
        return self.profile.sample(now - self.t0)[0] / self.length


def path_length(space: str, diff) -> float:
    diff = np.asarray(diff, dtype=np.float64)
    if space == "joints":
        return float(np.max(np.abs(diff)))
    lin = float(np.linalg.norm(diff[:3]))
    return lin if lin > 1e-7 else float(np.linalg.norm(diff[3:]))
