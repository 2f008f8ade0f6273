"""A private virtual X server (Xvfb) for the tests and scripts that need a real screen: the
screen-fit probe, the bundle test and ``make screenshot`` (packaging/screenshot.py)."""

from __future__ import annotations

import os
import shutil
import subprocess
from collections.abc import Iterator
from contextlib import contextmanager


def available() -> bool:
    """Whether Xvfb is installed (``make test-deps`` installs it)."""
    return shutil.which("Xvfb") is not None


def start(width: int, height: int) -> tuple[subprocess.Popen, str] | None:
    """Start Xvfb with one ``width`` x ``height`` x 24 screen on a free display number (the
    server picks it: ``-displayfd``); ``(process, ":N")``, or None when it did not start."""
    read, write = os.pipe()
    proc = subprocess.Popen(
        ["Xvfb", "-displayfd", str(write), "-screen", "0", f"{width}x{height}x24"]
        + ["-nolisten", "tcp"],
        pass_fds=(write,),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    os.close(write)
    with os.fdopen(read) as f:
        number = f.readline().strip()
    if not number:
        proc.kill()
        proc.wait(timeout=30)
        return None
    return proc, f":{number}"


@contextmanager
def display(width: int, height: int) -> Iterator[str]:
    """A running Xvfb's DISPLAY for the ``with`` block (stopped after it); RuntimeError when
    it does not start."""
    started = start(width, height)
    if started is None:
        raise RuntimeError("Xvfb did not start")
    proc, name = started
    try:
        yield name
    finally:
        proc.terminate()
        proc.wait(timeout=30)


def environment(name: str) -> dict[str, str]:
    """This process's environment pointed at X display ``name`` (Qt on xcb, no Wayland)."""
    env = {**os.environ, "DISPLAY": name, "QT_QPA_PLATFORM": "xcb"}
    env.pop("WAYLAND_DISPLAY", None)
    return env
