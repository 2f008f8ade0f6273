"""The live panel says why it is not classifying, and its decision ends when the object
leaves the fingers: the banner then shows it greyed as the last one, and the next object
grasped gets a belief of its own."""

from __future__ import annotations

from PySide6 import QtCore

from spectrogui.core.taxonomy.classes import default_taxonomy

from ..test_belief_chart import calibrate

Qt = QtCore.Qt
LEFT = Qt.MouseButton.LeftButton


def test_the_panel_says_why_it_waits_and_a_release_ends_the_decision(
    qtbot, open_window, live_model
):
    win = open_window()
    ctx, panel = win.ctx, win.live_panel
    world = ctx.world
    tax = default_taxonomy()
    qtbot.waitUntil(lambda: "No model" in panel.state_label.text(), timeout=5000)

    ctx.live.set_model(live_model)  # as "Use for live classification" does
    qtbot.waitUntil(lambda: "Calibrate first" in panel.state_label.text(), timeout=5000)
    assert "Calibrate first" in panel.banner.text()

    calibrate(qtbot, win)
    world.place(None)
    world.tcp_pose = world.HOME
    qtbot.mouseClick(panel.reset_button, LEFT)  # New trial: forget the white tile
    qtbot.waitUntil(lambda: "below the in-view level 0.1" in panel.state_label.text(), timeout=5000)

    # The empty probe reads ~0.01 above the covered one. A negative level (what CI once
    # showed) was a dark reference with light in it: a scan begun before Record counted.
    def shows_empty_level():
        assert "NIR level 0.0" in panel.latency_label.text(), panel.latency_label.text()

    qtbot.waitUntil(shows_empty_level, timeout=3000)
    assert "in view from 0.10" in panel.latency_label.text()

    # An object between the closed fingers is classified and decided.
    world.place("banana/real")
    world.tcp_pose = world.GRASP
    fingers = win.sim_panel.opening  # the simulated table's finger slider
    qtbot.keyClick(fingers, Qt.Key.Key_Home)  # close them on the object
    qtbot.waitUntil(lambda: ctx.rig.gripper.status().object_held, timeout=10000)
    qtbot.waitUntil(lambda: panel.banner.decision == "banana/real", timeout=10000)
    decided = panel.banner.text()
    assert decided.startswith(tax.display_name("banana/real")) and "%" in decided

    # The fingers open: the decision is the last object's, greyed, and nothing new counts.
    qtbot.keyClick(fingers, Qt.Key.Key_End)  # open them all the way
    qtbot.waitUntil(lambda: panel.banner.text().startswith("Last: Banana (real)"), timeout=15000)
    assert "#777777" in panel.banner.styleSheet()  # greyed
    assert "Object released" in panel.state_label.text()

    # Another object swapped in and grasped (no New trial pressed) gets its own decision.
    qtbot.waitUntil(lambda: ctx.rig.gripper.status().position_mm > 80, timeout=10000)
    world.place("kiwi/real")
    qtbot.keyClick(fingers, Qt.Key.Key_Home)
    qtbot.waitUntil(lambda: panel.banner.decision == "kiwi/real", timeout=10000)
    assert panel.banner.text().startswith(tax.display_name("kiwi/real"))
    assert not panel.banner.text().startswith("Last:")
