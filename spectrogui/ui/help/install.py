"""Put *User guide*, *Open log file*, *Open log folder* and *About SpectroGUI* into the
main window's Help menu, and the dialog for uncaught errors that names the log file."""

from __future__ import annotations

from pathlib import Path

from PySide6 import QtCore, QtGui, QtWidgets

import spectrogui
from spectrogui.log_file import LOG_NAME
from spectrogui.ui.help.about_dialog import AboutDialog
from spectrogui.ui.help.error_dialog import install_error_dialog, open_folder
from spectrogui.ui.pane_host import PaneHost

__all__ = ["install_help", "user_guide_path"]

#: Where the guide is in a source checkout (``make screenshot`` refreshes its pictures).
GUIDE = Path("docs") / "user-guide.md"


def user_guide_path() -> Path:
    """The user guide next to the package (a checkout or an editable install)."""
    return Path(spectrogui.__file__).resolve().parents[1] / GUIDE


def _open_user_guide(window) -> None:
    path = user_guide_path()
    if path.is_file() and QtGui.QDesktopServices.openUrl(QtCore.QUrl.fromLocalFile(str(path))):
        return
    QtWidgets.QMessageBox.information(
        window,
        "User guide",
        f"The user guide is {GUIDE} in SpectroGUI's source folder"
        + (f":\n{path}" if path.is_file() else " (not installed with this copy)."),
    )


def install_help(window: PaneHost, ctx) -> QtGui.QAction:
    """Add the user guide, the log file and folder and *About SpectroGUI* (versions, rig,
    *Copy*) to ``window``'s Help menu for the app context ``ctx``, and show a dialog naming
    the log file for every uncaught exception until the window shuts down; returns the
    About action."""
    menu = window.menu("Help")
    log_path = ctx.home / LOG_NAME
    guide = menu.addAction("User guide")
    guide.triggered.connect(lambda: _open_user_guide(window))
    menu.addSeparator()
    log_action = menu.addAction("Open log file")
    log_action.triggered.connect(
        lambda: QtGui.QDesktopServices.openUrl(QtCore.QUrl.fromLocalFile(str(log_path)))
    )
    folder_action = menu.addAction("Open log folder")
    folder_action.triggered.connect(lambda: open_folder(log_path.parent))
    about = menu.addAction("About SpectroGUI")
    about.setMenuRole(QtGui.QAction.MenuRole.AboutRole)

    def show_about() -> None:
        dialog = AboutDialog(ctx.rig, log_path, parent=window)
        dialog.setAttribute(QtCore.Qt.WidgetAttribute.WA_DeleteOnClose)
        window.about_dialog = dialog  # tests and the next click find the open one
        dialog.show()

    about.triggered.connect(show_about)
    window.add_shutdown_hook(install_error_dialog(window, log_path))
    return about
