"""``python -m spectrogui.wal_guard FILE``: the process that checkpoints a session's WAL.

A checkpoint copies committed pages from ``FILE-wal`` into ``FILE`` in page order. While it
runs, the main file alone is a mix of old and new pages: a copy of just ``FILE`` taken
then (or after the checkpointing process died half-way) is torn and does not open. So the
recording process never checkpoints itself: :class:`~spectrogui.core.session.checkpointer.
Checkpointer` starts this child, which outlives a crash of its parent. Whatever kills the
recorder (SIGKILL, the OOM killer, a segfault in a driver), a checkpoint that was running
finishes, and the child then folds the whole WAL into the main file (``TRUNCATE``) and
exits: the ``.sgsession`` alone is again the complete session, as committed.

Protocol on stdin/stdout, one line each: ``c`` asks for a ``PASSIVE`` checkpoint (never
waits for the writer or readers); the reply is ``SECONDS COMPLETE`` (its duration, 1 if
every committed page is now in the main file). ``q`` ends the child without folding (the
parent closes the session cleanly and folds itself). End of input without ``q`` means the
parent is gone: fold, then exit. SIGINT, SIGHUP and SIGTERM are ignored (a Ctrl-C in the
terminal reaches the whole process group; the child ends with its parent anyway).

Only the standard library: it starts in a few tens of milliseconds.
"""

from __future__ import annotations

import signal
import sqlite3
import sys
import time

__all__ = ["main"]

#: How long the final fold waits for another writer (a new recording) before giving up (ms).
FOLD_BUSY_MS = 3000


def _checkpoint(conn: sqlite3.Connection, mode: str) -> tuple[float, bool]:
    t0 = time.perf_counter()
    try:
        busy, pages, done = conn.execute(f"PRAGMA wal_checkpoint({mode})").fetchone()
        complete = not busy and pages == done
    except sqlite3.Error:  # disk full, file gone: the next request tries again
        complete = False
    return time.perf_counter() - t0, complete


def main(argv: list[str] | None = None) -> int:
    """Serve checkpoint requests for ``argv[0]`` until ``q`` or the parent's end."""
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print("usage: python -m spectrogui.wal_guard FILE", file=sys.stderr)
        return 2
    for sig in ("SIGINT", "SIGHUP", "SIGTERM"):
        if hasattr(signal, sig):
            signal.signal(getattr(signal, sig), signal.SIG_IGN)
    try:
        conn = sqlite3.connect(args[0], timeout=0, isolation_level=None)
        conn.execute("PRAGMA busy_timeout=0")
    except sqlite3.Error as err:
        print(f"error {' '.join(str(err).split())}", flush=True)
        return 1
    print("ready", flush=True)
    try:
        for line in sys.stdin:
            word = line.strip()
            if word == "q":
                return 0
            if word == "c":
                took, complete = _checkpoint(conn, "PASSIVE")
                try:
                    print(f"{took:.6f} {int(complete)}", flush=True)
                except OSError:  # the parent died while we worked
                    break
        # End of input without "q": the parent is gone. Fold everything it committed.
        conn.execute(f"PRAGMA busy_timeout={FOLD_BUSY_MS}")
        _checkpoint(conn, "TRUNCATE")
        return 0
    finally:
        conn.close()


if __name__ == "__main__":
    sys.exit(main())
