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
    # what the Train column says after a training run (its longest state)
    win.training_tab.status.setText(
        "Trained: best logistic with 4 NMF components, test accuracy 97.3% (779 training / "
        "261 test spectra, trial split). ECE 2.7%, unknown 0.0% of test spectra, "
        "confident-wrong 0.0% of decided held-out trials. model selection by single spectra "
        "and no 'unknown' outcome: a class has one trial in the training part, too few to "
        "hold one out. search: halving, 50 fits in 16 x 2 folds x 100, 6 x 2 folds x 200."
    )
    todo = [w.key for w in WORKSPACES]
    Path(out).mkdir(parents=True, exist_ok=True)

    def measure(key: str) -> None:
        screen = win.screen().geometry()
        stop = win.wizard.stop_button
        top_left = stop.mapToGlobal(QtCore.QPoint(0, 0))
        minimum = win.minimumSizeHint().expandedTo(win.minimumSize())
        train = win.training_tab.train_button
        train_at = train.mapToGlobal(QtCore.QPoint(0, 0))
        reports[key] = dict(
            screen=[screen.x(), screen.y(), screen.width(), screen.height()],
            minimum=[minimum.width(), minimum.height()],
            window=[win.x(), win.y(), win.width(), win.height()],
            stop=[top_left.x(), top_left.y(), stop.width(), stop.height()],
            stop_visible=stop.isVisible(),
            stop_enabled=stop.isEnabled(),
            checked=win.workspaces.button(key).isChecked(),
            train_button=[train_at.x(), train_at.y(), train.width(), train.height()],
            # not scrolled or cut away: the part of the button that is drawn is all of it
            train_button_whole=train.isVisible()
            and train.visibleRegion().boundingRect().size() == train.size(),
            # the tab bars drawn (empty ones are parked off-screen): one per group of panes
            tab_groups=[
                sorted(b.tabText(i) for i in range(b.count()))
                for b in win.findChildren(QtWidgets.QTabBar)
                if b.parent() is win and b.isVisible() and b.count()
            ],
            # fields drawn shorter than they can be (their text cut) in the training pane
            squeezed=[
                f"{type(w).__name__} {w.objectName()}".strip()
                for w in win.training_tab.findChildren(QtWidgets.QWidget)
                if isinstance(w, (QtWidgets.QAbstractSpinBox, QtWidgets.QComboBox))
                and w.isVisible()
                and w.height() < w.minimumSizeHint().height()
            ],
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
