"""The main window on the simulated rig, driven like a technician would."""

from __future__ import annotations

import threading

import numpy as np
from PySide6 import QtCore, QtWidgets

from spectrogui.core.spectra.calibration_procedure import CalibrationStep
from spectrogui.core.spectra.display import DisplayMode

from .conftest import shown_curve, wait_new_spectra


def choose(qtbot, combo: QtWidgets.QComboBox, text: str) -> None:
    """Pick the entry of ``combo`` whose text is ``text``, by keyboard like a person."""
    idx = combo.findText(text)
    assert idx >= 0, (
        f"{text!r} not offered; have {[combo.itemText(i) for i in range(combo.count())]}"
    )
    combo.setFocus()
    while combo.currentIndex() != idx:
        qtbot.keyClick(
            combo, QtCore.Qt.Key.Key_Down if combo.currentIndex() < idx else QtCore.Qt.Key.Key_Up
        )


def type_value(qtbot, spin, value: str) -> None:
    """Select the spin box's text, type ``value`` and press Enter."""
    spin.setFocus()
    spin.selectAll()
    qtbot.keyClicks(spin.lineEdit(), value)
    qtbot.keyClick(spin.lineEdit(), QtCore.Qt.Key.Key_Return)


def calibrate_by_clicks(qtbot, win) -> None:
    panel = win.calibration_panel
    qtbot.mouseClick(panel.start_button, QtCore.Qt.MouseButton.LeftButton)
    assert "Cover the probe" in panel.prompt.text()
    qtbot.mouseClick(panel.record_button, QtCore.Qt.MouseButton.LeftButton)
    qtbot.waitUntil(lambda: "white reference tile" in panel.prompt.text(), timeout=10000)
    assert panel.record_button.text() == "Record white"
    qtbot.mouseClick(panel.record_button, QtCore.Qt.MouseButton.LeftButton)
    qtbot.waitUntil(lambda: panel.flow.step is CalibrationStep.DONE, timeout=10000)
    qtbot.waitUntil(lambda: "References from" in panel.state_label.text(), timeout=2000)


def test_live_spectrum_updates_on_screen(qtbot, open_window):
    win = open_window()
    wait_new_spectra(qtbot, win, 2)
    first = shown_curve(win).copy()
    assert first.shape == (2048,)
    wait_new_spectra(qtbot, win, 2)
    assert not np.array_equal(first, shown_curve(win)), "the curve did not change"
    qtbot.waitUntil(
        lambda: (
            "Spectrometer" in win.status.labels["spectrometer"].text()
            and "/s" in win.status.labels["spectrometer"].text()
        ),
        timeout=3000,
    )
    qtbot.waitUntil(lambda: win.scene_view.fps > 5 and win.endoscope_view.fps > 5, timeout=5000)
    assert win.scene_view.frame_shape == (480, 640, 3)
    assert win.endoscope_view.frame_shape == (480, 640, 3)


def test_calibration_by_clicks_gives_reflectance_of_tile_near_one(qtbot, open_window):
    win = open_window()
    wait_new_spectra(qtbot, win, 2)
    assert "Not calibrated" in win.calibration_panel.state_label.text()
    calibrate_by_clicks(qtbot, win)
    # After calibration the plot switches to reflectance.
    assert win.spectrum_plot.mode is DisplayMode.REFLECTANCE
    sim = win.sim_panel
    choose(qtbot, sim.object_combo, "White reference tile")
    assert win.ctx.world.target == "white_tile"

    def tile_median():
        curve = win.spectrum_plot.curve
        assert curve.mode is DisplayMode.REFLECTANCE
        usable = np.isfinite(curve.y)
        assert usable.sum() > 1500
        return float(np.median(curve.y[usable]))

    # The plot shows the newest spectrum taken after the tile was put in front of the probe.
    qtbot.waitUntil(lambda: abs(tile_median() - 1.0) < 0.03, timeout=5000)
    # A fruit at grasp distance: reflectance stays physical.
    names = [sim.object_combo.itemText(i) for i in range(sim.object_combo.count())]
    fruit = next(n for n in names if n.endswith("(real)"))
    choose(qtbot, sim.object_combo, fruit)
    qtbot.mouseClick(sim.object_combo, QtCore.Qt.MouseButton.LeftButton)  # focus moves on
    sim.object_combo.hidePopup()
    sim.opening.setFocus()
    qtbot.keyClick(sim.opening, QtCore.Qt.Key.Key_Home)  # close the fingers fully
    qtbot.waitUntil(
        lambda: (
            sim.distance_label.text() not in ("", "-")
            and float(sim.distance_label.text().split()[0]) <= 12
        ),
        timeout=5000,
    )
    wait_new_spectra(qtbot, win, 3)
    y = win.spectrum_plot.curve.y
    y = y[np.isfinite(y)]
    assert y.size > 1500
    assert np.percentile(y, 0.5) >= -0.02 and np.percentile(y, 99.5) <= 1.2
    assert np.median(y) > 0.05, "a fruit at grasp distance should reflect clearly"


