"""How this installation of SpectroGUI is started: the command a desktop entry runs."""

from __future__ import annotations

import sys
from pathlib import Path

__all__ = ["launcher_command"]


def launcher_command() -> list[str]:
    """The command line that starts this very installation, absolute paths only.

    The bundle's own executable when frozen (PyInstaller), else the ``spectrogui`` script
    beside the running interpreter (a venv's or pipx's ``bin/``), else ``python -m
    spectrogui`` with this interpreter. The venv's paths are kept as they are (not resolved),
    so the entry keeps the venv's site-packages.
    """
    exe = Path(sys.executable).absolute()
    if getattr(sys, "frozen", False):
        return [str(exe)]
    script = exe.parent / "spectrogui"
    if script.is_file():
        return [str(script)]
    return [str(exe), "-m", "spectrogui"]
