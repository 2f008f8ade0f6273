"""The app's log file: ``spectrogui.log`` in the app's home, rotated, uncaught errors included.

Started from the desktop menu the app has no terminal, so what it logs (and any exception
nobody caught, in the main thread or another) goes to this file: the first thing to attach
to a bug report. Qt-free and independent of the CLI's own error handling.
"""

from __future__ import annotations

import logging
import logging.handlers
import sys
import threading
from collections.abc import Callable
from pathlib import Path

__all__ = ["LOG_NAME", "install_log_file"]

LOG_NAME = "spectrogui.log"
MAX_BYTES = 1_000_000  # per file; with BACKUPS old files the logs stay below 4 MB
BACKUPS = 3
_FORMAT = "%(asctime)s %(levelname)s %(threadName)s %(name)s: %(message)s"

log = logging.getLogger("spectrogui")


def install_log_file(home: str | Path, *, level: int = logging.INFO) -> Callable[[], None]:
    """Log to ``home/spectrogui.log`` (rotated at 1 MB, 3 old files kept) and route uncaught
    exceptions of every thread into it, then to the previous hooks.

    Returns a function that undoes all of it (handler removed and closed, hooks restored).
    A home that cannot be written is reported on stderr and nothing is installed.
    """
    path = Path(home) / LOG_NAME
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        handler = logging.handlers.RotatingFileHandler(
            path, maxBytes=MAX_BYTES, backupCount=BACKUPS, encoding="utf-8"
        )
    except OSError as err:
        print(f"spectrogui: no log file ({path}: {err.strerror or err})", file=sys.stderr)
        return lambda: None
    handler.setFormatter(logging.Formatter(_FORMAT))
    handler.setLevel(level)
    root = logging.getLogger()
    root.addHandler(handler)
    if root.level > level or root.level == logging.NOTSET:
        root.setLevel(level)

    previous_hook = sys.excepthook
    previous_thread_hook = threading.excepthook

    def excepthook(exc_type, exc, tb) -> None:
        if not issubclass(exc_type, KeyboardInterrupt):
            log.critical("uncaught exception", exc_info=(exc_type, exc, tb))
            handler.flush()
        previous_hook(exc_type, exc, tb)

    def thread_excepthook(args: threading.ExceptHookArgs) -> None:
        if args.exc_type is not SystemExit:
            name = args.thread.name if args.thread is not None else "?"
            log.critical(
                "uncaught exception in thread %s",
                name,
                exc_info=(args.exc_type, args.exc_value, args.exc_traceback),
            )
            handler.flush()
        previous_thread_hook(args)

    sys.excepthook = excepthook
    threading.excepthook = thread_excepthook

    def uninstall() -> None:
        if sys.excepthook is excepthook:
            sys.excepthook = previous_hook
        if threading.excepthook is thread_excepthook:
            threading.excepthook = previous_thread_hook
        root.removeHandler(handler)
        handler.close()

    return uninstall