def test_saturation_is_marked_when_integration_time_is_raised(qtbot, open_window):
    win = open_window()
    choose(qtbot, win.sim_panel.object_combo, "White reference tile")
    wait_new_spectra(qtbot, win, 2)
    assert win.spectrum_plot.saturation_label.text() == ""
    type_value(qtbot, win.device_panel.integration, "60")
    qtbot.waitUntil(lambda: win.device_panel.applied.text().startswith("60 ms"), timeout=5000)
    qtbot.waitUntil(lambda: "SATURATED" in win.spectrum_plot.saturation_label.text(), timeout=5000)
    xs, ys = win.spectrum_plot.saturated_item.getData()
    assert len(xs) > 10
    assert np.all(np.asarray(ys) >= 65500)


def test_stale_references_are_flagged_when_integration_changes(qtbot, open_window):
    win = open_window()
    wait_new_spectra(qtbot, win, 2)
    calibrate_by_clicks(qtbot, win)
    assert "Stale" not in win.calibration_panel.state_label.text()
    type_value(qtbot, win.device_panel.integration, "12")
    qtbot.waitUntil(lambda: "Stale" in win.calibration_panel.state_label.text(), timeout=5000)
    assert "integration" in win.calibration_panel.state_label.text().lower()
    # Reflectance is refused rather than computed against the wrong references.
    wait_new_spectra(qtbot, win, 2)
    assert win.spectrum_plot.curve.mode is DisplayMode.RAW
    assert "record the references again" in win.spectrum_plot.note.text()


def test_settings_layout_and_calibration_survive_a_restart(qtbot, open_window):
    win = open_window()
    wait_new_spectra(qtbot, win, 2)
    calibrate_by_clicks(qtbot, win)
    type_value(qtbot, win.device_panel.integration, "8")
    type_value(qtbot, win.device_panel.scans, "4")
    win.docks["endoscope"].toggleViewAction().trigger()  # hide a pane
    assert not win.docks["endoscope"].isVisible()
    win.close()

    again = open_window()
    assert again.device_panel.integration.value() == 8.0
    assert again.device_panel.scans.value() == 4
    assert not again.docks["endoscope"].isVisible()
    assert again.docks["scene"].isVisible()
    assert "References from" in again.calibration_panel.state_label.text()
    qtbot.waitUntil(lambda: again.device_panel.applied.text() == "8 ms x 4", timeout=5000)


def test_quit_with_devices_running_leaves_no_thread(qtbot, open_window):
    win = open_window()
    wait_new_spectra(qtbot, win, 5)
    win.sim_panel.opening.setValue(20)  # a jog command starts the control worker too
    qtbot.waitUntil(lambda: any(t.name == "manual-control" for t in threading.enumerate()))
    win.ctx.settings["calibration.n_scans"].set(1000)  # a dark reference of 10 s
    qtbot.mouseClick(win.calibration_panel.start_button, QtCore.Qt.MouseButton.LeftButton)
    qtbot.mouseClick(win.calibration_panel.record_button, QtCore.Qt.MouseButton.LeftButton)
    assert win.calibration_panel.progress.isVisible()
    prefixes = ("acq-", "manual-", "calibration-")
    ours = [t for t in threading.enumerate() if t.name.startswith(prefixes)]
    assert len(ours) >= 7
    quit_action = next(
        a for a in win.menuBar().actions()[0].menu().actions() if a.text() == "&Quit"
    )
    quit_action.trigger()
    assert not win.isVisible()
    left = [t.name for t in threading.enumerate() if t.is_alive() and t.name.startswith(prefixes)]
    assert left == []


