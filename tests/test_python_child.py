"""Children started as ``-m MODULE`` also start from the bundled app (frozen executable)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from spectrogui.devices.ur.rtde_client import RTDEWorkerProcess
from spectrogui.python_child import module_command, run_child_from_argv

ROOT = Path(__file__).resolve().parents[1]
ENTRY = ROOT / "packaging" / "bundle_entry.py"


def test_module_command_is_python_dash_m_with_this_interpreter():
    assert module_command("a.b", "--x") == [sys.executable, "-m", "a.b", "--x"]
    assert module_command("a.b", unbuffered=True)[:3] == [sys.executable, "-u", "-m"]


def test_the_bundle_entry_runs_a_dash_m_module_with_its_arguments(tmp_path, monkeypatch):
    (tmp_path / "child_probe.py").write_text(
        "import sys\nif __name__ == '__main__':\n"
        "    sys.modules['child_probe_seen'] = sys.argv[:]\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(sys, "argv", sys.argv[:])
    assert run_child_from_argv(["spectrogui", "-u", "-m", "child_probe", "--port", "1"])
    argv = sys.modules.pop("child_probe_seen")  # as python -m sets it: the module's file first
    assert argv[0].endswith("child_probe.py") and argv[1:] == ["--port", "1"]
    assert not run_child_from_argv(["spectrogui", "--version"])
    assert not run_child_from_argv(["spectrogui", "record", "-m", "x"])


@pytest.fixture
def frozen_app(tmp_path, monkeypatch) -> Path:
    """``sys.executable`` as a bundle: a program that is not Python and runs the entry point."""
    exe = tmp_path / "spectrogui"
    exe.write_text(f'#!/bin/sh\nexec "{sys.executable}" "{ENTRY}" "$@"\n')
    exe.chmod(0o755)
    monkeypatch.setattr(sys, "executable", str(exe))
    monkeypatch.setattr(sys, "frozen", True, raising=False)
    return exe


def test_in_a_frozen_app_the_ur_rtde_worker_starts_through_the_apps_executable(frozen_app):
    pytest.importorskip("rtde_control", reason="ur_rtde is x86-64 only")
    worker = RTDEWorkerProcess().start()
    try:
        assert worker.alive
        cmdline = Path(f"/proc/{worker.pid}/cmdline").read_bytes().split(b"\0")
        assert str(ENTRY).encode() in cmdline and b"spectrogui.devices.ur.rtde_worker" in cmdline
    finally:
        worker.stop()
    assert not worker.alive


def test_the_frozen_apps_executable_still_is_the_app(frozen_app):
    out = subprocess.run(
        [str(frozen_app), "--version"], capture_output=True, text=True, timeout=120
    )
    assert out.stdout.startswith("spectrogui ")
