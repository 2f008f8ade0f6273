"""``--out`` on a network folder: the command records locally, then moves the file there.

:func:`run_staged` wraps a recording command's ``run``: when ``args.out`` is on a network
filesystem (:mod:`spectrogui.core.session.staging`) it says so on stderr, points
``args.out`` at a local file, runs the command, and moves the finished session to the
network folder, whatever the command's exit code (what was recorded is never left behind
silently). A failed move keeps the local file, names it, and exits 1.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path

__all__ = ["run_staged"]


def run_staged(args, name: str, run: Callable[[object], int]) -> int:
    """``run(args)`` with ``args.out`` staged locally when it is on a network folder."""
    from spectrogui.core.session.errors import SessionError
    from spectrogui.core.session.file_access import folder_problem
    from spectrogui.core.session.staging import stage_for

    out = getattr(args, "out", None)
    if not out:
        return run(args)
    try:
        staging = stage_for(out)
    except SessionError as err:
        print(f"spectrogui {name}: {err}", file=sys.stderr, flush=True)
        return 1
    if staging is None:
        return run(args)
    problem = folder_problem(out)
    if problem:  # checked on the share itself: refuse before anything is recorded
        print(f"spectrogui {name}: {out}: {problem}", file=sys.stderr, flush=True)
        return 2
    print(f"spectrogui {name}: {staging.announce()}", file=sys.stderr, flush=True)
    args.out = str(staging.local)
    try:
        code = run(args)
    finally:
        args.out = out
    if not Path(staging.local).exists():
        return code
    try:
        target = staging.publish()
    except SessionError as err:
        print(f"spectrogui {name}: {err}", file=sys.stderr, flush=True)
        return code or 1
    print(f"spectrogui {name}: moved the session to {target}", file=sys.stderr, flush=True)
    return code
