"""Data shipped with the app (icons, default taxonomy, default rig config).

In the repository this is the top-level ``resources/`` folder; installed, it is the package
``spectrogui.resources``.
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

__all__ = ["resource_path"]


def resource_path(name: str) -> Path:
    """Path of the shipped resource ``name`` (e.g. ``"spectrogui.svg"``)."""
    return Path(str(files(__name__).joinpath(name)))
