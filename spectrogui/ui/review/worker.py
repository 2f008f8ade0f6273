"""The review window's one background thread: it owns the session connection and runs every
query and annotation, so the GUI never waits on the file (or on another process's write
lock). Results come back to the GUI thread through a queued signal."""

from __future__ import annotations

import logging
import os
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

from PySide6 import QtCore

from spectrogui.core.session import Session, SessionError

log = logging.getLogger(__name__)

__all__ = ["SessionWorker"]


class SessionWorker(QtCore.QObject):
    """Runs ``job(session)`` callables one after another on a thread named
    ``review-session``; :meth:`close` closes the session there and joins the thread.

    ``failed`` carries a message for the status line when a job without its own error
    handler raises.
    """

    failed = QtCore.Signal(str)
    _done = QtCore.Signal(object, object, object)  # (on_result, on_error), result, error

    def __init__(self, parent: QtCore.QObject | None = None) -> None:
        super().__init__(parent)
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="review-session")
        self._closed = False
        self._pending = 0
        self.session: Session | None = None  # touched only on the worker thread
        # Emitted from the worker thread, received here on the GUI thread: queued.
        self._done.connect(self._deliver, QtCore.Qt.ConnectionType.QueuedConnection)

    @property
    def busy(self) -> bool:
        """True while jobs are queued or running."""
        return self._pending > 0

    def open(
        self,
        path: str | Path,
        on_result: Callable[[Session], None],
        on_error: Callable[[Exception], None],
        *,
        read_only: bool | None = None,
    ) -> None:
        """Open ``path`` on the worker thread. ``read_only`` None: writable when the file
        and its folder allow it, else read-only. ``on_result`` gets the session (read only
        its plain attributes there)."""

        def job(_session):
            ro = read_only
            if ro is None:
                from spectrogui.core.session.file_access import network_filesystem

                # A network share is reviewed read-only: SQLite's WAL is unsafe to write there.
                ro = not (
                    os.access(path, os.W_OK) and os.access(Path(path).parent, os.W_OK)
                ) or bool(network_filesystem(path))
            self.session = Session.open(path, read_only=ro)
            return self.session

        self.submit(job, on_result, on_error)

    def submit(
        self,
        job: Callable[[Session | None], Any],
        on_result: Callable[[Any], None] | None = None,
        on_error: Callable[[Exception], None] | None = None,
        what: str = "",
    ) -> None:
        """Queue ``job``; ``on_result(result)`` or ``on_error(exc)`` run on the GUI thread.

        Without ``on_error`` a failure is logged and reported through :attr:`failed`
        prefixed with ``what``.
        """
        if self._closed:
            return
        self._pending += 1

        def run():
            if self._closed:  # closing: skip what is still queued
                return
            try:
                result, error = job(self.session), None
            except SessionError as err:
                result, error = None, err
            except Exception as err:  # report, never kill the worker
                log.exception("review job %s failed", what or getattr(job, "__name__", job))
                result, error = None, err
            try:
                self._done.emit((on_result, on_error, what), result, error)
            except RuntimeError:  # the window went away meanwhile
                pass

        self._pool.submit(run)

    @QtCore.Slot(object, object, object)
    def _deliver(self, callbacks, result, error) -> None:
        self._pending -= 1
        if self._closed:
            return
        on_result, on_error, what = callbacks
        if error is not None:
            if on_error is not None:
                on_error(error)
            else:
                self.failed.emit(f"{what + ': ' if what else ''}{error}")
        elif on_result is not None:
            on_result(result)

    def close(self) -> None:
        """Skip queued jobs, close the session on its thread, and join the thread (waits
        only for the job running now)."""
        if self._closed:
            return
        self._closed = True

        def shut():
            if self.session is not None:
                try:
                    self.session.close()
                except Exception:  # closing must not fail the window's close
                    log.exception("closing the session failed")
                self.session = None

        self._pool.submit(shut)
        self._pool.shutdown(wait=True, cancel_futures=False)
