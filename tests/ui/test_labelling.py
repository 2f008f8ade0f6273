"""The labelling panel and the waypoints panel, used from the keyboard and mouse."""

from __future__ import annotations

import numpy as np
from PySide6 import QtCore, QtGui, QtWidgets

from spectrogui.core.taxonomy.classes import load_taxonomy

LEFT = QtCore.Qt.MouseButton.LeftButton


def test_type_to_search_arrows_and_enter_pick_a_class_without_the_mouse(qtbot, open_window):
    win = open_window()
    panel = win.labelling_panel
    changes = []
    panel.changed.connect(lambda f, v: changes.append((f, v)))
    qtbot.waitUntil(lambda: QtWidgets.QApplication.activeWindow() is win, timeout=3000)
    qtbot.keyClick(win, QtCore.Qt.Key.Key_L, QtCore.Qt.KeyboardModifier.ControlModifier)
    assert panel.picker.search.hasFocus()
    qtbot.keyClicks(panel.picker.search, "gr")
    names = [panel.taxonomy.variety(v).name for v in panel.picker.visible_ids()]
    assert all("gr" in n.lower() for n in names)
    qtbot.keyClick(panel.picker.search, QtCore.Qt.Key.Key_Down)
    second = panel.picker.highlighted()
    qtbot.keyClick(panel.picker.search, QtCore.Qt.Key.Key_Return)
    expected = f"{second}/real"
    assert changes[-1] == ("label", expected)
    assert panel.current.text() == panel.taxonomy.display_name(expected)
    # Alt+K: the fake twin.
    qtbot.keyClick(panel, QtCore.Qt.Key.Key_K, QtCore.Qt.KeyboardModifier.AltModifier)
    assert changes[-1] == ("label", f"{second}/fake")
    panel.object_id.setFocus()
    qtbot.keyClicks(panel.object_id, "grape-3")
    qtbot.keyClick(panel.object_id, QtCore.Qt.Key.Key_Return)
    assert changes[-1] == ("object_id", "grape-3")


def test_taxonomy_edits_show_at_once_and_survive_a_restart(
    qtbot, open_window, app_home, monkeypatch
):
    win = open_window()
    panel = win.labelling_panel
    editor = panel.editor
    editor.name.setFocus()
    qtbot.keyClicks(editor.name, "Blood orange")
    qtbot.mouseClick(editor.add_button, LEFT)
    assert "Added Blood orange" in editor.message.text()
    assert "blood orange/real" in editor.message.text()
    qtbot.waitUntil(lambda: "blood orange" in panel.picker.visible_ids(), timeout=2000)
    # rename kiwi
    panel.picker.search.setText("kiwi")
    assert panel.picker.highlighted() == "kiwi"
    qtbot.keyClicks(editor.name, "Kiwifruit")
    qtbot.mouseClick(editor.rename_button, LEFT)
    monkeypatch.setattr(
        QtWidgets.QColorDialog, "getColor", staticmethod(lambda *a, **k: QtGui.QColor("#123456"))
    )
    qtbot.mouseClick(editor.colour_button, LEFT)
    assert "#123456" in editor.message.text()
    # a duplicate name is refused with the reason, nothing changes
    qtbot.keyClicks(editor.name, "Banana")
    qtbot.mouseClick(editor.add_button, LEFT)
    assert "repeats the id" in editor.message.text() or "repeats the name" in editor.message.text()
    saved = load_taxonomy(app_home / "taxonomy.toml")
    assert saved.display_name("kiwi/real") == "Kiwifruit (real)"
    assert saved.colour("kiwi/fake") == "#123456"
    assert "blood orange/fake" in saved
    assert len(saved) == 34
    win.close()
    win2 = open_window()
    assert win2.labelling_panel.taxonomy.display_name("kiwi/real") == "Kiwifruit (real)"
    assert win2.wizard.editor.taxonomy.display_name("blood orange/real") == "Blood orange (real)"
    # every other pane names classes with the edited taxonomy too
    combo = win2.recording_panel.label_combo
    assert combo.findData("blood orange/real") >= 0
    assert combo.itemText(combo.findData("kiwi/real")) == "Kiwifruit (real)"
    assert win2.training_tab.taxonomy.display_name("kiwi/fake") == "Kiwifruit (fake)"
    assert win2.live_panel.chart.taxonomy.colour("kiwi/fake") == "#123456"


