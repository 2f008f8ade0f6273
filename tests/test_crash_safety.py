"""Crash safety: a recording killed with SIGKILL loses nothing it reported committed.

``spectrogui record`` runs as a separate process and is killed with SIGKILL at 20 random
moments, every run into the same file. After each kill the file must open (read-only and
read-write), hold every sample the recorder reported committed (the per-stream rows equal
the progress row the recorder wrote in the same transaction, and are at least what its last
``committed`` line on stdout said), show the killed trial as ``interrupted``, and keep every
earlier trial as it was; the next run must add exactly one new trial.
"""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from spectrogui.core.session import Session

STREAMS = ("spectrometer", "scene", "endoscope", "gripper", "arm")
KILLS = 20
SEED = 20261212


def record_cmd(path: Path, seconds: float) -> list[str]:
    return [
        sys.executable,
        "-m",
        "spectrogui",
        "record",
        "--sim",
        "--seconds",
        str(seconds),
        "--out",
        str(path),
        "--rate",
        "500",
    ]


def env_for(tmp_path: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["QT_QPA_PLATFORM"] = "offscreen"
    env["SPECTROGUI_HOME"] = str(tmp_path / "home")
    env["PYTHONUNBUFFERED"] = "1"
    return env


def parse_committed(line: str) -> dict[str, int]:
    """``committed spectrometer=N scene=N ...`` -> ``{"spectrometer": N, ...}``."""
    assert line.startswith("committed "), line
    return {k: int(v) for k, v in (part.split("=") for part in line.split()[1:])}


def read_until_first_commit(
    proc: subprocess.Popen, timeout_s: float = 30.0, *, with_spectra: bool = False
) -> list[str]:
    """Lines of stdout up to and including the first ``committed`` line (``with_spectra``:
    the first that counts spectra, i.e. the recording has data in the file)."""
    lines = []
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        lines.append(line.rstrip("\n"))
        if line.startswith("committed ") and (
            not with_spectra or parse_committed(line)["spectrometer"] > 0
        ):
            return lines
    raise AssertionError(f"no commit reported; stdout so far: {lines}")


def snapshot(path: Path, *, read_only: bool):
    """(trials, counts per stream in the file, recorder progress) of the file."""
    s = Session.open(path, read_only=read_only)
    try:
        return s.trials(), s.counts(), s.recorder_progress()
    finally:
        s.close()


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_sigkill_at_20_random_moments_loses_nothing_committed(tmp_path):
    rng = random.Random(SEED)
    path = tmp_path / "crash.sgsession"
    env = env_for(tmp_path)
    earlier: list = []  # TrialInfo of the runs before, as they read after their kill
    for run in range(KILLS):
        delay = rng.uniform(0.05, 1.2)
        # Every other run is killed while spectra are flowing into the file (after a commit
        # that holds some, whatever the machine's load); the others at any moment after
        # the recorder's first commit, possibly before any data.
        with_data = run % 2 == 1
        log_path = tmp_path / f"run{run}.stderr"
        with open(log_path, "w") as err:
            proc = subprocess.Popen(
                record_cmd(path, 60),
                stdout=subprocess.PIPE,
                stderr=err,
                env=env,
                text=True,
                cwd=tmp_path,
            )
            try:
                lines = read_until_first_commit(proc, with_spectra=with_data)
                time.sleep(delay)
                proc.send_signal(signal.SIGKILL)
                lines += proc.stdout.read().splitlines()  # what it printed before dying
            finally:
                proc.kill()
                proc.wait(10)
                proc.stdout.close()
        assert proc.returncode == -signal.SIGKILL, log_path.read_text()
        reported = parse_committed([ln for ln in lines if ln.startswith("committed ")][-1])
        where = f"run {run}, killed {delay:.2f} s after its first commit (data: {with_data})"

        # The file opens read-only (as the review would, before any recovery) ...
        trials, counts, progress = snapshot(path, read_only=True)
        # ... and read-write, and both agree.
        trials_rw, counts_rw, progress_rw = snapshot(path, read_only=False)
        assert (counts_rw, progress_rw) == (counts, progress), where
        assert [(t.id, t.status, t.counts) for t in trials_rw] == [
            (t.id, t.status, t.counts) for t in trials
        ], where

        # Every committed sample is there: rows == what the recorder wrote as committed.
        for stream in STREAMS:
            assert counts.get(stream, 0) == progress.get(stream, 0), (
                where,
                stream,
                counts,
                progress,
            )
        # One more trial than before, the killed one interrupted, earlier ones untouched.
        assert len(trials) == run + 1, (where, [t.id for t in trials])
        killed = trials[-1]
        assert killed.status == "interrupted", where
        assert killed.label == "green apple/real"
        assert [(t.id, t.status, t.counts) for t in trials[:-1]] == [
            (t.id, t.status, t.counts) for t in earlier
        ], where
        # At least what stdout last reported, and nothing outside the trials.
        for stream in STREAMS:
            assert killed.counts.get(stream, 0) >= reported[stream], (
                where,
                stream,
                reported,
                killed.counts,
            )
            assert sum(t.counts.get(stream, 0) for t in trials) == counts.get(stream, 0)
        if with_data:  # the kill hit a recording with data in it
            assert reported["spectrometer"] > 0 and killed.counts["spectrometer"] > 0, where
        earlier = trials

    # After all that, a normal run still appends and completes.
    done = subprocess.run(
        record_cmd(path, 1), capture_output=True, text=True, env=env, timeout=60, cwd=tmp_path
    )
    assert done.returncode == 0, done.stderr
    trials, counts, progress = snapshot(path, read_only=True)
    assert len(trials) == KILLS + 1
    assert trials[-1].status == "completed" and trials[-1].counts["spectrometer"] > 0
    assert [t.status for t in trials[:-1]] == ["interrupted"] * KILLS
    assert {s: counts.get(s, 0) for s in STREAMS} == {s: progress.get(s, 0) for s in STREAMS}
