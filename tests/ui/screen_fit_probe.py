"""Run under a real X server: open the main window, report its fit in each workspace, save
a screenshot of each.

``python screen_fit_probe.py HOME OUTDIR`` shows the main window of the simulated rig
maximized on the screen and, for each workspace (Collect, Review, Train, Demo, chosen by a
click on its button), waits for it to settle and records the screen's geometry, the
window's minimum size and frame and STOP's global rectangle; the screen goes to
``OUTDIR/<workspace>.png``. Prints one JSON line ``{workspace: report}``.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from PySide6 import QtCore, QtTest, QtWidgets

SETTLE_MS = 900


def main(home: str, out: str) -> None:
    app = QtWidgets.QApplication.instance() or QtWidgets.QApplication([])
    from spectrogui.app import build_context
    from spectrogui.ui.main_window import MainWindow
    from spectrogui.ui.workspaces import WORKSPACES

    win = MainWindow(build_context(home=home))
    win.show()
    win.start()
    # A window manager would maximize it; without one the probe does (no WM under Xvfb).
    win.setGeometry(win.screen().availableGeometry())
    reports: dict = {}
    todo = [w.key for w in WORKSPACES]
    Path(out).mkdir(parents=True, exist_ok=True)

    def measure(key: str) -> None:
        screen = win.screen().geometry()
        stop = win.wizard.stop_button
        top_left = stop.mapToGlobal(QtCore.QPoint(0, 0))
        minimum = win.minimumSizeHint().expandedTo(win.minimumSize())
        reports[key] = dict(
            screen=[screen.x(), screen.y(), screen.width(), screen.height()],
            minimum=[minimum.width(), minimum.height()],
            window=[win.x(), win.y(), win.width(), win.height()],
            stop=[top_left.x(), top_left.y(), stop.width(), stop.height()],
            stop_visible=stop.isVisible(),
            stop_enabled=stop.isEnabled(),
            checked=win.workspaces.button(key).isChecked(),
            shown=sorted(k for k, d in win.docks.items() if d.isVisible()),
        )
        win.screen().grabWindow(0).save(str(Path(out) / f"{key}.png"))

    def step() -> None:
        key = todo.pop(0)
        QtTest.QTest.mouseClick(win.workspaces.button(key), QtCore.Qt.MouseButton.LeftButton)

        def done() -> None:
            measure(key)
            if todo:
                step()
            else:
                win.close()
                app.quit()

        QtCore.QTimer.singleShot(SETTLE_MS, done)

    QtCore.QTimer.singleShot(1500, step)
    app.exec()
    print(json.dumps(reports), flush=True)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
