"""Start a Python module of this app as a child process, also from the bundled app.

Children such as the ur_rtde worker run as ``python -m MODULE``. In the PyInstaller bundle
``sys.executable`` is the app itself, not a Python: its entry point
(``packaging/bundle_entry.py``) calls :func:`run_child_from_argv`, which runs ``[-u] -m
MODULE ARGS`` as Python would, so the same command line works in both. Qt-free and
dependency-free: the device layer uses it.
"""

from __future__ import annotations

import runpy
import sys

__all__ = ["frozen", "module_command", "run_child_from_argv"]


def frozen() -> bool:
    """True inside the bundled (PyInstaller) app."""
    return bool(getattr(sys, "frozen", False))


def module_command(module: str, *args: str, unbuffered: bool = False) -> list[str]:
    """The command line that runs ``python -m module args`` with this app's interpreter.

    Frozen, ``sys.executable`` is the bundle's executable, which understands the same
    ``[-u] -m MODULE`` (see :func:`run_child_from_argv`).
    """
    return [sys.executable, *(["-u"] if unbuffered else []), "-m", module, *args]


def run_child_from_argv(argv: list[str]) -> bool:
    """If ``argv`` (``sys.argv``) asks for ``[-u] -m MODULE ARGS``, run MODULE as ``__main__``
    with ``sys.argv = [MODULE, *ARGS]`` and return True (after it returns; a ``SystemExit``
    passes through); else return False and do nothing."""
    rest = argv[1:]
    unbuffered = False
    if rest[:1] == ["-u"]:
        unbuffered, rest = True, rest[1:]
    if len(rest) < 2 or rest[0] != "-m":
        return False
    if unbuffered:
        for stream in (sys.stdout, sys.stderr):
            if stream is not None and hasattr(stream, "reconfigure"):
                stream.reconfigure(line_buffering=True, write_through=True)
    module = rest[1]
    sys.argv = [module, *rest[2:]]
    runpy.run_module(module, run_name="__main__", alter_sys=True)
    return True
