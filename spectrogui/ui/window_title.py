"""The main window's title: the app and the rig it drives, so a screen shows which it is."""

from __future__ import annotations

from pathlib import Path

__all__ = ["window_title"]

APP = "SpectroGUI"
REPLAY_PREFIX = "replay of "  # the replay rig's name (composition.build_replay_rig_for)


def window_title(rig) -> str:
    """``"SpectroGUI — simulated rig"``, ``"SpectroGUI — replay: demo.sgsession"`` or, for a
    rig file, ``"SpectroGUI — <rig name> (lab.toml)"``; other rigs by their name (the sim
    rig's is "simulated rig", the emulated one's "emulated rig")."""
    name = str(getattr(rig, "name", "") or "")
    path = getattr(getattr(rig, "config", None), "path", None)
    if path:
        what = f"{name} ({Path(path).name})" if name else Path(path).name
    elif name.startswith(REPLAY_PREFIX):
        what = "replay: " + name.removeprefix(REPLAY_PREFIX)
    else:  # "simulated rig", "emulated rig"
        what = name
    return f"{APP} — {what}" if what else APP
