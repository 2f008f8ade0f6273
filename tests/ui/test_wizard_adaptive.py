"""The grasp wizard's adaptive mode: ticked on screen, the plan's grasps close slowly and
ask the live classifier; with no model loaded nothing is decided, so the gentlest profile
grips, and the trial stores its decision attributes."""

from __future__ import annotations

from spectrogui.core.session.importers import trial_attributes

from .test_main_window import type_value
from .test_wizard import begin_and_start, click, close_plan_and_open, plan_by_clicks


def test_adaptive_grasp_ticked_in_the_wizard_grips_gently_without_a_decision(
    qtbot, open_window, tmp_path
):
    win = open_window()
    wiz = win.wizard
    path = tmp_path / "adaptive.sgsession"
    plan_by_clicks(qtbot, wiz, ["peach/real"], 1, path)
    assert not wiz.adaptive.isChecked()  # off by default
    click(qtbot, wiz.adaptive)
    type_value(qtbot, wiz.force_cap, "120")
    assert win.ctx.settings["sequence.adaptive"].value
    seq = begin_and_start(qtbot, wiz)
    assert seq.config.adaptive and seq.config.force_cap_n == 120.0
    assert seq.decision == win.ctx.live.decision_since  # the live classifier decides
    qtbot.waitUntil(lambda: seq.result is not None, timeout=30000)
    assert seq.result.status == "completed", seq.result
    s = close_plan_and_open(qtbot, win, path)
    try:
        (attrs,) = trial_attributes(s).values()
    finally:
        s.close()
    assert attrs["adaptive"] and attrs["decided_class"] is None
    assert not attrs["decided_before_contact"] and attrs["profile"] == "default"
    assert attrs["grip_force_n"] == 20.0  # the gentlest
