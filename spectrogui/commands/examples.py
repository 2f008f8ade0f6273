"""``spectrogui examples [DIR]``: copy the example plan and rig file out of the package.

An installed SpectroGUI (wheel, pipx, bundle) has no ``resources/`` folder to look into:
this writes ``example_plan.toml`` and ``rig_example.toml`` (every key documented) into
``DIR`` (default: the current folder) to edit. Existing files are left alone.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

NAME = "examples"
HELP = "copy the example dataset plan and rig file (every key documented) into a folder"

EXAMPLES = ("example_plan.toml", "rig_example.toml")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments: the target folder."""
    parser.add_argument(
        "folder", nargs="?", default=".", type=Path, help="where to write them (default: here)"
    )


def run(args) -> int:
    """Copy the examples; 1 if the folder cannot be written."""
    from spectrogui.resources import resource_path

    folder: Path = args.folder
    try:
        folder.mkdir(parents=True, exist_ok=True)
        for name in EXAMPLES:
            target = folder / name
            if target.exists():
                print(f"{target} exists: left as it is")
                continue
            target.write_bytes(resource_path(name).read_bytes())
            print(f"wrote {target}")
    except OSError as err:
        print(f"spectrogui examples: cannot write {err.filename}: {err.strerror}", file=sys.stderr)
        return 1
    return 0
