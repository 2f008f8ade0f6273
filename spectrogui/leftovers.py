"""Find and remove what killed runs left behind: ``.NAME.PID.partial`` files and folders of
exports and copies, ``.NAME.PID.importing`` sessions of imports (and their SQLite
``-journal``/``-wal``/``-shm``).

A leftover is only removed when the process that wrote it (the PID in its name) is gone, so
a second export running at the same time keeps its work. Layer-free: the CLI calls it for
the folders of the files a command names.
"""

from __future__ import annotations

import os
import re
import shutil
from collections.abc import Iterable
from pathlib import Path

__all__ = ["clean_leftovers", "find_leftovers"]

_LEFTOVER = re.compile(r"^\.(?P<name>.+)\.(?P<pid>\d+)\.(?P<kind>partial|importing)(?:-\w+)?$")


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process
        return True
    except OSError:
        return False
    return True


def _size(path: Path) -> int:
    if path.is_dir():
        return sum(f.stat().st_size for f in path.rglob("*") if f.is_file())
    return path.stat().st_size


def find_leftovers(folder: str | os.PathLike) -> list[Path]:
    """Leftovers of dead processes directly inside ``folder``."""
    folder = Path(folder)
    try:
        entries = list(folder.iterdir())
    except OSError:
        return []
    out = []
    for entry in entries:
        m = _LEFTOVER.match(entry.name)
        if m and not _alive(int(m["pid"])):
            out.append(entry)
    return sorted(out)


def clean_leftovers(paths: Iterable[str | os.PathLike]) -> list[str]:
    """Remove the leftovers in the folders of ``paths`` (files or folders a command uses);
    returns one line per folder that had any, for the user."""
    folders: dict[str, Path] = {}
    for p in paths:
        if not p:
            continue
        p = Path(os.path.abspath(p))
        try:
            is_dir = p.is_dir()
        except OSError:  # a name too long, ...: the command itself will say so
            continue
        for folder in (p.parent, p) if is_dir else (p.parent,):
            folders.setdefault(str(folder), folder)
    lines = []
    for folder in folders.values():
        found = find_leftovers(folder)
        if not found:
            continue
        removed, size, kept = 0, 0, []
        for entry in found:
            try:
                n = _size(entry)
                if entry.is_dir():
                    shutil.rmtree(entry)
                else:
                    entry.unlink()
            except OSError:
                kept.append(entry.name)
                continue
            removed += 1
            size += n
        if removed:
            lines.append(
                f"removed {removed} unfinished file(s) ({size / 1e6:.1f} MB) that an "
                f"interrupted export, import, copy or recording left in {folder}"
            )
        if kept:
            lines.append(f"could not remove unfinished files in {folder}: {', '.join(kept)}")
    return lines
