"""Run under a real X server: open the main window, report its fit, save a screenshot.

``python screen_fit_probe.py HOME OUT.png`` shows the main window of the simulated rig
maximized on the screen, waits for it to settle and prints one JSON line: the screen's
available geometry, the window's minimum size and frame, and STOP's global rectangle.
"""

from __future__ import annotations

import json
import sys

from PySide6 import QtCore, QtWidgets


def main(home: str, out: str) -> None:
    app = QtWidgets.QApplication.instance() or QtWidgets.QApplication([])
    from spectrogui.app import build_context
    from spectrogui.ui.main_window import MainWindow

    win = MainWindow(build_context(home=home))
    win.show()
    win.start()
    # A window manager would maximize it; without one the probe does (no WM under Xvfb).
    win.setGeometry(win.screen().availableGeometry())
    report: dict = {}

    def measure() -> None:
        screen = win.screen().geometry()
        stop = win.wizard.stop_button
        top_left = stop.mapToGlobal(QtCore.QPoint(0, 0))
        minimum = win.minimumSizeHint().expandedTo(win.minimumSize())
        report.update(
            screen=[screen.x(), screen.y(), screen.width(), screen.height()],
            minimum=[minimum.width(), minimum.height()],
            window=[win.x(), win.y(), win.width(), win.height()],
            stop=[top_left.x(), top_left.y(), stop.width(), stop.height()],
            stop_visible=stop.isVisible(),
            stop_enabled=stop.isEnabled(),
        )
        win.screen().grabWindow(0).save(out)
        win.close()
        app.quit()

    QtCore.QTimer.singleShot(1500, measure)
    app.exec()
    print(json.dumps(report), flush=True)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
