"""Panes redraw when what they show changed, not on every display tick."""

from __future__ import annotations

from PySide6 import QtCore

from .conftest import wait_new_spectra
from .test_wizard import click, plan_by_clicks, run_trial

LEFT = QtCore.Qt.MouseButton.LeftButton


def pane_redraws(win) -> dict[str, int]:
    return {
        "calibration": win.calibration_panel.redraws,
        "recording": win.recording_panel.redraws,
        "wizard": win.wizard.redraws,
        "sim": win.sim_panel.redraws,
        "live": win.live_panel.redraws,
    }


def test_idle_panes_do_not_redraw_while_the_plot_keeps_drawing(qtbot, open_window):
    win = open_window()
    win.ctx.settings["calibration.n_scans"].set(100)  # a reference of about 1 s
    wait_new_spectra(qtbot, win, 3)
    qtbot.wait(200)  # the first ticks after the start settle
    before = pane_redraws(win)
    seq = win._last_spectrum_seq
    qtbot.wait(500)  # about 15 display ticks
    assert win._last_spectrum_seq > seq + 10, "the display timer did not run"
    assert pane_redraws(win) == before
    # The technician starts a calibration: the flow's version moves, its pane redraws once.
    panel = win.calibration_panel
    qtbot.mouseClick(panel.start_button, LEFT)
    assert "Cover the probe" in panel.prompt.text()
    after_click = panel.redraws
    assert after_click > before["calibration"]
    qtbot.wait(300)
    assert panel.redraws == after_click, "a prompt waiting for the technician redrew"
    # Recording the dark reference moves its progress bar: redraws follow the scans.
    qtbot.mouseClick(panel.record_button, LEFT)
    qtbot.waitUntil(lambda: "white reference tile" in panel.prompt.text(), timeout=10000)
    assert panel.redraws >= after_click + 3


def test_the_wizard_redraws_through_a_grasp_and_stops_when_it_ends(
    qtbot, open_window, tmp_path, fast_sim
):
    win = open_window()
    wiz = win.wizard
    plan_by_clicks(qtbot, wiz, ["kiwi/real"], 2, tmp_path / "redraw.sgsession")
    click(qtbot, wiz.begin_button)
    opened = wiz.redraws
    qtbot.wait(300)
    assert wiz.redraws == opened, "an open plan waiting for Start redrew"
    assert run_trial(qtbot, wiz, confirm=True) == "completed"
    assert wiz.redraws >= opened + 4, "the phases of the grasp were not drawn"
    assert "Rotate the Kiwi (real)" in wiz.prompt_label.text()
    ended = wiz.redraws
    qtbot.wait(300)
    assert wiz.redraws == ended, "a finished trial kept redrawing"
