"""The Recording pane warns, in its banner, while the session's disk runs low (the free-space
probe is faked: the disk "fills" and "empties" on the test's word), and the warning goes once
space is back."""

from __future__ import annotations

import time

from PySide6 import QtCore, QtWidgets

from spectrogui.core.session.disk_space import FreeSpaceMonitor

from .conftest import wait_new_spectra

MB = 1_000_000
GB = 1000 * MB


def test_the_recording_pane_shows_a_low_disk_banner_and_drops_it_when_space_is_back(
    qtbot, open_window, tmp_path, monkeypatch
):
    disk = {"free": 600 * MB, "filling_since": None}

    def probe(_monitor):  # what statvfs says: 3 MB less each second while the disk fills
        since = disk["filling_since"]
        filled = 0 if since is None else int(3 * MB * (time.monotonic() - since))
        return disk["free"] - filled, 100 * GB

    monkeypatch.setattr(FreeSpaceMonitor, "_statvfs", probe)
    path = tmp_path / "low.sgsession"
    monkeypatch.setattr(QtWidgets.QFileDialog, "getSaveFileName", lambda *a, **k: (str(path), ""))
    win = open_window()
    wait_new_spectra(qtbot, win, 2)
    panel = win.recording_panel
    qtbot.mouseClick(panel.new_button, QtCore.Qt.MouseButton.LeftButton)  # "Record to…"
    qtbot.waitUntil(lambda: "spectra written" in panel.stats_label.text(), timeout=20000)
    assert "nearly full" not in panel.stats_label.text()

    disk["filling_since"] = time.monotonic()  # 3 MB/s: some 3 minutes of recording left
    qtbot.waitUntil(lambda: "nearly full" in panel.stats_label.text(), timeout=20000)
    banner = panel.stats_label.text()
    assert "MB free, about" in banner and "min of recording left" in banner
    assert "record elsewhere" in banner
    assert panel.stop_button.isEnabled()  # a warning: recording goes on

    disk.update(free=50 * GB, filling_since=None)  # space freed
    qtbot.waitUntil(lambda: "nearly full" not in panel.stats_label.text(), timeout=20000)
    assert "spectra written" in panel.stats_label.text()
    qtbot.mouseClick(panel.stop_button, QtCore.Qt.MouseButton.LeftButton)
    qtbot.waitUntil(lambda: not win.ctx.recording.stopping, timeout=20000)
