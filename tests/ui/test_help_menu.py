"""An uncaught error, in a slot or a thread, shows a dialog naming the log file, and the log
file has its traceback; Help > Open log folder opens the app's home, Help > User guide the
guide."""

from __future__ import annotations

import re
import threading
from pathlib import Path

import pytest
from PySide6 import QtCore, QtGui, QtWidgets

from spectrogui.log_file import LOG_NAME, install_log_file

from .test_about_dialog import open_menu_item

LEFT = QtCore.Qt.MouseButton.LeftButton


@pytest.fixture
def logged_window(open_window, app_home):
    """The main window of a home whose log file is installed (as the CLI does first)."""
    uninstall = install_log_file(app_home)
    yield open_window()
    uninstall()


def error_dialog(win):
    dialog = getattr(win, "error_dialog", None)
    return dialog if dialog is not None and dialog.isVisible() else None


@pytest.mark.qt_no_exception_capture
def test_an_error_in_a_button_slot_shows_a_dialog_naming_the_log_with_the_traceback(
    qtbot, logged_window, app_home
):
    win = logged_window

    def broken_slot():
        raise ZeroDivisionError("white reference is all zeros")

    button = QtWidgets.QPushButton("Broken", win)
    button.clicked.connect(broken_slot)
    button.show()
    qtbot.mouseClick(button, LEFT)
    qtbot.waitUntil(lambda: error_dialog(win) is not None, timeout=3000)
    dialog = error_dialog(win)
    log_path = app_home / LOG_NAME
    assert "ZeroDivisionError: white reference is all zeros" in dialog.text()
    assert str(log_path) in dialog.informativeText()
    log = log_path.read_text()
    assert "Traceback" in log and "in broken_slot" in log
    assert "ZeroDivisionError: white reference is all zeros" in log
    # A second error while the dialog is open counts up in it instead of stacking dialogs.
    qtbot.mouseClick(button, LEFT)
    qtbot.waitUntil(lambda: "1 more error" in dialog.informativeText(), timeout=3000)
    assert error_dialog(win) is dialog
    close = dialog.button(QtWidgets.QMessageBox.StandardButton.Close)
    qtbot.mouseClick(close, LEFT)
    qtbot.waitUntil(lambda: error_dialog(win) is None, timeout=3000)


@pytest.mark.qt_no_exception_capture
@pytest.mark.filterwarnings("ignore::pytest.PytestUnhandledThreadExceptionWarning")
def test_an_error_in_a_worker_thread_shows_the_dialog_and_its_open_button_opens_the_folder(
    qtbot, logged_window, app_home, monkeypatch
):
    win = logged_window
    opened = []
    monkeypatch.setattr(QtGui.QDesktopServices, "openUrl", lambda url: opened.append(url) or True)

    def reader():
        raise OSError("spectrometer unplugged")

    worker = threading.Thread(target=reader, name="spectrometer reader")
    worker.start()
    worker.join()
    qtbot.waitUntil(lambda: error_dialog(win) is not None, timeout=3000)
    dialog = error_dialog(win)
    assert "OSError: spectrometer unplugged" in dialog.text()
    assert "spectrometer reader" in dialog.text()
    assert str(app_home / LOG_NAME) in dialog.informativeText()
    log = (app_home / LOG_NAME).read_text()
    assert "uncaught exception in thread spectrometer reader" in log and "Traceback" in log
    qtbot.mouseClick(dialog.open_button, LEFT)
    assert [u.toLocalFile() for u in opened] == [str(app_home)]
    assert dialog.isVisible(), "opening the folder keeps the dialog"
    dialog.close()


def test_help_open_log_folder_opens_the_apps_home(qtbot, open_window, app_home, monkeypatch):
    win = open_window()
    opened = []
    monkeypatch.setattr(QtGui.QDesktopServices, "openUrl", lambda url: opened.append(url) or True)
    open_menu_item(qtbot, win, "Help", "Open log folder")
    qtbot.waitUntil(lambda: bool(opened), timeout=3000)
    assert opened[0].toLocalFile() == str(app_home)


def test_closing_the_window_gives_back_the_exception_hooks(qtbot, open_window):
    import sys

    before = (sys.excepthook, threading.excepthook)
    win = open_window()
    assert sys.excepthook is not before[0]
    win.close()
    assert (sys.excepthook, threading.excepthook) == before


def test_help_user_guide_opens_the_guide_with_its_pictures(qtbot, open_window, monkeypatch):
    win = open_window()
    opened = []
    monkeypatch.setattr(QtGui.QDesktopServices, "openUrl", lambda url: opened.append(url) or True)
    open_menu_item(qtbot, win, "Help", "User guide")
    qtbot.waitUntil(lambda: bool(opened), timeout=3000)
    guide = Path(opened[0].toLocalFile())
    assert guide.name == "user-guide.md" and guide.is_file()
    text = guide.read_text()
    pictures = re.findall(r"!\[[^\]]+\]\(([^)]+)\)", text)
    steps = ("calibrate", "collect", "review", "train", "demo")
    assert [next(p for p in pictures if s in p) for s in steps], "a picture for every step"
    files = [guide.parent / p for p in pictures]
    assert all(f.is_file() for f in files), [str(f) for f in files if not f.is_file()]
    assert sum(f.stat().st_size for f in files) < 600_000, "the guide's pictures stay small"
