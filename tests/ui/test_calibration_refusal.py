"""The calibration panel refuses a saturated white reference with the message the headless
commands print (both come from the one calibration procedure)."""

from __future__ import annotations

from PySide6 import QtCore

from spectrogui.core.spectra.calibration_procedure import CalibrationStep

from .test_main_window import type_value


def test_a_saturated_white_reference_is_refused_on_screen_and_asked_for_again(qtbot, open_window):
    win = open_window()
    type_value(qtbot, win.device_panel.integration, "40")
    qtbot.waitUntil(lambda: win.device_panel.applied.text().startswith("40 ms"), timeout=5000)
    panel = win.calibration_panel
    qtbot.mouseClick(panel.start_button, QtCore.Qt.MouseButton.LeftButton)
    qtbot.mouseClick(panel.record_button, QtCore.Qt.MouseButton.LeftButton)
    qtbot.waitUntil(lambda: panel.record_button.text() == "Record white", timeout=10000)
    qtbot.waitUntil(lambda: panel.record_button.isEnabled(), timeout=10000)
    qtbot.mouseClick(panel.record_button, QtCore.Qt.MouseButton.LeftButton)
    qtbot.waitUntil(lambda: "saturated" in panel.error_label.text(), timeout=10000)
    text = panel.error_label.text()
    assert text.startswith("White reference is saturated in ")
    assert "Lower the integration time and record the references again." in text
    assert panel.flow.step is CalibrationStep.WHITE_PROMPT
    assert panel.record_button.isEnabled() and panel.record_button.text() == "Record white"
    assert "Not calibrated" in panel.state_label.text()
