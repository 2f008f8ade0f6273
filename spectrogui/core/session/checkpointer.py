"""Fold a session's write-ahead log into its main file, in a process that survives a crash.

A checkpoint copies committed pages from ``-wal`` into the main file and syncs both: on a
busy disk that can take longer than a commit interval, so it must not run on the recorder's
writer thread; and while it runs the main file alone is torn (old and new pages mixed), so
it must not run in a process that may die half-way. :class:`Checkpointer` therefore starts
``python -m spectrogui.wal_guard FILE`` (:mod:`spectrogui.wal_guard`) from a thread of its
own and asks it for a ``PASSIVE`` checkpoint (never waits for readers or the writer)
whenever :meth:`request` is called. If the recording process is killed, the child finishes
the checkpoint it is running, folds the whole WAL into the main file and exits: after a
crash the ``.sgsession`` alone holds everything committed. Its owner
(:class:`~.store.Session`) stops it in :meth:`close`.

Where the child cannot start (no interpreter to run), the thread checkpoints on a
connection of its own, as before: the main file alone then stays within the checkpoint
interval, but a kill during a checkpoint can leave it torn until the ``-wal`` is folded
(``spectrogui check`` or opening it for writing).
"""

from __future__ import annotations

import logging
import sqlite3
import subprocess
import threading
import time
from pathlib import Path

from spectrogui.python_child import module_command

__all__ = ["Checkpointer", "GUARD_MODULE"]

log = logging.getLogger(__name__)

#: The module run as the checkpointing child.
GUARD_MODULE = "spectrogui.wal_guard"


class Checkpointer:
    """Checkpoints ``path`` on request, on its own thread through a child process.
    ``last_s``: duration of the last checkpoint; ``total_s`` and ``count`` over its life;
    ``complete``: whether the last one copied every committed page; ``in_child``: whether
    checkpoints run in the crash-surviving child (False: on the thread's own connection)."""

    def __init__(self, path: str | Path, *, use_child: bool = True) -> None:
        self.path = Path(path)
        self.last_s = 0.0
        self.total_s = 0.0
        self.count = 0
        self.complete = False
        self.in_child = False
        self._use_child = use_child
        self._wake = threading.Event()
        self._stop = False
        self._child: subprocess.Popen | None = None
        self._conn: sqlite3.Connection | None = None
        # daemon: a session never closed must not keep the app from exiting; its child then
        # sees the end of input and folds the WAL in.
        self._thread = threading.Thread(target=self._run, name="session-checkpoint", daemon=True)
        self._thread.start()

    def request(self) -> None:
        """Checkpoint soon (returns at once; requests while one runs are merged)."""
        self._wake.set()

    @property
    def child_pid(self) -> int | None:
        """Process id of the checkpointing child, once it runs."""
        child = self._child
        return None if child is None else child.pid

    def _start_child(self) -> bool:
        try:
            child = subprocess.Popen(
                module_command(GUARD_MODULE, str(self.path)),
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=subprocess.DEVNULL,
                text=True,
                bufsize=1,
            )
        except OSError as err:
            log.info("checkpoints of %s run in-process: %s", self.path, err)
            return False
        assert child.stdout is not None
        if child.stdout.readline().strip() != "ready":
            child.kill()
            child.wait()
            return False
        self._child = child
        self.in_child = True
        return True

    def _checkpoint_in_child(self) -> tuple[float, bool] | None:
        child = self._child
        assert child is not None and child.stdin is not None and child.stdout is not None
        try:
            child.stdin.write("c\n")
            child.stdin.flush()
            took, complete = child.stdout.readline().split()
            return float(took), complete == "1"
        except (OSError, ValueError):  # the child died: carry on in-process
            log.info("the checkpointing child of %s ended; checkpoints run in-process", self.path)
            self._child = None
            self.in_child = False
            return None

    def _checkpoint_here(self) -> tuple[float, bool]:
        t0 = time.perf_counter()
        try:
            if self._conn is None:
                self._conn = sqlite3.connect(self.path, check_same_thread=False, timeout=0)
                self._conn.execute("PRAGMA busy_timeout=0")
            busy, pages, done = self._conn.execute("PRAGMA wal_checkpoint(PASSIVE)").fetchone()
            complete = not busy and pages == done
        except sqlite3.Error as err:  # disk full, file gone: the next request tries again
            log.debug("checkpoint of %s failed: %s", self.path, err)
            complete = False
        return time.perf_counter() - t0, complete

    def _run(self) -> None:
        if self._use_child:
            self._start_child()
        try:
            while True:
                self._wake.wait()
                self._wake.clear()
                if self._stop:
                    break
                res = self._checkpoint_in_child() if self._child is not None else None
                if res is None:
                    res = self._checkpoint_here()
                self.last_s, self.complete = res
                self.total_s += self.last_s
                self.count += 1
        finally:
            self._end_child()
            if self._conn is not None:
                self._conn.close()

    def _end_child(self) -> None:
        child, self._child = self._child, None
        if child is None:
            return
        try:
            assert child.stdin is not None
            child.stdin.write("q\n")
            child.stdin.close()
        except OSError:
            pass
        try:
            child.wait(30)
        except subprocess.TimeoutExpired:  # a checkpoint stuck on a dead disk
            child.kill()
            child.wait()
        if child.stdout is not None:
            child.stdout.close()

    def close(self) -> None:
        """Stop the thread and the child (after a running checkpoint)."""
        self._stop = True
        self._wake.set()
        self._thread.join()