def test_display_mode_shortcuts_switch_the_plot(qtbot, open_window):
    win = open_window()
    wait_new_spectra(qtbot, win, 2)
    calibrate_by_clicks(qtbot, win)
    win.activateWindow()  # shortcuts go to the active window, as for a person
    qtbot.waitUntil(lambda: QtWidgets.QApplication.activeWindow() is win, timeout=3000)
    qtbot.keyClick(win, QtCore.Qt.Key.Key_1, QtCore.Qt.KeyboardModifier.ControlModifier)
    qtbot.waitUntil(lambda: win.spectrum_plot.mode_combo.currentText() == "Raw counts")
    qtbot.keyClick(win, QtCore.Qt.Key.Key_2, QtCore.Qt.KeyboardModifier.ControlModifier)
    qtbot.waitUntil(lambda: win.spectrum_plot.mode_combo.currentText() == "Dark-corrected")
    wait_new_spectra(qtbot, win, 2)
    assert win.spectrum_plot.curve.mode is DisplayMode.DARK_CORRECTED
    assert win.spectrum_plot.plot.getPlotItem().getAxis("left").labelText == "Counts - dark"


def test_crosshair_reads_out_wavelength_and_value(qtbot, open_window):
    win = open_window()
    wait_new_spectra(qtbot, win, 2)
    win.spectrum_plot.set_crosshair(617.0)
    text = win.spectrum_plot.readout.text()
    assert text.startswith("61") and "nm" in text and "counts" in text


def test_unplugged_spectrometer_is_shown_then_recovers(qtbot, open_window):
    win = open_window()
    wait_new_spectra(qtbot, win, 2)
    label = win.status.labels["spectrometer"]
    win.ctx.rig.spectrometer.inject_disconnect()  # the USB cable comes out
    qtbot.waitUntil(lambda: "reconnecting" in label.text(), timeout=5000)
    assert "USB" in win.status.currentMessage()
    assert "USB" in label.toolTip()
    # The cameras keep running meanwhile.
    seq = win.scene_view.last_seq
    qtbot.waitUntil(lambda: win.scene_view.last_seq > seq + 3, timeout=3000)
    qtbot.waitUntil(lambda: "/s" in label.text(), timeout=10000)  # plugged back in
    wait_new_spectra(qtbot, win, 2)


def test_a_reading_of_the_wrong_length_is_refused_with_a_note(qtbot, open_window):
    win = open_window()
    wait_new_spectra(qtbot, win, 1)
    win.display_timer.stop()
    before = shown_curve(win).copy()
    win.spectrum_plot.show_spectrum(np.zeros(1024), 10.0)
    assert "sent 1024 pixels, expected 2048" in win.spectrum_plot.note.text()
    assert np.array_equal(shown_curve(win), before)


def test_record_a_labelled_trial_from_the_window_and_review_it_live(qtbot, open_window, tmp_path):
    from spectrogui.core.session import Session

    win = open_window()
    wait_new_spectra(qtbot, win, 2)
    panel = win.recording_panel
    assert not panel.trial_button.isEnabled()
    path = tmp_path / "demo.sgsession"
    assert panel.start_recording(path)  # what "Record to…" does after the file dialog
    assert "Recording to" in panel.file_label.text()
    combo = panel.label_combo
    combo.setFocus()
    combo.lineEdit().selectAll()
    qtbot.keyClicks(combo.lineEdit(), "Kiwi (fake)")
    qtbot.keyClick(combo.lineEdit(), QtCore.Qt.Key.Key_Return)
    qtbot.mouseClick(panel.trial_button, QtCore.Qt.MouseButton.LeftButton)
    qtbot.waitUntil(lambda: "trial 1 running" in panel.stats_label.text(), timeout=5000)
    qtbot.mouseClick(panel.review_button, QtCore.Qt.MouseButton.LeftButton)
    review = next(
        w
        for w in QtWidgets.QApplication.topLevelWidgets()
        if type(w).__name__ == "ReviewWindow" and w.isVisible()
    )
    model = review.trial_list.model
    qtbot.waitUntil(lambda: model.rowCount() == 1, timeout=10000)
    # The review follows the recording: the running trial's spectra keep arriving.
    qtbot.waitUntil(
        lambda: review.trial_view.data is not None and len(review.trial_view.data.t_s) > 20,
        timeout=10000,
    )
    review.close()
    win.activateWindow()
    qtbot.waitUntil(lambda: QtWidgets.QApplication.activeWindow() is win, timeout=3000)
    qtbot.keyClick(win, QtCore.Qt.Key.Key_T, QtCore.Qt.KeyboardModifier.ControlModifier)
    qtbot.waitUntil(lambda: "between trials" in panel.stats_label.text(), timeout=5000)
    qtbot.mouseClick(panel.stop_button, QtCore.Qt.MouseButton.LeftButton)
    qtbot.waitUntil(lambda: not win.ctx.recording.stopping, timeout=10000)
    with Session.open(path, read_only=True) as s:
        (trial,) = s.trials()
        assert trial.label == "kiwi/fake" and trial.status == "completed"
        assert trial.counts["spectrometer"] > 10


