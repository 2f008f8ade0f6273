"""Render the main window offscreen on the simulated rig and save it as a PNG (for README).

QT_QPA_PLATFORM=offscreen python packaging/screenshot.py docs/screenshot.png
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main(out: str) -> int:
    """Calibrate, train a small model, run a wizard grasp, grab the window during HOLD."""
    from PySide6 import QtCore, QtWidgets

    from spectrogui.app import build_context
    from spectrogui.core.spectra.calibration_procedure import CalibrationStep
    from spectrogui.ui.main_window import MainWindow

    app = QtWidgets.QApplication.instance() or QtWidgets.QApplication([])

    def pump(seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            app.processEvents(QtCore.QEventLoop.ProcessEventsFlag.AllEvents, 20)
            time.sleep(0.005)

    def until(cond, timeout=15.0) -> None:
        end = time.monotonic() + timeout
        while not cond() and time.monotonic() < end:
            pump(0.05)

    with tempfile.TemporaryDirectory() as home:
        ctx = build_context(home=home)
        win = MainWindow(ctx)
        win.resize(1600, 1000)
        win.show()
        win.start()
        pump(1.0)
        panel = win.calibration_panel
        panel.start()
        panel.record()
        until(lambda: ctx.calibration.step is CalibrationStep.WHITE_PROMPT)
        panel.record()
        until(lambda: ctx.calibration.step is CalibrationStep.DONE)
        # A small model of all 32 classes, live, and a plan's first grasp under way.
        from spectrogui.core.model.synthetic import make_sim_dataset
        from spectrogui.core.model.training import TrainingConfig, train

        result = train(
            make_sim_dataset(1920, trials_per_class=3, seed=1),
            TrainingConfig(models=("logistic",), components=(8,), folds=3),
        )
        ctx.live.set_model(result.model)
        ctx.settings["sequence.speed_m_s"].set(0.25)
        ctx.settings["sequence.hold_s"].set(3.0)
        wiz = win.wizard
        for cid in ("green apple/real", "green apple/fake", "kiwi/real"):
            wiz.editor.set_checked(cid)
        wiz.editor.repeats.setValue(5)
        wiz.session_path.setText(str(Path(home) / "demo.sgsession"))
        wiz.begin()
        wiz.run.confirm_first_motion()
        wiz.start_trial()
        until(lambda: wiz.run.sequence.phase == "HOLD", timeout=60.0)
        win.docks["live"].raise_()
        pump(1.5)
        Path(out).parent.mkdir(parents=True, exist_ok=True)
        win.grab().save(out)
        win.close()
    print(f"saved {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else "docs/screenshot.png"))
