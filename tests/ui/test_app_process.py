"""The real program: starts on the simulated rig, quits cleanly on Ctrl+C with devices running."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time


def test_app_starts_and_quits_cleanly_on_ctrl_c(tmp_path):
    env = dict(os.environ, QT_QPA_PLATFORM="offscreen", PYTHONFAULTHANDLER="1")
    proc = subprocess.Popen(
        [sys.executable, "-m", "spectrogui", "--home", str(tmp_path)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    try:
        deadline = time.monotonic() + 30
        lines = []
        while time.monotonic() < deadline:
            line = proc.stderr.readline()
            lines.append(line)
            if "SpectroGUI running" in line or proc.poll() is not None:
                break
        assert any("SpectroGUI running" in ln for ln in lines), "".join(lines)
        time.sleep(1.5)  # every device streaming
        proc.send_signal(signal.SIGINT)
        _out, err = proc.communicate(timeout=15)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    err = "".join(lines) + err
    assert proc.returncode == 0, err
    assert "SpectroGUI stopped cleanly" in err
    for bad in (
        "Traceback",
        "Exception ignored",
        "QThread",
        "did not stop in time",
        "Fatal Python error",
    ):
        assert bad not in err, err
    assert (tmp_path / "settings.json").exists() or (tmp_path / "window.ini").exists()
