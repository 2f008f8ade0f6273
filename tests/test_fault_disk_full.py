"""A disk that fills while recording: bounded memory, one line naming the disk, exit code
and last line that agree with the file, nothing committed lost (a 3 MB tmpfs)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

from spectrogui.core.session.disk_space import FreeSpaceMonitor


@pytest.fixture
def small_disk():
    """A 3 MB tmpfs, mounted for the test (needs root and a kernel that allows it)."""
    folder = Path(tempfile.mkdtemp(prefix="sg-full-"))
    res = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=3m", "tmpfs", str(folder)],
        capture_output=True,
        text=True,
    )
    if res.returncode != 0:
        folder.rmdir()
        pytest.skip(f"cannot mount a small tmpfs here ({res.stderr.strip() or 'not root'})")
    try:
        yield folder
    finally:
        subprocess.run(["umount", str(folder)], check=False)
        folder.rmdir()


def test_recording_onto_a_full_disk_stops_keeps_what_is_committed_and_says_so(small_disk):
    out = small_disk / "f.sgsession"
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "spectrogui",
            "record",
            "--sim",
            "--seconds",
            "20",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert res.returncode == 1, res.stderr
    assert "Traceback" not in res.stderr
    assert f"the disk at {small_disk} (tmpfs) is full" in res.stderr
    assert f"the disk at {small_disk} (tmpfs) is nearly full" in res.stderr  # warned first
    last = res.stdout.strip().splitlines()[-1]
    committed = [ln for ln in res.stdout.splitlines() if ln.startswith("committed ")][-1]
    info = subprocess.run(
        [sys.executable, "-m", "spectrogui", "info", str(out), "--json"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    trial = json.loads(info.stdout)["trials"][0]
    assert last.startswith(f"trial 1 (green apple/real) {trial['status']}:"), last
    assert trial["status"] in ("failed", "interrupted")
    # Everything the recorder reported committed is in the file.
    for pair in committed.split()[1:]:
        stream, n = pair.split("=")
        assert trial["counts"][stream] >= int(n), (stream, n, trial["counts"])
        assert f"{trial['counts'][stream]} {stream}" in last
    assert not list(small_disk.glob(".*.partial"))  # the space reserve is gone


def test_the_free_space_monitor_warns_then_calls_the_disk_full(tmp_path, monkeypatch):
    mon = FreeSpaceMonitor(tmp_path / "x.sgsession", warn_bytes=10_000_000, reserve_bytes=1_000_000)
    free = {"n": 50_000_000}
    monkeypatch.setattr(mon, "_statvfs", lambda: (free["n"], 100_000_000))
    assert mon.check().level == "ok"
    free["n"] = 5_000_000
    low = mon.check()
    assert low.level == "low" and "nearly full" in low.message and "disk at" in low.message
    free["n"] = 900_000
    full = mon.check()
    assert full.level == "full" and "x.sgsession stopped" in full.message
    assert os.fspath(tmp_path) not in full.message or "disk at" in full.message


def test_a_step_in_free_space_seen_just_after_a_look_does_not_call_the_disk_full(tmp_path):
    # A checkpoint frees nothing and writes 1 MB at once; the next look comes 5 ms later.
    # Measured over those 5 ms the disk fills at 200 MB/s, whose 3 s reserve (600 MB) would
    # stop the recording with 599 MB free.
    clock = {"t": 0.0}
    free = {"n": 600_000_000}
    mon = FreeSpaceMonitor(tmp_path / "x.sgsession", clock=lambda: clock["t"])
    mon._statvfs = lambda: (free["n"], 100_000_000_000)
    assert mon.check().level == "ok"
    clock["t"], free["n"] = 0.005, 599_000_000
    assert mon.check().level == "ok"
    clock["t"], free["n"] = 2.0, 598_000_000  # 1 MB/s over 2 s: ten minutes left
    assert mon.check().level == "ok"
    clock["t"], free["n"] = 3.0, 588_000_000  # now 10 MB/s: a minute left
    low = mon.check()
    assert low.level == "low" and "min of recording left" in low.message
