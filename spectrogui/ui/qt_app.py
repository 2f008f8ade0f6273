"""Start Qt, show the main window, run until the operator quits."""

from __future__ import annotations

import logging
import signal
import sys

from PySide6 import QtCore, QtGui, QtWidgets

from spectrogui.app import AppContext
from spectrogui.resources import resource_path
from spectrogui.ui.main_window import MainWindow

__all__ = ["run_gui"]

log = logging.getLogger(__name__)


def run_gui(ctx: AppContext) -> int:
    """Show SpectroGUI for ``ctx`` and block until the window closes; returns the exit code."""
    app = QtWidgets.QApplication.instance() or QtWidgets.QApplication(sys.argv[:1])
    app.setApplicationName("SpectroGUI")
    app.setOrganizationName("SpectroGUI")
    app.setDesktopFileName("spectrogui")  # the menu entry of `spectrogui install-desktop`
    app.setWindowIcon(QtGui.QIcon(str(resource_path("spectrogui.svg"))))
    window = MainWindow(ctx)
    window.show()
    window.start()
    log.info("SpectroGUI running on the %s; settings in %s", ctx.rig.name, ctx.home)
    # Ctrl+C in the terminal closes the window cleanly (Python handles signals only when the
    # interpreter runs, hence the idle timer).
    signal.signal(signal.SIGINT, lambda *_: window.close())
    tick = QtCore.QTimer()
    tick.start(250)
    tick.timeout.connect(lambda: None)
    try:
        code = app.exec()
    finally:
        window.shutdown()
    log.info("SpectroGUI stopped cleanly")
    return code
