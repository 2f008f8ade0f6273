"""Headless subcommands of ``spectrogui`` (no display needed).

Each module here has ``NAME``, ``HELP``, ``add_arguments(parser)`` and ``run(args) -> int``
and is listed in :data:`COMMANDS`. Commands report problems as one clear line on stderr and
exit non-zero; they never print a traceback for bad input.
"""

from __future__ import annotations

import importlib

__all__ = ["COMMANDS", "load"]

#: Module names of the subcommands, in the order ``--help`` lists them.
COMMANDS: list[str] = [
    "record",
    "info",
    "check",
    "copy_session",
    "export",
    "import_data",
    "review",
    "collect",
    "calibrate",
    "probe",
    "calibrate_gripper",
    "train",
    "evaluate",
    "examples",
    "install_desktop",
    "install_udev",
]


def load(name: str):
    """Import the subcommand module ``name``."""
    return importlib.import_module(f"{__name__}.{name}")
