"""An uncaught exception shows a dialog that names the log file (started from the desktop
menu, the app has no terminal to print a traceback to).

:func:`install_error_dialog` chains onto ``sys.excepthook`` (a slot that raised: PySide
reports it there) and ``threading.excepthook`` (a worker thread that died); the hooks found
there (the log file's, :mod:`spectrogui.log_file`) still run first, so the traceback is in
the log before the dialog says where. A thread's error reaches the window through a queued
signal; while a dialog is open, further errors only count up in it.
"""

from __future__ import annotations

import sys
import threading
import traceback
from collections.abc import Callable
from pathlib import Path

from PySide6 import QtCore, QtGui, QtWidgets

__all__ = ["ErrorDialog", "install_error_dialog", "open_folder"]


def open_folder(path: Path) -> bool:
    """Open the folder ``path`` in the desktop's file manager; False when none opened."""
    return QtGui.QDesktopServices.openUrl(QtCore.QUrl.fromLocalFile(str(path)))


class ErrorDialog(QtWidgets.QMessageBox):
    """ "SpectroGUI hit an error it did not expect": the error in one line, the log file's
    path (selectable), *Open log folder* and *Close*. :meth:`add` counts later errors."""

    def __init__(self, summary: str, log_path: Path, parent: QtWidgets.QWidget | None) -> None:
        super().__init__(parent)
        self.setObjectName("errorDialog")
        self.setIcon(QtWidgets.QMessageBox.Icon.Critical)
        self.setWindowTitle("SpectroGUI: unexpected error")
        self.log_path = Path(log_path)
        self.count = 1
        self.summary = summary
        self.setText(f"SpectroGUI hit an error it did not expect:\n{summary}")
        self._inform()
        self.setTextInteractionFlags(QtCore.Qt.TextInteractionFlag.TextSelectableByMouse)
        self.open_button = self.addButton(
            "Open log folder", QtWidgets.QMessageBox.ButtonRole.ActionRole
        )
        self.open_button.clicked.disconnect()  # an action button would close the box
        self.open_button.clicked.connect(lambda: open_folder(self.log_path.parent))
        self.addButton(QtWidgets.QMessageBox.StandardButton.Close)
        self.setModal(False)

    def _inform(self) -> None:
        more = f"\n\n{self.count - 1} more error(s) since." if self.count > 1 else ""
        self.setInformativeText(
            "What was recorded is kept. The details are in the log file:\n"
            f"{self.log_path}\n"
            "Send it with a line on what you were doing." + more
        )

    def add(self) -> None:
        """One more error while this dialog is open."""
        self.count += 1
        self._inform()


class _Relay(QtCore.QObject):
    """Carries an error's summary from any thread to the GUI thread."""

    error = QtCore.Signal(str)


def install_error_dialog(window: QtWidgets.QWidget, log_path: Path) -> Callable[[], None]:
    """Show an :class:`ErrorDialog` over ``window`` for each uncaught exception (GUI thread
    or any other), naming ``log_path``; the dialog open now is ``window.error_dialog``.
    Returns the function that restores the previous hooks (call it when the window goes)."""
    relay = _Relay(window)
    previous_hook = sys.excepthook
    previous_thread_hook = threading.excepthook

    def show(summary: str) -> None:
        dialog = getattr(window, "error_dialog", None)
        if dialog is not None and dialog.isVisible():
            dialog.add()
            return
        dialog = ErrorDialog(summary, log_path, window)
        window.error_dialog = dialog
        dialog.show()

    relay.error.connect(show, QtCore.Qt.ConnectionType.QueuedConnection)

    def summary(exc_type, exc) -> str:
        return "".join(traceback.format_exception_only(exc_type, exc)).strip()

    def excepthook(exc_type, exc, tb) -> None:
        previous_hook(exc_type, exc, tb)
        if not issubclass(exc_type, KeyboardInterrupt):
            relay.error.emit(summary(exc_type, exc))

    def thread_excepthook(args: threading.ExceptHookArgs) -> None:
        previous_thread_hook(args)
        if args.exc_type is not SystemExit:
            name = args.thread.name if args.thread is not None else "?"
            relay.error.emit(f"{summary(args.exc_type, args.exc_value)} (in thread {name})")

    sys.excepthook = excepthook
    threading.excepthook = thread_excepthook

    def uninstall() -> None:
        if sys.excepthook is excepthook:
            sys.excepthook = previous_hook
        if threading.excepthook is thread_excepthook:
            threading.excepthook = previous_thread_hook

    return uninstall
