"""The checkpointing child (spectrogui.wal_guard): checkpoints on request, and when the
process that started it is killed, folds every committed page into the main file and ends,
so the main file alone then holds everything committed."""

from __future__ import annotations

import shutil
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from spectrogui.core.session.checkpointer import Checkpointer

from ..waiting import wait_for

WRITER = textwrap.dedent(
    """
    import os, signal, sqlite3, sys
    from spectrogui.core.session.checkpointer import Checkpointer

    path = sys.argv[1]
    conn = sqlite3.connect(path)
    conn.execute("PRAGMA journal_mode=WAL")
    conn.execute("PRAGMA wal_autocheckpoint=0")  # only our checkpointer folds
    conn.execute("CREATE TABLE t(x)")
    conn.commit()
    cp = Checkpointer(path)
    while not cp.in_child:
        pass
    print(cp.child_pid, flush=True)
    for i in range(500):
        conn.execute("INSERT INTO t VALUES (?)", (i,))
        conn.commit()
    conn.execute("BEGIN")
    conn.execute("INSERT INTO t VALUES (-1)")  # never committed
    os.kill(os.getpid(), signal.SIGKILL)
    """
)


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split()[2] != "Z"
    except OSError:
        return False


def test_checkpoints_run_in_a_child_process_on_request(tmp_path):
    path = tmp_path / "c.db"
    conn = sqlite3.connect(path)
    conn.execute("PRAGMA journal_mode=WAL")
    conn.execute("PRAGMA wal_autocheckpoint=0")
    conn.execute("CREATE TABLE t(x)")
    conn.executemany("INSERT INTO t VALUES (?)", [(i,) for i in range(100)])
    conn.commit()
    cp = Checkpointer(path)
    try:
        assert wait_for(lambda: cp.in_child, timeout=20)
        cp.request()
        assert wait_for(lambda: cp.count == 1, timeout=20)
        assert cp.complete
    finally:
        cp.close()
        conn.close()
    assert cp.child_pid is None  # ended with close


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="watches the child in /proc")
def test_when_its_parent_is_killed_the_child_folds_the_wal_into_the_main_file(tmp_path):
    path = tmp_path / "k.db"
    proc = subprocess.run(
        [sys.executable, "-c", WRITER, str(path)], capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    child = int(proc.stdout.split()[0])
    deadline = time.monotonic() + 30
    while _alive(child) and time.monotonic() < deadline:
        time.sleep(0.01)
    assert not _alive(child), "the checkpointing child did not end after its parent died"
    alone = tmp_path / "alone" / "k.db"
    alone.parent.mkdir()
    shutil.copy(path, alone)  # the main file only
    conn = sqlite3.connect(f"file:{alone}?mode=ro", uri=True)
    try:
        assert conn.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        rows = [r[0] for r in conn.execute("SELECT x FROM t ORDER BY rowid")]
    finally:
        conn.close()
    assert rows == list(range(500))  # every committed row, not the uncommitted one


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="watches the child in /proc")
def test_a_program_that_never_closes_its_session_still_exits_and_its_wal_is_folded(tmp_path):
    path = tmp_path / "open.db"
    never_closed = WRITER.replace("os.kill(os.getpid(), signal.SIGKILL)", "conn.rollback()")
    proc = subprocess.run(
        [sys.executable, "-c", never_closed, str(path)], capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 0, proc.stderr  # the checkpoint thread does not hold it up
    child = int(proc.stdout.split()[0])
    deadline = time.monotonic() + 30
    while _alive(child) and time.monotonic() < deadline:
        time.sleep(0.01)
    assert not _alive(child)
    conn = sqlite3.connect(f"file:{path}?mode=ro&immutable=1", uri=True)  # main file only
    try:
        assert conn.execute("SELECT count(*) FROM t").fetchone()[0] == 500
    finally:
        conn.close()
