"""The bundled app (``make bundle``) runs on its own: version, window, ur_rtde worker.

Marked ``bundle``: run by ``make bundle-test`` after the build, not by ``make test``. Every
command runs from an empty folder with an environment that names no Python or venv, so
the bundle can only use what it carries.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import time
from pathlib import Path

import pytest

from spectrogui import __version__
from spectrogui.devices.emulators.rtde_process import RTDEEmulatorProcess, pick_free_host
from tests import xvfb as xvfb_server

ROOT = Path(__file__).resolve().parents[1]
BUNDLE = ROOT / "dist" / "spectrogui" / "spectrogui"

pytestmark = pytest.mark.bundle


@pytest.fixture(scope="module")
def bundle() -> Path:
    if not BUNDLE.is_file():
        pytest.fail(f"{BUNDLE} does not exist: run `make bundle` first")
    return BUNDLE


@pytest.fixture
def clean_env(tmp_path) -> dict[str, str]:
    """No PYTHON*, no venv on PATH, a fresh app home."""
    env = {
        k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "VIRTUAL_ENV", "QT_"))
    }
    env["PATH"] = "/usr/local/bin:/usr/bin:/bin"
    env["SPECTROGUI_HOME"] = str(tmp_path / "home")
    return env


def test_bundle_prints_its_version(bundle, tmp_path, clean_env):
    res = subprocess.run(
        [str(bundle), "--version"],
        cwd=tmp_path,
        env=clean_env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == f"spectrogui {__version__}"


def test_bundle_installs_a_menu_entry_that_starts_the_bundle(bundle, tmp_path, clean_env):
    env = {**clean_env, "XDG_DATA_HOME": str(tmp_path / "xdg")}
    res = subprocess.run(
        [str(bundle), "install-desktop"],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 0, res.stderr
    entry = (tmp_path / "xdg" / "applications" / "spectrogui.desktop").read_text()
    assert f"\nExec={bundle}\n" in entry


def test_bundle_carries_qt_xcb_plugin_with_every_library_it_needs(bundle):
    plugin = bundle.parent / "_internal" / "PySide6" / "Qt" / "plugins" / "platforms" / "libqxcb.so"
    assert plugin.is_file()
    ldd = subprocess.run(["ldd", str(plugin)], capture_output=True, text=True, timeout=60).stdout
    assert "not found" not in ldd, ldd


def test_bundle_runs_the_ur_rtde_worker_as_its_own_child(bundle, tmp_path, clean_env):
    proc = subprocess.Popen(
        [str(bundle), "-m", "spectrogui.devices.ur.rtde_worker"],
        cwd=tmp_path,
        env=clean_env,
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
    )
    try:
        first = proc.stdout.readline()
        assert json.loads(first) == {"ready": True}  # ur_rtde loaded inside the bundle
    finally:
        proc.stdin.close()  # the worker's signal to exit
        assert proc.wait(timeout=60) == 0


@pytest.fixture
def xvfb():
    """A virtual X server; its DISPLAY."""
    if shutil.which("Xvfb") is None or shutil.which("xwininfo") is None:
        pytest.fail("Xvfb / xwininfo missing: run `make test-deps` (packaging/test-deps.sh)")
    with xvfb_server.display(1400, 900) as display:
        yield display


def windows(display: str) -> str:
    return subprocess.run(
        ["xwininfo", "-root", "-tree"],
        env={**os.environ, "DISPLAY": display},
        capture_output=True,
        text=True,
        timeout=30,
    ).stdout


def children(pid: int) -> list[str]:
    out = subprocess.run(
        ["ps", "-ww", "--ppid", str(pid), "-o", "args="], capture_output=True, text=True, timeout=30
    ).stdout
    return [line.strip() for line in out.splitlines() if line.strip()]


def test_bundle_runs_the_rtde_emulator_unbuffered_as_python_would(bundle, tmp_path, clean_env):
    host = pick_free_host()
    proc = subprocess.Popen(
        [str(bundle), "-u", "-m", "spectrogui.devices.emulators.rtde", "--host", host],
        cwd=tmp_path,
        env=clean_env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        assert proc.stdout.readline().strip() == f"RTDE emulator ready on {host}"
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=60)


@pytest.fixture
def arm_rig(tmp_path):
    """A rig file whose arm is an RTDE emulator (the rest simulated); started with a
    generous timeout, since this machine may be busy."""
    emulator = RTDEEmulatorProcess(pick_free_host(), startup_timeout_s=120).start()
    rig = tmp_path / "rig.toml"
    rig.write_text(
        f'[rig]\nname = "bundle test rig"\n\n[arm]\nbackend = "ur-rtde"\nhost = "{emulator.host}"\n'
        "\n[workspace]\nmin_xyz = [-0.5, -0.5, 0.0]\nmax_xyz = [0.5, 0.5, 0.5]\n"
    )
    yield rig
    emulator.stop()


def test_bundle_window_comes_up_and_drives_the_arm_through_its_ur_rtde_worker(
    bundle, tmp_path, clean_env, xvfb, arm_rig
):
    env = {**clean_env, "DISPLAY": xvfb, "QT_QPA_PLATFORM": "xcb"}
    proc = subprocess.Popen(
        [str(bundle), "--rig", str(arm_rig)],
        cwd=tmp_path,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    log = Path(clean_env["SPECTROGUI_HOME"]) / "spectrogui.log"
    try:
        deadline = time.monotonic() + 180
        while time.monotonic() < deadline and proc.poll() is None:
            if '("spectrogui" "SpectroGUI")' in windows(xvfb) and "running on" in (
                log.read_text() if log.exists() else ""
            ):
                break
            time.sleep(1)
        assert proc.poll() is None, proc.stdout.read()
        tree = windows(xvfb)
        # the title names the app and the rig, WM_CLASS is the desktop entry's
        assert '"SpectroGUI — bundle test rig (rig.toml)": ("spectrogui" "SpectroGUI")' in tree, (
            tree
        )
        # ur_rtde runs in the worker the bundle started from itself with -m.
        kids = children(proc.pid)
        assert any("-m spectrogui.devices.ur.rtde_worker" in k for k in kids), kids
        text = log.read_text()
        assert "SpectroGUI running on the bundle test rig" in text
        assert "arm: " not in text.split("running on")[0], text  # no arm warning at start
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)  # what Ctrl+C does: the window closes
        code = proc.wait(timeout=120)
    assert code == 0
    assert "SpectroGUI stopped cleanly" in log.read_text()
    assert "Traceback" not in log.read_text()
