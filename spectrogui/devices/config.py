"""The rig file: which backend drives each device, with what settings, plus the taught
waypoints, the workspace box, motion limits and the grip force threshold.

A rig file is TOML (see ``resources/rig_example.toml``, every key documented there)::

    [rig]               name, seed (of simulated devices)
    [spectrometer]      backend = "sim" | "stellarnet-usb" | "stellarnet-vendor" | "ocean"
    [scene_camera]      backend = "sim" | "opencv"
    [endoscope_camera]  backend = "sim" | "opencv"
    [gripper]           backend = "sim" | "robotiq-modbus" | "robotiq-socket";
                        open_count, closed_count (this unit's gPO fully open / closed,
                        from ``spectrogui calibrate-gripper``); force_n (20-235 N) or
                        force_percent (of the force register range; default 2.5 %, the
                        paper's, which the 2F-85 applies as about 25 N)
    [arm]               backend = "sim" | "ur-rtde"
    [waypoints]         HOME, PRE_GRASP, GRASP, RELEASE = [x, y, z, rx, ry, rz] (m, rad)
    [workspace]         min_xyz, max_xyz = [x, y, z] (m, robot base frame)
    [limits]            max_speed_m_s, max_acceleration_m_s2

A device section left out means the simulated device. Every problem is a
:class:`RigConfigError` whose one-line message names the file, the key and what is allowed
(``rig.toml: [gripper] backend = "robotik": must be one of "sim", "robotiq-modbus",
"robotiq-socket"``). :meth:`RigConfig.save` rewrites the file (atomically) from the values,
so comments in a hand-written file are not kept. Nothing here imports Qt or ``core``.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from spectrogui.atomic_file import atomic_write_text
from spectrogui.devices.base import DeviceConfigError, Gripper, grip_force_from_percent

try:  # Python 3.11+
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - 3.10
    import tomli as tomllib  # type: ignore[no-redef]

__all__ = [
    "RigConfigError",
    "DeviceConfig",
    "Workspace",
    "Limits",
    "RigConfig",
    "BACKENDS",
    "DEVICE_SECTIONS",
    "WAYPOINT_NAMES",
    "load_rig_config",
]

#: Device sections, in the order of :class:`~spectrogui.devices.rig.Rig`'s fields.
DEVICE_SECTIONS: tuple[str, ...] = (
    "spectrometer",
    "scene_camera",
    "endoscope_camera",
    "gripper",
    "arm",
)
WAYPOINT_NAMES: tuple[str, ...] = ("HOME", "PRE_GRASP", "GRASP", "RELEASE")
_OTHER_SECTIONS = ("rig", "waypoints", "workspace", "limits")
_REQUIRED = object()


class RigConfigError(DeviceConfigError, ValueError):
    """A rig file that cannot be used; ``str(err)`` is one line naming file, key and fix."""


@dataclass(frozen=True)
class _Param:
    """One backend parameter: its type ("str", "int", "float", "bool", "path", "source"),
    default (``_REQUIRED`` if none), allowed ``choices`` or range ``lo``..``hi``."""

    kind: str
    default: Any = _REQUIRED
    choices: tuple | None = None
    lo: float | None = None
    hi: float | None = None


#: A 2F-85's position counts at its ends (typical 3 and 230; each unit differs a little):
#: ``spectrogui calibrate-gripper`` measures and stores them.
_GRIPPER_SCALE = {
    "open_count": _Param("int", 3, lo=0, hi=150),
    "closed_count": _Param("int", 230, lo=100, hi=255),
}
_CAMERA = {
    "source": _Param("source"),
    "width": _Param("int", 640, lo=1, hi=16384),
    "height": _Param("int", 480, lo=1, hi=16384),
    "fps": _Param("float", 30.0, lo=0.1, hi=1000.0),
    "fourcc": _Param("str", "MJPG"),
    "api": _Param("str", "auto", choices=("auto", "v4l2", "any")),
    "loop": _Param("bool", True),
    "playback_fps": _Param("float", None, lo=0.1, hi=1000.0),
    "model": _Param("str", ""),
}
_X_TIMING = _Param("int", 3, choices=(1, 2, 3))

#: Backends per device section and the parameters each takes.
BACKENDS: dict[str, dict[str, dict[str, _Param]]] = {
    "spectrometer": {
        "sim": {},
        "stellarnet-usb": {
            "serial": _Param("str", None),
            "firmware": _Param("path", None),
            "x_timing": _X_TIMING,
        },
        "stellarnet-vendor": {
            "index": _Param("int", 0, lo=0, hi=63),
            "x_timing": _X_TIMING,
            "smooth": _Param("int", 0, choices=(0, 1, 2, 3, 4)),
        },
        "ocean": {
            "serial": _Param("str", None),
            "correct_dark_counts": _Param("bool", False),
            "correct_nonlinearity": _Param("bool", False),
        },
    },
    "scene_camera": {"sim": {}, "opencv": _CAMERA},
    "endoscope_camera": {"sim": {}, "opencv": _CAMERA},
    "gripper": {
        "sim": {},
        "robotiq-modbus": {
            "port": _Param("str"),
            "device_id": _Param("int", 9, lo=1, hi=247),
            "baudrate": _Param("int", 115200, choices=(9600, 19200, 38400, 57600, 115200)),
            "timeout_s": _Param("float", 0.5, lo=0.01, hi=10.0),
            "poll_hz": _Param("float", 50.0, lo=1.0, hi=1000.0),
            **_GRIPPER_SCALE,
        },
        "robotiq-socket": {
            "host": _Param("str"),
            "port": _Param("int", 63352, lo=1, hi=65535),
            **_GRIPPER_SCALE,
        },
    },
    "arm": {
        "sim": {},
        "ur-rtde": {
            "host": _Param("str"),
            "watchdog_hz": _Param("float", 2.0, lo=0.0, hi=125.0),
            # ur_rtde on RTDE registers 24-47 instead of 0-23 (a fieldbus or another RTDE
            # client uses the lower ones)
            "upper_range_registers": _Param("bool", False),
        },
    },
}
#: Keys of a device section that are not backend parameters.
_SECTION_KEYS = {"gripper": ("force_n", "force_percent")}
_RIG_KEYS = {"name": _Param("str", "rig"), "seed": _Param("int", 0, lo=0, hi=2**63 - 1)}
_LIMIT_KEYS = {
    "max_speed_m_s": _Param("float", 0.25, lo=1e-4, hi=1.5),
    "max_acceleration_m_s2": _Param("float", 1.2, lo=1e-3, hi=10.0),
}


def _toml_value(value) -> str:
    """``value`` as a TOML literal (for messages and for :meth:`RigConfig.save`)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
        return repr(value)
    if isinstance(value, str):
        out = ['"']
        for ch in value:
            if ch in '"\\':
                out.append("\\" + ch)
            elif ord(ch) < 0x20 or ord(ch) == 0x7F:
                out.append(f"\\u{ord(ch):04x}")
            else:
                out.append(ch)
        return "".join(out) + '"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, Path):
        return _toml_value(str(value))
    raise TypeError(f"cannot write {type(value).__name__} to the rig file")


