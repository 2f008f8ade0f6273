"""The main window's title names the rig it drives."""

from __future__ import annotations

from types import SimpleNamespace

from spectrogui.ui.window_title import window_title


def test_the_simulated_rig_window_says_so_in_its_title(qtbot, open_window):
    win = open_window()
    assert win.windowTitle() == "SpectroGUI — simulated rig"


def test_a_rig_file_is_named_by_its_rig_name_and_file_name():
    rig = SimpleNamespace(name="UR3e bench", config=SimpleNamespace(path="/lab/rigs/bench.toml"))
    assert window_title(rig) == "SpectroGUI — UR3e bench (bench.toml)"


def test_a_replay_names_the_session_file_and_the_emulated_rig_its_kind():
    replay = SimpleNamespace(name="replay of day1.sgsession", config=None)
    assert window_title(replay) == "SpectroGUI — replay: day1.sgsession"
    assert window_title(SimpleNamespace(name="emulated rig")) == "SpectroGUI — emulated rig"
