"""Put *About SpectroGUI* and *Open log file* into the main window's Help menu."""

from __future__ import annotations

from PySide6 import QtCore, QtGui

from spectrogui.log_file import LOG_NAME
from spectrogui.ui.help.about_dialog import AboutDialog
from spectrogui.ui.pane_host import PaneHost

__all__ = ["install_help"]


def install_help(window: PaneHost, ctx) -> QtGui.QAction:
    """Add *About SpectroGUI* (versions, rig, *Copy*) and *Open log file* to ``window``'s
    Help menu for the app context ``ctx``; returns the About action."""
    menu = window.menu("Help")
    log_path = ctx.home / LOG_NAME
    menu.addSeparator()
    log_action = menu.addAction("Open log file")
    log_action.triggered.connect(
        lambda: QtGui.QDesktopServices.openUrl(QtCore.QUrl.fromLocalFile(str(log_path)))
    )
    about = menu.addAction("About SpectroGUI")
    about.setMenuRole(QtGui.QAction.MenuRole.AboutRole)

    def show_about() -> None:
        dialog = AboutDialog(ctx.rig, log_path, parent=window)
        dialog.setAttribute(QtCore.Qt.WidgetAttribute.WA_DeleteOnClose)
        window.about_dialog = dialog  # tests and the next click find the open one
        dialog.show()

    about.triggered.connect(show_about)
    return about