def _one_of(choices) -> str:
    return ", ".join(_toml_value(c) for c in choices)


@dataclass(frozen=True)
class DeviceConfig:
    """One device of the rig: ``backend`` name and its validated ``params`` (defaults filled
    in, paths made absolute against the rig file's folder)."""

    section: str
    backend: str
    params: Mapping[str, Any] = field(default_factory=dict)

    @property
    def is_sim(self) -> bool:
        """True for the simulated device."""
        return self.backend == "sim"


@dataclass(frozen=True)
class Workspace:
    """The box the TCP must stay in: ``min_xyz`` / ``max_xyz`` (3 floats each, metres)."""

    min_xyz: tuple[float, float, float]
    max_xyz: tuple[float, float, float]

    def contains(self, pose) -> bool:
        """True if the position (first 3 numbers) of ``pose`` is inside, bounds included."""
        return all(lo <= float(v) <= hi for v, lo, hi in zip(pose[:3], self.min_xyz, self.max_xyz))

    def box(self):
        """The :class:`~spectrogui.devices.workspace.WorkspaceBox` the arm drivers check."""
        from spectrogui.devices.workspace import WorkspaceBox

        return WorkspaceBox(self.min_xyz, self.max_xyz)


@dataclass(frozen=True)
class Limits:
    """Motion caps of the grasp sequence: m/s and m/s^2 of the TCP."""

    max_speed_m_s: float = 0.25
    max_acceleration_m_s2: float = 1.2


