"""The plan's pre/post roll is a setting on the wizard's Plan page, and the Recording pane
shows the session's size on disk and the free space beside it."""

from __future__ import annotations

import re

import numpy as np

from .test_main_window import type_value
from .test_wizard import click, close_plan_and_open, plan_by_clicks, run_trial


def test_a_plan_keeps_only_its_trials_and_the_roll_typed_and_shows_disk_use(
    qtbot, open_window, tmp_path
):
    win = open_window()
    wiz = win.wizard
    path = tmp_path / "roll.sgsession"
    plan_by_clicks(qtbot, wiz, ["lemon/real"], 1, path)
    type_value(qtbot, wiz.trial_roll, "0.2")
    assert win.ctx.settings["recording.trial_roll_s"].value == 0.2
    click(qtbot, wiz.begin_button)
    rec = win.recording_panel
    qtbot.waitUntil(lambda: "free" in rec.disk_label.text(), timeout=5000)
    assert re.fullmatch(
        r"Session [\d.]+ (B|kB|MB) on disk · [\d.]+ (MB|GB) free", rec.disk_label.text()
    ), rec.disk_label.text()
    assert run_trial(qtbot, wiz, confirm=True) == "completed"
    qtbot.wait(1500)  # idle after the trial: nothing of it may reach the file
    s = close_plan_and_open(qtbot, win, path)
    try:
        (trial,) = s.trials()
        t = np.array(
            [r[0] for r in s.conn.execute("SELECT t_ns FROM spectra WHERE stream = 'spectrometer'")]
        )
    finally:
        s.close()
    roll_ns = 0.2e9 + 0.05e9  # the roll typed, and one spectrum's period of slack
    assert t.size > 0
    assert t.min() >= trial.start_ns - roll_ns and t.max() <= trial.stop_ns + roll_ns
    assert "on disk" in rec.disk_label.text()  # the last session's size stays shown


def test_the_roll_survives_a_restart(qtbot, open_window):
    win = open_window()
    type_value(qtbot, win.wizard.trial_roll, "1.5")
    win.close()
    assert open_window().wizard.trial_roll.value() == 1.5
