"""The calibration pane as a technician meets it: Ctrl+K brings it forward, the prompt wraps
inside the pane, each reference is confirmed with its time and count, the keyboard focus
stays in the pane, and after a restart it says the references are in force."""

from __future__ import annotations

import re

from PySide6 import QtCore, QtWidgets

from spectrogui.core.spectra.calibration_procedure import CalibrationStep

from .conftest import wait_new_spectra
from .test_main_window import calibrate_by_clicks

Qt = QtCore.Qt


def inside_pane(win, widget) -> bool:
    """``widget`` lies wholly inside its pane's visible scroll viewport, and its height
    holds its wrapped text."""
    area = win.docks["calibration"].widget()
    viewport = area.viewport()
    top_left = widget.mapTo(viewport, QtCore.QPoint(0, 0))
    rect = QtCore.QRect(top_left, widget.size())
    return (
        viewport.isVisible()
        and viewport.rect().contains(rect)
        and widget.height() >= widget.heightForWidth(widget.width())
    )


def test_ctrl_k_shows_a_wrapped_prompt_and_each_reference_is_confirmed(qtbot, open_window):
    win = open_window()
    win.resize(1366, 740)
    wait_new_spectra(qtbot, win, 2)
    panel = win.calibration_panel
    integration = win.device_panel.integration
    before = integration.value()
    qtbot.keyClick(win, Qt.Key.Key_K, Qt.KeyboardModifier.ControlModifier)
    qtbot.waitUntil(lambda: "Cover the probe" in panel.prompt.text(), timeout=3000)
    qtbot.waitUntil(lambda: inside_pane(win, panel.prompt), timeout=3000)
    assert panel.prompt.text().endswith("then press Record dark.")

    assert QtWidgets.QApplication.focusWidget() is panel.record_button
    qtbot.keyClick(win, Qt.Key.Key_R, Qt.KeyboardModifier.ControlModifier)  # Record reference
    qtbot.waitUntil(lambda: "white reference tile" in panel.prompt.text(), timeout=10000)
    qtbot.waitUntil(lambda: "Dark recorded at" in panel.recorded_label.text(), timeout=3000)
    assert re.search(r"Dark recorded at \d\d:\d\d, 20 spectra", panel.recorded_label.text())
    assert inside_pane(win, panel.recorded_label)

    qtbot.mouseClick(panel.record_button, Qt.MouseButton.LeftButton)
    qtbot.waitUntil(lambda: panel.flow.step is CalibrationStep.DONE, timeout=10000)
    qtbot.waitUntil(lambda: "White recorded at" in panel.recorded_label.text(), timeout=3000)
    # The buttons went grey; the focus stayed in the pane, not in the integration time.
    focus = QtWidgets.QApplication.focusWidget()
    assert focus is not integration and not integration.isAncestorOf(focus)
    assert focus is panel or panel.isAncestorOf(focus)
    for key in (Qt.Key.Key_Up, Qt.Key.Key_5):
        qtbot.keyClick(focus, key)
    assert integration.value() == before


def test_after_a_restart_the_pane_says_the_references_are_in_force(qtbot, open_window):
    win = open_window()
    wait_new_spectra(qtbot, win, 2)
    assert "Calibrate to see reflectance" in win.calibration_panel.prompt.text()
    calibrate_by_clicks(qtbot, win)
    win.close()

    again = open_window()
    panel = again.calibration_panel
    assert "References from" in panel.state_label.text()
    assert "Calibrate to see reflectance" not in panel.prompt.text()
    assert "References in force" in panel.prompt.text()
    assert panel.recorded_label.text() == ""  # nothing recorded in this run yet


def test_the_spectrometer_pane_names_its_device_as_soon_as_the_window_opens(qtbot, open_window):
    win = open_window()
    win.close()
    again = open_window()  # a restart
    panel = again.device_panel
    ident = again.ctx.hub.identities()["spectrometer"]
    assert panel.device.text() == ident.describe() and ident.model in panel.device.text()
    it, n = again.ctx.hub.spectrometer_settings()
    assert panel.applied.text() == f"{it:g} ms x {n}"