@dataclass(frozen=True)
class RigConfig:
    """A validated rig file. ``waypoints``: ``{name: 6 floats}`` for the waypoints the file
    sets (a subset of :data:`WAYPOINT_NAMES`). ``force_threshold_n`` is the grip force at
    which CLOSE stops. ``path`` is the file it came from (None if built in code)."""

    spectrometer: DeviceConfig
    scene_camera: DeviceConfig
    endoscope_camera: DeviceConfig
    gripper: DeviceConfig
    arm: DeviceConfig
    name: str = "rig"
    seed: int = 0
    waypoints: Mapping[str, tuple[float, ...]] = field(default_factory=dict)
    workspace: Workspace | None = None
    limits: Limits = field(default_factory=Limits)
    force_n: float | None = None
    force_percent: float | None = None
    path: Path | None = None

    # -------------------------------------------------------------- derived
    @property
    def devices(self) -> dict[str, DeviceConfig]:
        """``{section: DeviceConfig}`` in rig order."""
        return {s: getattr(self, s) for s in DEVICE_SECTIONS}

    @property
    def all_sim(self) -> bool:
        """True when every device is simulated."""
        return all(d.is_sim for d in self.devices.values())

    @property
    def force_threshold_n(self) -> float:
        """Grip force threshold in N on the 2F-85's 20-235 N scale: ``force_n``, else the
        force at ``force_percent`` of the force register range (default 2.5 %, the paper's:
        register 6, about 25.1 N)."""
        if self.force_n is not None:
            return float(self.force_n)
        pct = 2.5 if self.force_percent is None else float(self.force_percent)
        return grip_force_from_percent(pct)

    def with_gripper_scale(self, open_count: int, closed_count: int) -> RigConfig:
        """A copy whose gripper section holds the measured ``open_count`` and
        ``closed_count`` (``spectrogui calibrate-gripper``); the rest is kept."""
        grip = self.gripper
        if grip.is_sim:
            raise RigConfigError("the simulated gripper needs no calibration.")
        params = {**grip.params, "open_count": int(open_count), "closed_count": int(closed_count)}
        return replace(self, gripper=replace(grip, params=params))

    def sequence_settings(self) -> dict[str, Any]:
        """Keyword arguments for ``core.sequence.SequenceConfig``: waypoints (None when the
        file sets none: the simulated world's), motion caps and force threshold."""
        return {
            "waypoints": {k: list(v) for k, v in self.waypoints.items()} or None,
            "max_speed_m_s": self.limits.max_speed_m_s,
            "max_acceleration_m_s2": self.limits.max_acceleration_m_s2,
            "force_threshold_n": self.force_threshold_n,
        }

    # -------------------------------------------------------------- loading
    @classmethod
    def load(cls, path: str | os.PathLike) -> RigConfig:
        """Read and validate the rig file at ``path``; :class:`RigConfigError` if unusable."""
        p = Path(path)
        label = str(path)
        try:
            text = p.read_text(encoding="utf-8")
        except FileNotFoundError:
            raise RigConfigError(f"{label}: no such rig file.") from None
        except (OSError, UnicodeDecodeError) as err:
            raise RigConfigError(f"{label}: cannot read it ({err}).") from None
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as err:
            raise RigConfigError(f"{label}: not valid TOML ({err}).") from None
        except RecursionError:
            raise RigConfigError(f"{label}: nested too deeply to be a rig file.") from None
        return cls.from_dict(data, source=label, base_dir=p.resolve().parent, path=p)

    @classmethod
    def from_dict(
        cls,
        data: Mapping[str, Any],
        *,
        source: str = "rig.toml",
        base_dir: Path | None = None,
        path: Path | None = None,
    ) -> RigConfig:
        """Validate parsed TOML ``data``; messages start with ``source``."""
        v = _Validator(source, base_dir)
        return v.rig(data, path)

    # -------------------------------------------------------------- saving
    def with_waypoints(self, poses: Mapping[str, Any]) -> RigConfig:
        """A copy with the waypoints in ``poses`` ({name: 6 numbers}) set, the others kept.

        Raises :class:`RigConfigError` for an unknown name, a malformed pose or a pose
        outside the workspace.
        """
        v = _Validator(str(self.path or "rig"), None)
        merged = dict(self.waypoints)
        for name, pose in poses.items():
            merged[str(name)] = pose
        return replace(self, waypoints=v.waypoints(merged, self.workspace))

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """The file's tables as plain data (what :meth:`save` writes)."""
        out: dict[str, dict[str, Any]] = {"rig": {"name": self.name, "seed": self.seed}}
        for section, dev in self.devices.items():
            table: dict[str, Any] = {"backend": dev.backend}
            table.update({k: v for k, v in dev.params.items() if v is not None})
            if section == "gripper":
                if self.force_n is not None:
                    table["force_n"] = self.force_n
                if self.force_percent is not None:
                    table["force_percent"] = self.force_percent
            out[section] = table
        if self.waypoints:
            out["waypoints"] = {
                k: list(self.waypoints[k]) for k in WAYPOINT_NAMES if k in self.waypoints
            }
        if self.workspace is not None:
            out["workspace"] = {
                "min_xyz": list(self.workspace.min_xyz),
                "max_xyz": list(self.workspace.max_xyz),
            }
        out["limits"] = {
            "max_speed_m_s": self.limits.max_speed_m_s,
            "max_acceleration_m_s2": self.limits.max_acceleration_m_s2,
        }
        return out

    def to_toml(self) -> str:
        """The rig file text (no comments: the schema is documented in rig_example.toml)."""
        lines = [
            "# SpectroGUI rig file, written by SpectroGUI (comments are not kept).",
            "# Every key is explained in resources/rig_example.toml.",
            "",
        ]
        for table, values in self.to_dict().items():
            lines.append(f"[{table}]")
            for key, value in values.items():
                lines.append(f"{key} = {_toml_value(value)}")
            lines.append("")
        return "\n".join(lines)

    def save(self, path: str | os.PathLike | None = None) -> Path:
        """Write the rig file to ``path`` (default: where it was loaded from), atomically:
        a crash leaves the old file or the new one, never half of either. Rewrites the
        whole file, so hand-written comments are lost. Returns the path written."""
        target = Path(path) if path is not None else self.path
        if target is None:
            raise RigConfigError("this rig config has no file to save to; pass a path.")
        atomic_write_text(target, self.to_toml())
        return target

    def waypoint_saver(self) -> Callable[[dict[str, list[float]]], None]:
        """A ``save(poses)`` callback for the grasp wizard's waypoint book: each call writes
        the new waypoints into this rig's file (keeping everything else)."""
        state = {"config": self}

        def save(poses: dict[str, list[float]]) -> None:
            cfg = state["config"].with_waypoints(poses)
            cfg.save()
            state["config"] = cfg

        return save


