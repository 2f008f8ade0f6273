"""Guards around a plan: a warning (with override) when it would begin on stale references,
and a question before quitting while it is open."""

from __future__ import annotations

from PySide6 import QtCore, QtGui, QtWidgets

from .conftest import wait_new_spectra
from .test_main_window import calibrate_by_clicks, type_value
from .test_wizard import click, plan_by_clicks, run_trial

Qt = QtCore.Qt


class WindowManagerClose(QtGui.QCloseEvent):
    """The close event the window manager's close button sends (spontaneous: from the
    window system; the offscreen platform delivers QWindow.close() as a program's)."""

    def spontaneous(self) -> bool:
        return True


def answer_quit_question(qtbot, answer: str, seen: list[str]) -> None:
    """Once the quit question is up, note its text in ``seen`` and click ``answer``."""

    def find_and_answer() -> None:
        box = QtWidgets.QApplication.activeModalWidget()
        if box is None or box.objectName() != "quitQuestion":
            QtCore.QTimer.singleShot(20, find_and_answer)
            return
        seen.append(box.text())
        button = next(b for b in box.buttons() if b.text().replace("&", "") == answer)
        qtbot.mouseClick(button, Qt.MouseButton.LeftButton)

    QtCore.QTimer.singleShot(0, find_and_answer)


def test_a_plan_on_stale_references_warns_and_begins_only_when_told_to(
    qtbot, open_window, tmp_path
):
    win = open_window()
    wiz = win.wizard
    wait_new_spectra(qtbot, win, 2)
    calibrate_by_clicks(qtbot, win)
    type_value(qtbot, win.device_panel.integration, "12")  # the references are for 10 ms
    plan_by_clicks(qtbot, wiz, ["lemon/real"], 1, tmp_path / "stale.sgsession")

    click(qtbot, wiz.begin_button)
    assert wiz.stale_box.isVisible(), "no warning for a plan on stale references"
    assert "stale" in wiz.stale_text.text() and "integration" in wiz.stale_text.text()
    assert wiz.run is None, "the plan began on stale references without asking"

    click(qtbot, wiz.stale_cancel)  # Calibrate first
    assert not wiz.stale_box.isVisible() and wiz.run is None
    assert "Calibrate" in wiz.message.text()

    click(qtbot, wiz.begin_button)
    click(qtbot, wiz.begin_anyway)
    assert wiz.run is not None and not wiz.stale_box.isVisible()
    assert "Plan open" in wiz.message.text()


def test_fresh_references_begin_a_plan_without_a_warning(qtbot, open_window, tmp_path):
    win = open_window()
    wiz = win.wizard
    wait_new_spectra(qtbot, win, 2)
    calibrate_by_clicks(qtbot, win)
    plan_by_clicks(qtbot, wiz, ["lemon/real"], 1, tmp_path / "fresh.sgsession")
    click(qtbot, wiz.begin_button)
    assert wiz.run is not None and not wiz.stale_box.isVisible()


def test_ctrl_q_with_a_plan_open_asks_and_no_keeps_the_window(qtbot, open_window, tmp_path):
    win = open_window()
    wiz = win.wizard
    plan_by_clicks(qtbot, wiz, ["lemon/real"], 2, tmp_path / "quit.sgsession")
    click(qtbot, wiz.begin_button)
    assert run_trial(qtbot, wiz, confirm=True) == "completed"

    seen: list[str] = []
    answer_quit_question(qtbot, "No", seen)
    qtbot.keyClick(win, Qt.Key.Key_Q, Qt.KeyboardModifier.ControlModifier)
    qtbot.waitUntil(lambda: bool(seen), timeout=3000)
    assert "1 of 2 trials done" in seen[0] and "Quit anyway?" in seen[0]
    assert win.isVisible() and wiz.run is not None, "No still quit"

    seen.clear()
    answer_quit_question(qtbot, "Yes", seen)
    QtWidgets.QApplication.sendEvent(win, WindowManagerClose())  # the title bar's [x]
    qtbot.waitUntil(lambda: not win.isVisible(), timeout=5000)
    assert seen and "A plan is open" in seen[0]


def test_quit_without_a_plan_asks_nothing(qtbot, open_window):
    win = open_window()
    shown: list[str] = []

    def note_modal() -> None:
        box = QtWidgets.QApplication.activeModalWidget()
        if box is not None:
            shown.append(box.objectName())
            box.close()

    QtCore.QTimer.singleShot(200, note_modal)
    qtbot.keyClick(win, Qt.Key.Key_Q, Qt.KeyboardModifier.ControlModifier)
    qtbot.waitUntil(lambda: not win.isVisible(), timeout=5000)
    assert shown == []
