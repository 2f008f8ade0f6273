"""The main window on real screens (Xvfb, the xcb platform): it fits, STOP is on screen.

Each screen size gets its own X server and app process (the rest of the suite runs
offscreen, which knows no screen size); the probe clicks through the four workspaces.
Screenshots go to the test's tmp dir, and to ``$SPECTROGUI_SCREEN_FIT_SHOTS`` when set.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tests import xvfb

PROBE = Path(__file__).with_name("screen_fit_probe.py")


WORKSPACES = ("collect", "review", "train", "demo")
#: Where the screenshots go besides the test's tmp dir (e.g. to look at them or for the guide).
KEEP_SHOTS = os.environ.get("SPECTROGUI_SCREEN_FIT_SHOTS")


@pytest.mark.skipif(
    not xvfb.available(),
    reason="Xvfb missing: run `make test-deps` (packaging/test-deps.sh installs xvfb)",
)
@pytest.mark.parametrize("width,height", [(1366, 768), (1920, 1080)])
def test_the_main_window_fits_the_screen_with_stop_in_view_in_every_workspace(
    tmp_path, width, height
):
    shots = tmp_path / f"{width}x{height}"
    with xvfb.display(width, height) as display:
        run = subprocess.run(
            [sys.executable, str(PROBE), str(tmp_path / "home"), str(shots)],
            env=xvfb.environment(display),
            capture_output=True,
            text=True,
            timeout=180,
        )
    assert run.returncode == 0, run.stderr[-2000:]
    reports = json.loads(run.stdout.strip().splitlines()[-1])
    assert sorted(reports) == sorted(WORKSPACES), "every workspace was shown"
    for workspace, report in reports.items():
        where = f"{workspace} at {width}x{height}"
        assert report["checked"], f"{where}: its button is the checked one"
        sx, sy, sw, sh = report["screen"]
        assert (sw, sh) == (width, height)
        mw, mh = report["minimum"]
        assert mw <= sw and mh <= sh, f"{where}: minimum size {mw}x{mh} exceeds the screen"
        x, y, w, h = report["window"]
        assert x + w <= sx + sw and y + h <= sy + sh, f"{where}: window {report['window']} off"
        x, y, w, h = report["stop"]
        assert report["stop_visible"] and report["stop_enabled"], where
        assert w >= 80 and h >= 40, "STOP is a big button"
        assert sx <= x and sy <= y and x + w <= sx + sw and y + h <= sy + sh, (
            f"{where}: STOP at {report['stop']} is outside the screen"
        )
        groups = report["tab_groups"]
        assert len(groups) == len({tuple(g) for g in groups}), (
            f"{where}: a group of panes shows two tab bars (one left behind): {groups}"
        )
        shot = shots / f"{workspace}.png"
        assert shot.stat().st_size > 10_000, f"{where}: a screenshot of what a person sees"
    train = reports["train"]
    x, y, w, h = train["train_button"]
    assert train["train_button_whole"] and x + w <= width and y + h <= height, (
        f"train at {width}x{height}: the Train button {train['train_button']} is in view "
        "without scrolling"
    )
    assert not train["squeezed"], f"train at {width}x{height}: fields cut {train['squeezed']}"
    assert "wizard" in reports["collect"]["shown"] and "wizard" not in reports["demo"]["shown"]
    assert "sessions" in reports["review"]["shown"] and reports["train"]["shown"] == [
        "live",
        "training",
    ]
    if KEEP_SHOTS:
        shutil.copytree(shots, Path(KEEP_SHOTS) / shots.name, dirs_exist_ok=True)
    print(f"screenshots: {shots}")
