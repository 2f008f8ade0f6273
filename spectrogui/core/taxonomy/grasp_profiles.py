"""Grasp profiles: how firmly and how fast to grasp each class once the material is known.

A :class:`GraspProfile` is the grip force in newtons on the gripper's real scale (the
Robotiq 2F-85 grips with 20-235 N), the finger speed (0..1 of the gripper's maximum), the
lift speed (m/s) and the hold time (s). A taxonomy file keeps one per class in its
``[profiles]`` table, keyed by class id, plus ``[profiles.default]``: the profile for
``unknown`` (unlike anything trained), for an undecided belief, and for every class without
its own. The default must be the gentlest (lowest force) of all, so not knowing a material
never grips harder than knowing it.

Safety: :meth:`GraspProfiles.within` refuses a profile whose force is above a plan's cap,
so a decision can only lower the force below the cap, never raise it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass

__all__ = [
    "GraspProfile",
    "GraspProfiles",
    "GraspProfileError",
    "MIN_GRIP_FORCE_N",
    "MAX_GRIP_FORCE_N",
    "GENTLEST",
    "UNKNOWN_CLASS",
    "DEFAULT_KEY",
]

# The Robotiq 2F-85's grip force range, N (the gripper interface's).
from spectrogui.devices.base import MAX_GRIP_FORCE_N, MIN_GRIP_FORCE_N  # noqa: E402

#: The class id an open-set model reports for spectra unlike all training data.
UNKNOWN_CLASS = "unknown"
#: The key of the default profile in a taxonomy's ``[profiles]`` table.
DEFAULT_KEY = "default"
_FIELDS = ("grip_force_n", "finger_speed", "lift_speed_m_s", "hold_s")


class GraspProfileError(ValueError):
    """A profile that cannot be used; ``str(err)`` is one line naming the class and field."""


@dataclass(frozen=True)
class GraspProfile:
    """``grip_force_n`` (20-235 N), ``finger_speed`` (0..1 of the maximum, > 0),
    ``lift_speed_m_s`` (> 0, at most 1 m/s), ``hold_s`` (>= 0 s)."""

    grip_force_n: float
    finger_speed: float
    lift_speed_m_s: float
    hold_s: float

    def checked(self, where: str = "profile") -> GraspProfile:
        """Validate; :class:`GraspProfileError` naming ``where`` and the field. Returns self."""
        limits = {
            "grip_force_n": (MIN_GRIP_FORCE_N, MAX_GRIP_FORCE_N, "N"),
            "finger_speed": (0.0, 1.0, ""),
            "lift_speed_m_s": (0.0, 1.0, "m/s"),
            "hold_s": (0.0, 600.0, "s"),
        }
        for name, (lo, hi, unit) in limits.items():
            value = getattr(self, name)
            ok = isinstance(value, (int, float)) and not isinstance(value, bool)
            ok = ok and math.isfinite(float(value)) and lo <= float(value) <= hi
            if ok and name in ("finger_speed", "lift_speed_m_s") and float(value) <= 0:
                ok = False
            if not ok:
                raise GraspProfileError(
                    f"{where}: {name} must be a number from {lo:g} to {hi:g}"
                    f"{' ' + unit if unit else ''}, not {value!r}."
                )
        return self

    def to_dict(self) -> dict[str, float]:
        """The four fields as a dict (a taxonomy file's profile table)."""
        return {k: float(v) for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, data: Mapping, where: str = "profile") -> GraspProfile:
        """A checked profile from a table with exactly the four fields."""
        if not isinstance(data, Mapping):
            raise GraspProfileError(f"{where} is not a table of {', '.join(_FIELDS)}.")
        unknown = set(data) - set(_FIELDS)
        missing = [f for f in _FIELDS if f not in data]
        if unknown or missing:
            raise GraspProfileError(
                f"{where}: needs exactly {', '.join(_FIELDS)}"
                + (f"; unknown {sorted(unknown)}" if unknown else "")
                + (f"; missing {missing}" if missing else "")
                + "."
            )
        return cls(**{k: data[k] for k in _FIELDS}).checked(where)


#: The shipped default: the gripper's lowest force, slow fingers, a slow lift, 1 s hold.
GENTLEST = GraspProfile(MIN_GRIP_FORCE_N, 0.1, 0.05, 1.0)


class GraspProfiles:
    """Per-class profiles and the default (``unknown``, undecided, classes without one).

    ``GraspProfiles({class_id: GraspProfile}, default=GENTLEST)``; the default's force must
    not be above any class's (:class:`GraspProfileError` otherwise).
    """

    def __init__(
        self,
        profiles: Mapping[str, GraspProfile] | None = None,
        default: GraspProfile = GENTLEST,
    ) -> None:
        self.default = default.checked(f"profiles.{DEFAULT_KEY}")
        self._by_class = {}
        for cid, p in (profiles or {}).items():
            if cid in (DEFAULT_KEY, UNKNOWN_CLASS):
                raise GraspProfileError(
                    f"profiles.{cid}: {UNKNOWN_CLASS} and undecided use profiles.{DEFAULT_KEY}."
                )
            self._by_class[str(cid)] = p.checked(f"profiles.{cid!r}")
        softer = [
            c for c, p in self._by_class.items() if p.grip_force_n < self.default.grip_force_n
        ]
        if softer:
            raise GraspProfileError(
                f"profiles.{DEFAULT_KEY}: its grip force {self.default.grip_force_n:g} N is "
                f"above that of {softer[0]!r} ({self._by_class[softer[0]].grip_force_n:g} N); "
                "the default (unknown, undecided) must be the gentlest."
            )

    @property
    def classes(self) -> dict[str, GraspProfile]:
        """The classes with a profile of their own (a copy)."""
        return dict(self._by_class)

    def for_class(self, class_id: str | None) -> GraspProfile:
        """The profile of ``class_id``; the default for None (undecided), ``unknown`` and
        classes without their own."""
        if class_id is None:
            return self.default
        return self._by_class.get(str(class_id), self.default)

    def within(self, profile: GraspProfile, cap_n: float, where: str = "profile") -> GraspProfile:
        """``profile`` if its force is at most the plan's cap ``cap_n`` (N), else
        :class:`GraspProfileError`: a decision may only lower the force below the cap."""
        if profile.grip_force_n > float(cap_n) + 1e-9:
            raise GraspProfileError(
                f"{where}: grip force {profile.grip_force_n:g} N is above the plan's cap of "
                f"{float(cap_n):g} N; lower the profile or raise the cap."
            )
        return profile

    def to_dict(self) -> dict[str, dict[str, float]]:
        """The ``[profiles]`` table of a taxonomy file."""
        out = {DEFAULT_KEY: self.default.to_dict()}
        out.update({c: p.to_dict() for c, p in self._by_class.items()})
        return out

    @classmethod
    def from_dict(cls, data: Mapping | None, known: set[str] | None = None) -> GraspProfiles:
        """From a taxonomy's ``[profiles]`` table (None: only the shipped default);
        ``known`` class ids, when given, refuse a profile for a class not in the taxonomy."""
        if data is None:
            return cls()
        if not isinstance(data, Mapping):
            raise GraspProfileError("[profiles] is not a table of class ids.")
        default = (
            GraspProfile.from_dict(data[DEFAULT_KEY], f"profiles.{DEFAULT_KEY}")
            if DEFAULT_KEY in data
            else GENTLEST
        )
        profiles = {}
        for cid, table in data.items():
            if cid == DEFAULT_KEY:
                continue
            if known is not None and cid not in known:
                raise GraspProfileError(f"profiles.{cid!r}: there is no class {cid!r}.")
            profiles[cid] = GraspProfile.from_dict(table, f"profiles.{cid!r}")
        return cls(profiles, default)

    def __eq__(self, other: object) -> bool:
        return (
            isinstance(other, GraspProfiles)
            and self.default == other.default
            and self._by_class == other._by_class
        )
