"""After a SIGKILL of ``spectrogui record`` the ``.sgsession`` alone is the whole session.

The recorder is killed at a few random moments while spectra flow. Ages are measured in the
file's own timestamps (the recorder stamps samples on the machine's monotonic clock) against
the kill time this test notes just before sending SIGKILL:

* with the ``-wal`` kept, the newest committed spectrum is at most 250 ms older than the
  kill (issue 11: commits are due from the samples' arrival, not from the last commit);
* a copy of only the ``.sgsession`` (taken once the recorder's checkpointing child, which
  outlives the kill, has folded the WAL in and exited) passes SQLite's integrity check,
  opens as a session and holds exactly what the file with its ``-wal`` holds: the same
  rows per stream and the same newest spectrum, so nothing is more than 2 s behind.
"""

from __future__ import annotations

import os
import random
import shutil
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from spectrogui.core.session import Session
from tests.test_crash_safety import env_for, read_until_first_commit

KILLS = 4
SEED = 1111
COMMIT_BOUND_MS = 250.0
FILE_ALONE_BOUND_MS = 2000.0

pytestmark = pytest.mark.skipif(
    not Path("/proc/self/cmdline").exists(), reason="finds the checkpointing child in /proc"
)


def guard_running(path: Path) -> bool:
    """Whether a checkpointing child (``spectrogui.wal_guard``) of ``path`` still runs."""
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            argv = (proc / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if b"spectrogui.wal_guard" in argv and str(path).encode() in argv:
            return True
    return False


def newest_and_counts(path: Path) -> tuple[int, dict[str, int], str]:
    """(newest spectrum t_ns, rows per stream, integrity_check result) of ``path`` as it is."""
    conn = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
    try:
        ok = conn.execute("PRAGMA integrity_check").fetchone()[0]
        newest = conn.execute("SELECT max(t_ns) FROM spectra").fetchone()[0]
    finally:
        conn.close()
    s = Session.open(path, read_only=True)
    try:
        counts = s.counts()
    finally:
        s.close()
    return int(newest), counts, ok


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_after_a_sigkill_the_session_file_alone_holds_everything_committed_within_250_ms(
    tmp_path,
):
    rng = random.Random(SEED)
    env = env_for(tmp_path)
    for run in range(KILLS):
        path = tmp_path / f"k{run}.sgsession"
        cmd = [sys.executable, "-m", "spectrogui", "record", "--sim", "--seconds", "60"]
        proc = subprocess.Popen(
            [*cmd, "--out", str(path)],
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            env=env,
            text=True,
            cwd=tmp_path,
        )
        try:
            read_until_first_commit(proc, with_spectra=True)
            # long enough for the periodic checkpoints (every 1 s) to have run
            time.sleep(rng.uniform(1.2, 2.5))
            kill_ns = time.monotonic_ns()
            proc.send_signal(signal.SIGKILL)
        finally:
            proc.kill()
            proc.wait(10)
            proc.stdout.close()
        deadline = time.monotonic() + 60
        while guard_running(path) and time.monotonic() < deadline:
            time.sleep(0.01)
        assert not guard_running(path), "the checkpointing child did not end after the kill"
        where = f"run {run}"

        with_wal = tmp_path / f"with-wal{run}" / path.name
        alone = tmp_path / f"alone{run}" / path.name
        for copy in (with_wal, alone):
            copy.parent.mkdir()
            shutil.copy(path, copy)
        if os.path.exists(f"{path}-wal"):
            shutil.copy(f"{path}-wal", f"{with_wal}-wal")

        newest, counts, ok = newest_and_counts(with_wal)
        assert ok == "ok", where
        age_ms = (kill_ns - newest) / 1e6
        assert 0 <= age_ms <= COMMIT_BOUND_MS, (where, age_ms)

        newest_alone, counts_alone, ok_alone = newest_and_counts(alone)
        assert ok_alone == "ok", where
        assert counts_alone == counts, where
        assert (newest - newest_alone) / 1e6 <= FILE_ALONE_BOUND_MS, where
        assert newest_alone == newest, where
