"""Help > About: the versions a bug report needs, copied with one click."""

from __future__ import annotations

from PySide6 import QtCore, QtWidgets

from spectrogui import __version__


def open_menu_item(qtbot, win, menu_title: str, item: str) -> None:
    """Click ``menu_title`` in the menu bar, then ``item`` in the menu that opens."""
    bar = win.menuBar()
    top = next(a for a in bar.actions() if a.text().replace("&", "") == menu_title)
    qtbot.mouseClick(bar, QtCore.Qt.MouseButton.LeftButton, pos=bar.actionGeometry(top).center())
    menu = top.menu()
    qtbot.waitUntil(menu.isVisible, timeout=3000)
    entry = next(a for a in menu.actions() if a.text() == item)
    qtbot.mouseClick(
        menu, QtCore.Qt.MouseButton.LeftButton, pos=menu.actionGeometry(entry).center()
    )


def test_about_from_the_help_menu_copies_every_version_for_a_bug_report(qtbot, open_window):
    win = open_window()
    QtWidgets.QApplication.clipboard().clear()
    open_menu_item(qtbot, win, "Help", "About SpectroGUI")
    qtbot.waitUntil(lambda: getattr(win, "about_dialog", None) is not None, timeout=3000)
    dialog = win.about_dialog
    qtbot.waitUntil(dialog.isVisible, timeout=3000)
    shown = {
        dialog.table.item(r, 0).text(): dialog.table.item(r, 1).text()
        for r in range(dialog.table.rowCount())
    }
    assert shown["SpectroGUI"] == __version__
    assert shown["Qt"] == QtCore.qVersion()
    assert shown["Rig"] == "simulated rig"
    assert shown["Log file"].endswith("spectrogui.log")

    qtbot.mouseClick(dialog.copy_button, QtCore.Qt.MouseButton.LeftButton)
    copied = QtWidgets.QApplication.clipboard().text()
    lines = {line.split(":", 1)[0]: line.split(":", 1)[1].strip() for line in copied.splitlines()}
    for name in ("Python", "PySide6", "numpy", "scikit-learn", "pymodbus", "ur_rtde"):
        assert lines[name] and lines[name] == shown[name], name
    assert lines["SpectroGUI"] == __version__
    assert lines["Rig"] == "simulated rig"
    assert "Copied" in dialog.copied.text()
    dialog.close()
