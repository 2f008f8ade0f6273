"""The main window on real screens (Xvfb, the xcb platform): it fits, STOP is on screen.

Each screen size gets its own X server and app process (the rest of the suite runs
offscreen, which knows no screen size). Screenshots go to the test's tmp dir.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

PROBE = Path(__file__).with_name("screen_fit_probe.py")


def _xvfb(width: int, height: int):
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
        pytest.fail("Xvfb did not start")
    return proc, f":{number}"


@pytest.mark.skipif(
    shutil.which("Xvfb") is None,
    reason="Xvfb missing: run `make test-deps` (packaging/test-deps.sh installs xvfb)",
)
@pytest.mark.parametrize("width,height", [(1366, 768), (1920, 1080)])
def test_the_main_window_fits_the_screen_with_stop_in_view(tmp_path, width, height):
    proc, display = _xvfb(width, height)
    shot = tmp_path / f"main_window_{width}x{height}.png"
    env = {**os.environ, "DISPLAY": display, "QT_QPA_PLATFORM": "xcb"}
    env.pop("WAYLAND_DISPLAY", None)
    try:
        run = subprocess.run(
            [sys.executable, str(PROBE), str(tmp_path / "home"), str(shot)],
            env=env,
            capture_output=True,
            text=True,
            timeout=120,
        )
    finally:
        proc.terminate()
        proc.wait(timeout=30)
    assert run.returncode == 0, run.stderr[-2000:]
    report = json.loads(run.stdout.strip().splitlines()[-1])
    sx, sy, sw, sh = report["screen"]
    assert (sw, sh) == (width, height)
    mw, mh = report["minimum"]
    assert mw <= sw and mh <= sh, f"minimum size {mw}x{mh} exceeds the {sw}x{sh} screen"
    x, y, w, h = report["window"]
    assert x + w <= sx + sw and y + h <= sy + sh, f"window {report['window']} off screen"
    x, y, w, h = report["stop"]
    assert report["stop_visible"] and report["stop_enabled"]
    assert w >= 80 and h >= 40, "STOP is a big button"
    assert sx <= x and sy <= y and x + w <= sx + sw and y + h <= sy + sh, (
        f"STOP at {report['stop']} is outside the {sw}x{sh} screen"
    )
    assert shot.stat().st_size > 10_000, "a screenshot of what a person sees"
    print(f"screenshot: {shot}")
