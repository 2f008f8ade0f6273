"""Fixtures that open the real main window on the simulated rig."""

from __future__ import annotations

import numpy as np
import pytest
from PySide6 import QtWidgets

from spectrogui.app import build_context


@pytest.fixture
def open_window(qtbot, app_home):
    """Factory: ``open_window()`` shows and starts a MainWindow on the sim rig in app_home."""
    from spectrogui.ui.main_window import MainWindow

    windows = []

    def factory(**kw):
        ctx = build_context(home=app_home, **kw)
        win = MainWindow(ctx)
        qtbot.addWidget(win)
        win.show()
        win.activateWindow()  # keyboard shortcuts reach the active window only
        qtbot.waitUntil(lambda: QtWidgets.QApplication.activeWindow() is win, timeout=3000)
        win.start()
        windows.append(win)
        return win

    yield factory
    for win in windows:
        win.close()


def wait_new_spectra(qtbot, win, n: int = 3, timeout: int = 5000) -> None:
    """Wait until the plot has drawn ``n`` more spectra than now."""
    start = win._last_spectrum_seq
    qtbot.waitUntil(lambda: win._last_spectrum_seq >= start + n, timeout=timeout)


def shown_curve(win) -> np.ndarray:
    """The y data of the spectrum curve on screen."""
    _x, y = win.spectrum_plot.curve_item.getData()
    return np.asarray(y)
