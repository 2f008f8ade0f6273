"""SIGTERM treated like Ctrl+C by the long-running headless commands (record, collect)."""

from __future__ import annotations

import signal
import threading

__all__ = ["Terminated", "install_sigterm", "restore_sigterm"]


class Terminated(KeyboardInterrupt):
    """SIGTERM arrived: stop like Ctrl+C (also where ``cli.main`` catches Ctrl+C)."""


def install_sigterm():
    """Make SIGTERM raise :class:`Terminated` in the main thread; returns the previous
    handler for :func:`restore_sigterm` (None off the main thread, where Python cannot)."""
    if threading.current_thread() is not threading.main_thread():
        return None

    def handler(signum, frame):
        raise Terminated()

    try:
        return signal.signal(signal.SIGTERM, handler)
    except (ValueError, OSError):  # pragma: no cover
        return None


def restore_sigterm(previous) -> None:
    """Put back the handler :func:`install_sigterm` replaced."""
    if previous is not None:
        try:
            signal.signal(signal.SIGTERM, previous)
        except (ValueError, OSError):  # pragma: no cover
            pass
