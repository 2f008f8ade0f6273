"""The replay rig: a recorded session's streams played back as the devices of a rig.

``build_replay_rig(...)`` takes plain arrays (the composition root reads them from the
session file: nothing under ``devices/`` reads a session) and returns a
:class:`~spectrogui.devices.rig.Rig` whose spectrometer, cameras, gripper and arm play the
recording on the hub's clock, at ``speed`` times real time, once or in a loop. The rig's
``extras["replay clock"]`` is the shared :class:`ReplayClock` (trial starts, end of replay).
"""

from __future__ import annotations

import numpy as np

from spectrogui.devices.replay.clock import ReplayClock
from spectrogui.devices.replay.devices import (
    ReplayArm,
    ReplayCamera,
    ReplayFrames,
    ReplayGripper,
    ReplaySpectra,
    ReplaySpectrometer,
)
from spectrogui.devices.rig import Rig

__all__ = [
    "build_replay_rig",
    "ReplayClock",
    "ReplaySpectra",
    "ReplayFrames",
    "ReplaySpectrometer",
    "ReplayCamera",
    "ReplayGripper",
    "ReplayArm",
]


def build_replay_rig(
    spectra: ReplaySpectra,
    *,
    scene: ReplayFrames | None = None,
    endoscope: ReplayFrames | None = None,
    gripper: dict[str, np.ndarray] | None = None,
    arm: dict[str, np.ndarray] | None = None,
    trial_starts_ns=(),
    identities: dict[str, dict] | None = None,
    speed: float = 1.0,
    loop: bool = False,
    name: str = "replay",
) -> Rig:
    """A rig playing the recorded streams (see the module docstring); nothing opened.

    Times are the recording's ``t_ns`` (ns); the replay spans the first to the last sample
    of any stream. ``trial_starts_ns``: recorded trial starts, reported by the clock as the
    spectra pass them. ``identities``: recorded device identities by stream name
    ("spectrometer", "scene", "endoscope", "gripper", "arm"). ValueError for a speed <= 0.
    """
    ids = identities or {}
    times = [np.asarray(spectra.t_ns, np.int64)]
    for frames in (scene, endoscope):
        if frames is not None:
            times.append(np.asarray(frames.t_ns, np.int64))
    for cols in (gripper, arm):
        if cols is not None:
            times.append(np.asarray(cols["t_ns"], np.int64))
    times = [t for t in times if t.size]
    t0 = min(int(t[0]) for t in times) if times else 0
    t1 = max(int(t[-1]) for t in times) if times else 0
    clock = ReplayClock(t0, t1, speed=speed, loop=loop, trial_starts_ns=trial_starts_ns)
    rig = Rig(
        spectrometer=ReplaySpectrometer(
            spectra, clock, identity=ids.get("spectrometer"), name="spectrometer"
        ),
        scene_camera=ReplayCamera(scene, clock, identity=ids.get("scene"), name="scene camera"),
        endoscope_camera=ReplayCamera(
            endoscope, clock, identity=ids.get("endoscope"), name="endoscope camera"
        ),
        gripper=ReplayGripper(gripper, clock, identity=ids.get("gripper"), name="gripper"),
        arm=ReplayArm(arm, clock, identity=ids.get("arm"), name="arm"),
        name=name,
    )
    rig.extras["replay clock"] = clock
    return rig
