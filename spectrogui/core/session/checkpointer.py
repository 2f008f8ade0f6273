"""Fold a session's write-ahead log into its main file on a thread of its own.

A checkpoint copies committed pages from ``-wal`` into the main file and syncs both: on a
busy disk that can take longer than a commit interval, so it must not run on the recorder's
writer thread. :class:`Checkpointer` holds a second connection to the file and checkpoints
(``PASSIVE``: never waits for readers or the writer) whenever :meth:`request` is called; its
owner (:class:`~.store.Session`) stops it in :meth:`close`.
"""

from __future__ import annotations

import logging
import sqlite3
import threading
import time
from pathlib import Path

__all__ = ["Checkpointer"]

log = logging.getLogger(__name__)


class Checkpointer:
    """Checkpoints ``path`` on request, on its own thread. ``last_s``: duration of the last
    checkpoint; ``total_s`` and ``count`` over its life; ``complete``: whether the last one
    copied every committed page."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.last_s = 0.0
        self.total_s = 0.0
        self.count = 0
        self.complete = False
        self._wake = threading.Event()
        self._stop = False
        self._conn = sqlite3.connect(self.path, check_same_thread=False, timeout=0)
        self._conn.execute("PRAGMA busy_timeout=0")
        self._thread = threading.Thread(target=self._run, name="session-checkpoint", daemon=False)
        self._thread.start()

    def request(self) -> None:
        """Checkpoint soon (returns at once; requests while one runs are merged)."""
        self._wake.set()

    def _run(self) -> None:
        while True:
            self._wake.wait()
            self._wake.clear()
            if self._stop:
                break
            t0 = time.perf_counter()
            try:
                busy, pages, done = self._conn.execute("PRAGMA wal_checkpoint(PASSIVE)").fetchone()
                self.complete = not busy and pages == done
            except sqlite3.Error as err:  # disk full, file gone: the next request tries again
                log.debug("checkpoint of %s failed: %s", self.path, err)
                self.complete = False
            self.last_s = time.perf_counter() - t0
            self.total_s += self.last_s
            self.count += 1
        self._conn.close()

    def close(self) -> None:
        """Stop the thread (after a running checkpoint) and close its connection."""
        self._stop = True
        self._wake.set()
        self._thread.join()
