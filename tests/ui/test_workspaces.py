"""Workspaces: one click or Alt+1..4 arranges the main window for Collect, Review, Train or
Demo; the choice survives a restart and Reset layout restores the workspace."""

from __future__ import annotations

from PySide6 import QtCore, QtWidgets

from spectrogui.cli import main as cli_main

from .test_main_window import visible_tab_groups

LEFT = QtCore.Qt.MouseButton.LeftButton


def in_front(win, key: str) -> bool:
    """The pane ``key`` is on screen, not hidden and not behind another tab."""
    dock = win.docks[key]
    return dock.isVisible() and not dock.visibleRegion().isEmpty()


def ticked(win, key: str) -> bool:
    return win.docks[key].toggleViewAction().isChecked()


def click_workspace(qtbot, win, key: str) -> None:
    qtbot.mouseClick(win.workspaces.button(key), LEFT)
    qtbot.wait(120)  # the docks settle and the tall pane gets its height


def reset_layout(win) -> None:
    view = win.menuBar().actions()[1].menu()
    next(a for a in view.actions() if a.text() == "Reset layout").trigger()


def test_the_workspace_bar_offers_four_jobs_and_collect_shows_every_pane(qtbot, open_window):
    win = open_window()
    bar = win.workspaces
    assert [bar.button(k).text() for k in ("collect", "review", "train", "demo")] == [
        "Collect",
        "Review",
        "Train",
        "Demo",
    ]
    assert bar.button("collect").isChecked()
    assert all(ticked(win, k) for k in win.docks), "Collect shows every pane"
    assert in_front(win, "wizard") and in_front(win, "endoscope")
    assert bar.button("collect").isVisible() and win.wizard.stop_button.isVisible()


def test_review_by_a_click_shows_the_sessions_and_hides_the_cameras(qtbot, open_window):
    win = open_window()
    click_workspace(qtbot, win, "review")
    assert win.workspaces.button("review").isChecked()
    assert not win.workspaces.button("collect").isChecked()
    assert in_front(win, "sessions") and in_front(win, "labelling")
    for gone in ("scene", "endoscope", "wizard", "calibration", "live", "training"):
        assert not win.docks[gone].isVisible() and not ticked(win, gone), gone
    assert win.wizard.stop_button.isVisible(), "STOP stays in every workspace"


def test_alt_3_switches_to_train_with_the_training_tab_tall(qtbot, open_window):
    win = open_window()
    qtbot.keyClick(win, QtCore.Qt.Key.Key_3, QtCore.Qt.KeyboardModifier.AltModifier)
    qtbot.waitUntil(lambda: win.workspaces.button("train").isChecked(), timeout=2000)
    qtbot.waitUntil(
        lambda: in_front(win, "training") and win.docks["training"].height() > 0.5 * win.height(),
        timeout=3000,
    )
    assert not win.docks["wizard"].isVisible()
    assert win.ctx.settings["window.workspace"].value == "train"


def test_demo_shows_the_live_pane_tall_with_a_bigger_banner_and_collect_undoes_it(
    qtbot, open_window
):
    win = open_window()
    banner = win.live_panel.banner
    normal = banner.font().pointSizeF()
    click_workspace(qtbot, win, "demo")
    qtbot.waitUntil(lambda: win.docks["live"].height() > 0.5 * win.height(), timeout=3000)
    assert in_front(win, "live") and in_front(win, "scene")
    assert banner.font().pointSizeF() >= 1.9 * normal
    assert not win.docks["recording"].isVisible()
    click_workspace(qtbot, win, "collect")
    assert banner.font().pointSizeF() == normal
    assert all(ticked(win, k) for k in win.docks)


def test_the_chosen_workspace_and_its_arrangement_survive_a_restart(qtbot, open_window):
    win = open_window()
    click_workspace(qtbot, win, "train")
    assert not win.spectrum_plot.isVisible(), "Train gives the spectrum's room to training"
    win.close()
    again = open_window()
    assert again.workspaces.button("train").isChecked()
    assert in_front(again, "training")
    assert not again.docks["wizard"].isVisible() and not again.docks["scene"].isVisible()
    assert not again.spectrum_plot.isVisible()
    normal = again.live_panel.banner.font().pointSizeF()
    click_workspace(qtbot, again, "demo")
    again.close()
    third = open_window()
    assert third.workspaces.button("demo").isChecked() and in_front(third, "live")
    assert third.spectrum_plot.isVisible()
    assert third.live_panel.banner.font().pointSizeF() >= 1.9 * normal, "the big banner too"


def test_reset_layout_brings_back_every_pane_of_the_workspace_docked(qtbot, open_window):
    win = open_window()
    click_workspace(qtbot, win, "review")
    win.docks["sessions"].close()
    win.docks["labelling"].setFloating(True)
    reset_layout(win)
    qtbot.wait(120)
    assert ticked(win, "sessions") and ticked(win, "labelling") and ticked(win, "recording")
    assert not win.docks["labelling"].isFloating()
    assert in_front(win, "sessions") and in_front(win, "labelling")
    assert win.workspaces.button("review").isChecked(), "Reset keeps the workspace"
    assert not win.docks["wizard"].isVisible(), "and does not pull in other jobs' panes"
    # Back in Collect, Reset layout leaves nothing unticked (the wizard included).
    click_workspace(qtbot, win, "collect")
    win.docks["wizard"].close()
    reset_layout(win)
    qtbot.wait(120)
    assert all(ticked(win, k) for k in win.docks), [k for k in win.docks if not ticked(win, k)]
    assert len(visible_tab_groups(win)) == 4, visible_tab_groups(win)


def test_the_sessions_pane_lists_the_folder_newest_first_and_opens_a_review(
    qtbot, open_window, tmp_path
):
    win = open_window()
    folder = tmp_path / "sessions"
    folder.mkdir()
    for name in ("older", "newer"):
        path = folder / f"{name}.sgsession"
        args = ["record", "--sim", "--seconds", "0.3", "--out", str(path), "--label", "kiwi/real"]
        assert cli_main(args) == 0
    win.ctx.settings["recording.folder"].set(str(folder))
    click_workspace(qtbot, win, "review")
    pane = win.session_list
    qtbot.mouseClick(pane.refresh_button, LEFT)
    rows = [pane.list.item(i).text().splitlines()[0] for i in range(pane.list.count())]
    assert rows == ["newer.sgsession", "older.sgsession"]
    assert "2 sessions in" in pane.folder_label.text()
    item = pane.list.item(1)
    rect = pane.list.visualItemRect(item)
    qtbot.mouseClick(pane.list.viewport(), LEFT, pos=rect.center())
    qtbot.mouseDClick(pane.list.viewport(), LEFT, pos=rect.center())

    def review_windows():
        return [
            w
            for w in QtWidgets.QApplication.topLevelWidgets()
            if type(w).__name__ == "ReviewWindow" and w.isVisible()
        ]

    qtbot.waitUntil(lambda: len(review_windows()) == 1, timeout=5000)
    shown = review_windows()[0]
    assert "older.sgsession" in shown.windowTitle()
    shown.close()
