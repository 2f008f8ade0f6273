"""After STOP with the object in the fingers: open the gripper or place the object back,
each confirmed before anything moves, with what happened on screen."""

from __future__ import annotations

import numpy as np

from .test_main_window import type_value
from .test_wizard import LEFT, click, plan_by_clicks


def stop_while_lifted(qtbot, win, tmp_path, phase: str = "HOLD"):
    """A 1-trial plan stopped (STOP pressed) in ``phase`` with the object lifted."""
    wiz = win.wizard
    plan_by_clicks(qtbot, wiz, ["lemon/real"], 1, tmp_path / "held.sgsession")
    type_value(qtbot, wiz.hold, "3")  # HOLD lasts long enough to press STOP in it
    click(qtbot, wiz.begin_button)
    click(qtbot, wiz.start_button)
    click(qtbot, wiz.confirm_yes)
    seq = wiz.run.sequence
    qtbot.waitUntil(lambda: seq.phase == phase, timeout=20000)
    qtbot.mousePress(wiz.stop_button, LEFT)
    qtbot.mouseRelease(wiz.stop_button, LEFT)
    qtbot.waitUntil(lambda: seq.result is not None, timeout=5000)
    qtbot.waitUntil(lambda: (wiz.refresh(), wiz.held_box.isVisible())[1], timeout=3000)
    return wiz


def test_stop_while_holding_offers_place_back_which_asks_then_lowers_and_opens(
    qtbot, open_window, tmp_path
):
    win = open_window()
    wiz = stop_while_lifted(qtbot, win, tmp_path)
    arm, gripper = win.ctx.rig.arm, win.ctx.rig.gripper
    assert "still hold the object" in wiz.held_text.text()
    assert gripper.status().object_held
    lifted = arm.state().tcp_pose.copy()
    click(qtbot, wiz.place_back_button)
    assert wiz.confirm_box.isVisible(), "place back moved the arm without asking"
    assert "GRASP" in wiz.confirm_text.text() and "workspace" in wiz.confirm_text.text()
    qtbot.wait(200)
    assert np.allclose(arm.state().tcp_pose, lifted), "the arm moved before the confirmation"
    click(qtbot, wiz.confirm_yes)
    qtbot.waitUntil(lambda: (wiz.refresh(), "Placed back" in wiz.message.text())[1], timeout=20000)
    grasp = wiz.run.sequence.config.poses()["GRASP"]
    assert np.linalg.norm(arm.state().tcp_pose[:3] - grasp[:3]) < 2e-3
    assert not gripper.status().object_held
    assert gripper.status().position_mm > 50
    wiz.refresh()
    assert not wiz.held_box.isVisible()
    # The plan still waits for the operator before its own motion.
    assert wiz.attention_box.isVisible() and wiz.safe_button.isEnabled()


def test_open_gripper_after_a_stop_asks_first_and_says_when_the_fingers_are_open(
    qtbot, open_window, tmp_path
):
    win = open_window()
    wiz = stop_while_lifted(qtbot, win, tmp_path)
    gripper = win.ctx.rig.gripper
    click(qtbot, wiz.open_button)
    assert wiz.confirm_box.isVisible() and "drop" in wiz.confirm_text.text()
    qtbot.wait(150)
    assert gripper.status().object_held, "the fingers opened before the confirmation"
    click(qtbot, wiz.confirm_no)
    assert gripper.status().object_held and not wiz.confirm_box.isVisible()
    click(qtbot, wiz.open_button)
    click(qtbot, wiz.confirm_yes)
    qtbot.waitUntil(
        lambda: (wiz.refresh(), "fingers are open" in wiz.message.text())[1], timeout=10000
    )
    assert not gripper.status().object_held
    qtbot.waitUntil(lambda: (wiz.refresh(), not wiz.held_box.isVisible())[1], timeout=3000)


def test_stop_place_back_is_halted_by_stop_and_says_it_stopped_short(qtbot, open_window, tmp_path):
    win = open_window()
    wiz = stop_while_lifted(qtbot, win, tmp_path)
    type_value(qtbot, wiz.speed, "0.01")  # place back moves slowly: time to press STOP
    gripper = win.ctx.rig.gripper
    click(qtbot, wiz.place_back_button)
    click(qtbot, wiz.confirm_yes)
    arm = win.ctx.rig.arm
    qtbot.waitUntil(lambda: arm.state().moving, timeout=5000)
    qtbot.mousePress(wiz.stop_button, LEFT)
    qtbot.mouseRelease(wiz.stop_button, LEFT)
    qtbot.waitUntil(
        lambda: (wiz.refresh(), "before the target" in wiz.message.text())[1], timeout=10000
    )
    assert gripper.status().object_held, "the fingers opened although the arm stopped short"
    assert wiz.held_box.isVisible() and wiz.place_back_button.isEnabled()
