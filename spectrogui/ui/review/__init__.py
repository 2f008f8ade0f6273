"""Offline review of session files: trial list, one timeline per trial, relabelling,
exclusions, notes and class overviews. The logic lives in :mod:`spectrogui.core.review`."""

from __future__ import annotations

from pathlib import Path

from PySide6 import QtCore, QtWidgets

from spectrogui.core.session import SESSION_SUFFIX
from spectrogui.ui.review.window import ReviewWindow

__all__ = ["ReviewWindow", "open_review", "open_session_dialog"]

SETTINGS_FILE = "review_window.ini"
_LAST_DIR_KEY = "review/last_dir"
#: Review windows are windows of their own (the app runs until the last one closes, even
#: after the live window); this keeps them alive until they close.
_OPEN: set[ReviewWindow] = set()


def open_review(path: str | Path, *, home: str | Path | None = None, **kwargs) -> ReviewWindow:
    """Show a review window for the session at ``path``; its layout is kept in ``home``.

    A bad file is reported in the window (a message box naming the file and the problem).
    The window deletes itself when closed.
    """
    settings = Path(home) / SETTINGS_FILE if home is not None else None
    window = ReviewWindow(path, settings_path=settings, **kwargs)
    window.setAttribute(QtCore.Qt.WidgetAttribute.WA_DeleteOnClose)
    _OPEN.add(window)
    window.destroyed.connect(lambda *_: _OPEN.discard(window))
    window.show()
    return window


def open_session_dialog(
    parent: QtWidgets.QWidget | None = None, home: str | Path | None = None, **kwargs
) -> ReviewWindow | None:
    """Ask for a ``.sgsession`` file and open it in a review window (None if cancelled).

    ``parent`` only places the file dialog; the review window is a window of its own.
    ``kwargs`` go to :class:`ReviewWindow` (e.g. ``taxonomy``).
    """
    settings = (
        QtCore.QSettings(str(Path(home) / SETTINGS_FILE), QtCore.QSettings.Format.IniFormat)
        if home
        else None
    )
    start = str(settings.value(_LAST_DIR_KEY, "")) if settings is not None else ""
    path, _filter = QtWidgets.QFileDialog.getOpenFileName(
        parent, "Open session", start, f"SpectroGUI sessions (*{SESSION_SUFFIX});;All files (*)"
    )
    if not path:
        return None
    if settings is not None:
        settings.setValue(_LAST_DIR_KEY, str(Path(path).parent))
        settings.sync()
    return open_review(path, home=home, **kwargs)