def load_rig_config(path: str | os.PathLike) -> RigConfig:
    """Shorthand for :meth:`RigConfig.load`."""
    return RigConfig.load(path)


class _Validator:
    """Checks parsed TOML and builds the dataclasses; raises RigConfigError on the first
    problem, naming the table and key."""

    def __init__(self, source: str, base_dir: Path | None) -> None:
        self.source = source
        self.base_dir = base_dir

    def fail(self, where: str, message: str):
        raise RigConfigError(f"{self.source}: {where}{message}")

    def table(self, data: Mapping, name: str) -> Mapping:
        value = data.get(name, {})
        if not isinstance(value, Mapping):
            self.fail("", f"{name} = {_toml_value_safe(value)}: must be a table ([{name}]).")
        return value

    def unknown(self, section: str, table: Mapping, allowed, extra: str = "") -> None:
        for key in table:
            if key not in allowed:
                self.fail(
                    f"[{section}] ",
                    f'unknown key "{key}"{extra}; allowed: {_one_of(allowed) or "none"}.',
                )

    def value(self, section: str, key: str, raw, spec: _Param):
        where = f"[{section}] {key} = {_toml_value_safe(raw)}: "
        kind = spec.kind
        if kind == "bool":
            if not isinstance(raw, bool):
                self.fail(where, "must be true or false.")
            val = raw
        elif kind == "int":
            if isinstance(raw, bool) or not isinstance(raw, int):
                self.fail(where, "must be a whole number.")
            val = raw
        elif kind == "float":
            if isinstance(raw, bool) or not isinstance(raw, (int, float)) or not math.isfinite(raw):
                self.fail(where, "must be a number.")
            val = float(raw)
        elif kind == "source":
            if isinstance(raw, bool) or not isinstance(raw, (str, int)) or raw == "":
                self.fail(
                    where,
                    'must be a device path ("/dev/v4l/by-id/..."), a camera index or a video file.',
                )
            val = raw
            if isinstance(raw, str) and not raw.startswith("/dev/") and self.base_dir:
                val = str((self.base_dir / raw) if not Path(raw).is_absolute() else raw)
        else:  # str, path
            if not isinstance(raw, str):
                self.fail(where, "must be a string in quotes.")
            val = raw
            if kind == "path" and raw and self.base_dir and not Path(raw).is_absolute():
                val = str(self.base_dir / raw)
        if spec.choices is not None and val not in spec.choices:
            self.fail(where, f"must be one of {_one_of(spec.choices)}.")
        if spec.lo is not None and isinstance(val, (int, float)) and not spec.lo <= val <= spec.hi:
            self.fail(where, f"must be between {spec.lo:g} and {spec.hi:g}.")
        return val

    def params(
        self, section: str, table: Mapping, specs: Mapping[str, _Param], backend: str | None = None
    ) -> dict[str, Any]:
        out = {}
        for key, spec in specs.items():
            if key in table:
                out[key] = self.value(section, key, table[key], spec)
            elif spec.default is _REQUIRED:
                what = f" (backend {_toml_value(backend)})" if backend else ""
                self.fail(f"[{section}] ", f"{key} is missing{what}: it is required.")
            else:
                out[key] = spec.default
        return out

    def device(self, section: str, table: Mapping) -> DeviceConfig:
        backends = BACKENDS[section]
        backend = table.get("backend", "sim")
        if backend not in backends:
            self.fail(
                f"[{section}] backend = {_toml_value_safe(backend)}: ",
                f"must be one of {_one_of(backends)}.",
            )
        specs = backends[backend]
        allowed = ("backend", *specs, *_SECTION_KEYS.get(section, ()))
        self.unknown(section, table, allowed, f" for backend {_toml_value(backend)}")
        return DeviceConfig(section, backend, self.params(section, table, specs, backend))

    def vec(self, section: str, key: str, raw, n: int, unit: str) -> tuple[float, ...]:
        ok = (
            isinstance(raw, list)
            and len(raw) == n
            and all(
                isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
                for x in raw
            )
        )
        if not ok:
            self.fail(
                f"[{section}] {key} = {_toml_value_safe(raw)}: ", f"must be {n} numbers ({unit})."
            )
        return tuple(float(x) for x in raw)

    def waypoints(self, table: Mapping, workspace: Workspace | None) -> dict:
        out = {}
        for name, raw in table.items():
            if name not in WAYPOINT_NAMES:
                self.fail(
                    "[waypoints] ",
                    f'unknown waypoint "{name}"; allowed: {_one_of(WAYPOINT_NAMES)}.',
                )
            if not isinstance(raw, list):
                try:
                    raw = [float(x) for x in raw]
                except (TypeError, ValueError):
                    pass
            pose = self.vec(
                "waypoints", name, raw, 6, "x, y, z in metres, rx, ry, rz axis-angle in radians"
            )
            if workspace is not None and not workspace.contains(pose):
                axis = next(
                    a
                    for a, v, lo, hi in zip("xyz", pose, workspace.min_xyz, workspace.max_xyz)
                    if not lo <= v <= hi
                )
                i = "xyz".index(axis)
                self.fail(
                    f"[waypoints] {name}: ",
                    f"{axis} = {pose[i]:g} m is outside the [workspace] box "
                    f"({workspace.min_xyz[i]:g} to {workspace.max_xyz[i]:g} m).",
                )
            out[name] = pose
        return {k: out[k] for k in WAYPOINT_NAMES if k in out}

    def rig(self, data: Mapping, path: Path | None) -> RigConfig:
        known = (*_OTHER_SECTIONS, *DEVICE_SECTIONS)
        for key in data:
            if key not in known:
                self.fail(
                    "", f"unknown table [{key}]; allowed: {', '.join(f'[{k}]' for k in known)}."
                )
        rig_t = self.table(data, "rig")
        self.unknown("rig", rig_t, _RIG_KEYS)
        rig_p = self.params("rig", rig_t, _RIG_KEYS)
        devices = {s: self.device(s, self.table(data, s)) for s in DEVICE_SECTIONS}

        grip_t = self.table(data, "gripper")
        force_n = force_pct = None
        if "force_n" in grip_t and "force_percent" in grip_t:
            self.fail("[gripper] ", "set force_n or force_percent, not both.")
        if "force_n" in grip_t:
            force_n = self.value(
                "gripper",
                "force_n",
                grip_t["force_n"],
                _Param("float", lo=Gripper.min_force_n, hi=Gripper.max_force_n),
            )
        if "force_percent" in grip_t:
            force_pct = self.value(
                "gripper",
                "force_percent",
                grip_t["force_percent"],
                _Param("float", lo=0.0, hi=100.0),
            )

        ws_t = self.table(data, "workspace")
        workspace = None
        if ws_t:
            self.unknown("workspace", ws_t, ("min_xyz", "max_xyz"))
            for key in ("min_xyz", "max_xyz"):
                if key not in ws_t:
                    self.fail(
                        "[workspace] ",
                        f"{key} is missing: the box needs min_xyz and "
                        "max_xyz (3 numbers each, metres).",
                    )
            lo = self.vec("workspace", "min_xyz", ws_t["min_xyz"], 3, "x, y, z in metres")
            hi = self.vec("workspace", "max_xyz", ws_t["max_xyz"], 3, "x, y, z in metres")
            for axis, a, b in zip("xyz", lo, hi):
                if a >= b:
                    self.fail(
                        "[workspace] ",
                        f"min_xyz {axis} ({a:g} m) must be below max_xyz {axis} ({b:g} m).",
                    )
            workspace = Workspace(lo, hi)  # type: ignore[arg-type]
        if devices["arm"].backend != "sim" and workspace is None:
            self.fail(
                "",
                f"[workspace] is missing: a real arm (backend "
                f"{_toml_value(devices['arm'].backend)}) needs the box it may move "
                "in (min_xyz, max_xyz).",
            )

        lim_t = self.table(data, "limits")
        self.unknown("limits", lim_t, _LIMIT_KEYS)
        lim = self.params("limits", lim_t, _LIMIT_KEYS)
        wps = self.waypoints(self.table(data, "waypoints"), workspace)
        return RigConfig(
            **devices,
            name=rig_p["name"],
            seed=rig_p["seed"],
            waypoints=wps,
            workspace=workspace,
            limits=Limits(**lim),
            force_n=force_n,
            force_percent=force_pct,
            path=path,
        )


def _toml_value_safe(value) -> str:
    try:
        return _toml_value(value)
    except TypeError:
        return repr(value)
