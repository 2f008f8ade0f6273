"""Work kept across a restart: the plan being edited, the training files listed and the
model live classification used come back on screen."""

from __future__ import annotations

from PySide6 import QtCore, QtWidgets

from spectrogui.core.model.model_file import save_model

from ..core.test_review import make_session
from .test_main_window import type_value
from .test_wizard import plan_by_clicks

LEFT = QtCore.Qt.MouseButton.LeftButton


def test_the_plan_being_edited_is_back_after_a_restart(qtbot, open_window, tmp_path):
    win = open_window()
    plan_by_clicks(qtbot, win.wizard, ["kiwi/real", "lemon/fake"], 3, tmp_path / "p.sgsession")
    type_value(qtbot, win.wizard.editor.repeats, "3")
    win.close()

    again = open_window()
    editor = again.wizard.editor
    assert editor.checked_classes() == ["kiwi/real", "lemon/fake"]
    assert editor.repeats.value() == 3
    assert "= 6 trials" in editor.summary.text()


def test_training_files_and_the_live_model_are_back_after_a_restart(
    qtbot, open_window, tmp_path, monkeypatch, live_model
):
    data = tmp_path / "train.sgsession"
    make_session(data, calibration=True).close()
    model_file = tmp_path / "demo.sgmodel"
    save_model(live_model, model_file)
    monkeypatch.setattr(
        QtWidgets.QFileDialog,
        "getOpenFileNames",
        staticmethod(lambda *a, **k: ([str(data)], "")),
    )
    monkeypatch.setattr(
        QtWidgets.QFileDialog,
        "getOpenFileName",
        staticmethod(lambda *a, **k: (str(model_file), "")),
    )
    win = open_window()
    tab, panel = win.training_tab, win.live_panel
    qtbot.mouseClick(tab.data.add_button, LEFT)
    qtbot.waitUntil(lambda: tab.data.paths() == [str(data)], timeout=10000)
    qtbot.mouseClick(tab.model_box.load_button, LEFT)
    qtbot.mouseClick(tab.model_box.use_button, LEFT)
    qtbot.waitUntil(lambda: "Model:" in panel.model_label.text(), timeout=3000)
    shown = panel.model_label.text()
    win.close()
    model_file.unlink()  # the window keeps its own copy

    again = open_window()
    tab, panel = again.training_tab, again.live_panel
    qtbot.waitUntil(lambda: tab.data.paths() == [str(data)], timeout=10000)
    assert tab.data.files_table.item(0, 0).text() == data.name
    qtbot.waitUntil(lambda: panel.model_label.text() == shown, timeout=3000)
    assert "again" in tab.messages.label.text()

    qtbot.mouseClick(panel.stop_button, LEFT)  # Stop classifying: not brought back
    again.close()
    third = open_window()
    qtbot.wait(200)
    assert third.live_panel.model_label.text() == "No model"
