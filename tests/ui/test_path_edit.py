"""The wizard's session field shows a long path elided in the middle: the start of the path
and the file name stay readable, the full path is its tooltip and what it edits."""

from __future__ import annotations

from PySide6 import QtCore, QtGui

LONG = (
    "/home/technician/lab-data/pregrasp-spectroscopy/2026-12-22 morning shift/"
    "kiwi and banana plan/day1.sgsession"
)


def shown_pixels_differ_from(field, text: str) -> bool:
    """The field's pixels are not those of a field showing ``text`` scrolled to its end."""
    return field.grab().toImage() != _plain(field, text)


def _plain(field, text):
    from PySide6 import QtWidgets

    twin = QtWidgets.QLineEdit(text)
    twin.resize(field.size())
    twin.setFont(field.font())
    return twin.grab().toImage()


def test_a_long_session_path_is_elided_in_the_middle_keeping_the_file_name(qtbot, open_window):
    win = open_window()
    field = win.wizard.session_path
    win.docks["wizard"].raise_()
    field.setText(LONG)
    win.stop_bar.widgetForAction(win.stop_bar.actions()[0]).setFocus()  # focus elsewhere
    qtbot.waitUntil(lambda: not field.hasFocus(), timeout=2000)
    assert field.width() < QtGui.QFontMetrics(field.font()).horizontalAdvance(LONG)
    shown = field.displayed_text()
    assert "…" in shown
    assert shown.startswith("/home/") and shown.endswith("/day1.sgsession")
    assert set(shown.split("/")) - {"…"} <= set(LONG.split("/")), "whole folders only"
    assert field.text() == LONG and field.toolTip() == LONG
    assert shown_pixels_differ_from(field, LONG), "the screen shows the elided text"


def test_a_file_name_wider_than_the_field_keeps_its_start_and_its_suffix():
    from PySide6 import QtWidgets

    from spectrogui.ui.path_edit import elide_path

    metrics = QtGui.QFontMetrics(QtWidgets.QApplication.font())
    path = "/data/sessions/kiwi-banana-mango-plum-morning-shift-day-one.sgsession"
    shown = elide_path(path, metrics, 150)
    assert metrics.horizontalAdvance(shown) <= 150
    assert shown.startswith("…/kiwi") and shown.endswith("sgsession") and "…" in shown[2:]
    assert elide_path("/tmp/a.sgsession", metrics, 150) == "/tmp/a.sgsession"


def test_clicking_the_field_edits_the_whole_path_and_a_short_path_shows_whole(qtbot, open_window):
    win = open_window()
    field = win.wizard.session_path
    win.docks["wizard"].raise_()
    field.setText(LONG)
    qtbot.mouseClick(field, QtCore.Qt.MouseButton.LeftButton)
    qtbot.waitUntil(field.hasFocus, timeout=2000)
    assert field.displayed_text() == LONG
    field.selectAll()
    qtbot.keyClicks(field, "/tmp/a.sgsession")
    assert field.text() == "/tmp/a.sgsession"
    field.clearFocus()
    assert field.displayed_text() == "/tmp/a.sgsession"