def test_set_from_robot_after_a_jog_stores_the_pose_and_refuses_outside_the_workspace(
    qtbot, open_window, app_home, fast_sim
):
    win = open_window()
    wp = win.waypoints_panel
    book = win.ctx.waypoints
    home_before = book.pose("HOME")
    start = win.ctx.rig.arm.state().tcp_pose.copy()
    wp.step.setValue(20.0)
    qtbot.mouseClick(wp.findChild(QtWidgets.QPushButton, "jog_Zp"), LEFT)
    qtbot.waitUntil(
        lambda: (
            win.ctx.rig.arm.state().tcp_pose[2] > start[2] + 0.019
            and not win.ctx.rig.arm.state().moving
        ),
        timeout=10000,
    )
    qtbot.waitUntil(
        lambda: (
            win.ctx.hub.latest("arm") is not None
            and abs(win.ctx.hub.latest("arm").data.tcp_pose[2] - start[2] - 0.02) < 1e-3
            and not win.ctx.hub.latest("arm").data.moving
        ),
        timeout=5000,
    )
    qtbot.mouseClick(wp.set_buttons["HOME"], LEFT)
    assert "HOME set to" in wp.message.text(), wp.message.text()
    assert np.isclose(book.pose("HOME")[2], start[2] + 0.02, atol=1e-3)
    assert f"z {(start[2] + 0.02) * 1000:.1f}" in wp.value_text("HOME")
    assert not np.allclose(book.pose("HOME"), home_before)
    # outside the workspace box: refused, the old pose kept
    wp.step.setValue(100.0)
    for _ in range(3):  # the simulated rig's box ends at z = 0.32 m
        qtbot.mouseClick(wp.findChild(QtWidgets.QPushButton, "jog_Zp"), LEFT)
    qtbot.waitUntil(
        lambda: (
            win.ctx.hub.latest("arm").data.tcp_pose[2] > 0.32
            and not win.ctx.hub.latest("arm").data.moving
        ),
        timeout=20000,
    )
    kept = book.pose("GRASP")
    qtbot.mouseClick(wp.set_buttons["GRASP"], LEFT)
    assert "refused" in wp.message.text() and "z" in wp.message.text(), wp.message.text()
    assert np.allclose(book.pose("GRASP"), kept)
    win.close()
    win2 = open_window()
    assert np.isclose(win2.ctx.waypoints.pose("HOME")[2], start[2] + 0.02, atol=1e-3)


def test_go_to_asks_before_the_arm_moves_then_says_arrived(qtbot, open_window):
    win = open_window()
    wp = win.waypoints_panel
    arm = win.ctx.rig.arm
    start = arm.state().tcp_pose.copy()
    target = win.ctx.waypoints.pose("PRE_GRASP")
    assert np.linalg.norm(start[:3] - target[:3]) > 0.01, "the arm starts elsewhere"
    qtbot.mouseClick(wp.go_buttons["PRE_GRASP"], LEFT)
    assert wp.confirm_box.isVisible(), "Go to moved without asking"
    assert "PRE-GRASP" in wp.confirm_text.text() and "workspace" in wp.confirm_text.text()
    qtbot.wait(200)
    assert np.allclose(arm.state().tcp_pose, start), "the arm moved before the confirmation"
    qtbot.mouseClick(wp.confirm_no, LEFT)  # Cancel: nothing moves
    assert not wp.confirm_box.isVisible()
    qtbot.wait(200)
    assert np.allclose(arm.state().tcp_pose, start)
    qtbot.mouseClick(wp.go_buttons["PRE_GRASP"], LEFT)
    qtbot.mouseClick(wp.confirm_yes, LEFT)
    assert "Moving to PRE-GRASP" in wp.message.text()
    qtbot.waitUntil(lambda: "Arrived at PRE-GRASP." in wp.message.text(), timeout=20000)
    assert np.linalg.norm(arm.state().tcp_pose[:3] - target[:3]) < 2e-3


def test_go_to_halted_by_stop_says_it_stopped_short(qtbot, open_window):
    win = open_window()
    wp = win.waypoints_panel
    arm = win.ctx.rig.arm
    qtbot.mouseClick(wp.go_buttons["HOME"], LEFT)  # the simulated arm starts at GRASP
    qtbot.mouseClick(wp.confirm_yes, LEFT)
    qtbot.waitUntil(lambda: arm.state().moving, timeout=5000)
    qtbot.mousePress(win.wizard.stop_button, LEFT)
    qtbot.mouseRelease(win.wizard.stop_button, LEFT)
    qtbot.waitUntil(lambda: "before the target" in wp.message.text(), timeout=10000)
    assert "Arrived" not in wp.message.text()