def visible_tab_groups(win) -> list[set[str]]:
    """The tab texts of every tab bar shown in ``win`` (one per group of tabbed panes)."""
    return [
        {b.tabText(i) for i in range(b.count())}
        for b in win.findChildren(QtWidgets.QTabBar)
        if b.parent() is win and b.isVisible()
    ]


def test_reset_layout_puts_floated_and_closed_panes_back_in_their_tabs(qtbot, open_window):
    win = open_window()
    groups = visible_tab_groups(win)
    assert (
        {"Recording", "Simulated table", "Grasp wizard", "Sessions"} in groups
        and {"Calibration", "Spectrometer"} in groups
        and {"Live classification", "Training"} in groups
        and {"Endoscope camera", "Labelling", "Waypoints"} in groups
    )
    assert len(groups) == 4, f"stray tab bars on screen: {groups}"
    win.docks["wizard"].setFloating(True)
    win.docks["labelling"].close()
    win.docks["training"].setFloating(True)
    reset = next(
        a for a in win.menuBar().actions()[1].menu().actions() if a.text() == "Reset layout"
    )
    reset.trigger()
    assert not win.docks["wizard"].isFloating()
    assert win.docks["wizard"].isVisibleTo(win), "Reset layout keeps the wizard shown"
    assert win.docks["recording"] in win.tabifiedDockWidgets(win.docks["wizard"])
    assert win.docks["labelling"].isVisibleTo(win)
    assert win.docks["endoscope"] in win.tabifiedDockWidgets(win.docks["labelling"])
    assert win.docks["live"] in win.tabifiedDockWidgets(win.docks["training"])
    assert (
        win.dockWidgetArea(win.docks["training"]) == QtCore.Qt.DockWidgetArea.BottomDockWidgetArea
    )
    qtbot.wait(100)  # the layout settles on the next event-loop turns
    after = visible_tab_groups(win)
    assert all(g in after for g in groups) and all(g in groups for g in after), after


def test_an_installer_adds_a_pane_a_menu_and_a_stop_key_through_the_public_api(qtbot, open_window):
    from spectrogui.ui.pane_host import DockArea

    win = open_window()
    titles = [a.text() for a in win.menuBar().actions()]
    assert titles[-1] == "&Help" and "&Grasp" in titles and "C&lassification" in titles
    assert win.menu("Help") is win.menu("&Help"), "one menu per name, with or without &"
    about = win.menu("Help").addAction("About SpectroGUI")
    assert about in win.menuBar().actions()[-1].menu().actions()

    notes = QtWidgets.QLabel("notes")
    dock = win.add_dock("notes", "Notes", notes, DockArea.RIGHT, tab_with="scene")
    assert win.docks["notes"] is dock and dock.widget().widget() is notes
    view = [a.text() for a in win.menu("View").actions()]
    assert view.index("Notes") < view.index("Reset layout"), "its toggle is among the panes'"
    tools = win.menu("Tools")
    titles = [a.text() for a in win.menuBar().actions()]
    assert titles.index("&Tools") == len(titles) - 2, "a new menu goes before Help"
    assert tools.title() == "&Tools"

    stopped = []
    win.add_stop_key("F9", lambda: stopped.append(True))
    win.activateWindow()
    qtbot.waitUntil(lambda: QtWidgets.QApplication.activeWindow() is win, timeout=3000)
    qtbot.keyClick(win, QtCore.Qt.Key.Key_F9)
    assert stopped == [True]
    try:
        win.add_dock("notes", "Again", QtWidgets.QLabel(), DockArea.LEFT)
    except ValueError as err:
        assert "notes" in str(err)
    else:
        raise AssertionError("a second pane with the same key was accepted")


def test_stop_sits_in_a_bar_that_cannot_be_closed_moved_or_hidden(qtbot, open_window):
    win = open_window()
    stop = win.wizard.stop_button
    assert stop.parent() is not win.wizard and stop.isVisible() and stop.isEnabled()
    assert win.stop_bar.isAncestorOf(stop) or stop.parentWidget() is win.stop_bar
    assert not win.stop_bar.isMovable() and not win.stop_bar.isFloatable()
    titles = [a.text() for a in win.createPopupMenu().actions()]
    assert "STOP" not in titles and "Grasp wizard" in titles, titles
    win.docks["wizard"].close()
    assert stop.isVisible(), "closing the wizard pane leaves STOP on screen"
