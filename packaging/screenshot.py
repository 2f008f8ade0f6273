"""Take the user guide's screenshots on the simulated rig at 1366x768 (``make screenshot``).

``python packaging/screenshot.py [OUTDIR]`` (default ``docs/guide``) runs a technician's
short day in one app: calibrate, collect a 2x2 plan, review and relabel, train on the
session, a live demo. It saves ``1-calibrate.png`` .. ``5-demo.png`` in OUTDIR and the
collect picture as ``docs/screenshot.png`` for the README. With Xvfb installed it runs on a
private 1366x768 X server (the xcb platform: what a person sees, dialogs included);
without, offscreen. PNGs are stored with a 256-colour palette to stay small.
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
SCREEN = (1366, 768)
_CHILD = "SPECTROGUI_SCREENSHOT_CHILD"


def _under_xvfb(argv: list[str]) -> int | None:
    """Re-run this script on a private Xvfb screen; None when Xvfb is missing."""
    from tests import xvfb

    if not xvfb.available() or (started := xvfb.start(*SCREEN)) is None:
        return None
    server, display = started
    env = {**xvfb.environment(display), _CHILD: "1"}
    try:
        return subprocess.run([sys.executable, __file__, *argv], env=env).returncode
    finally:
        server.terminate()
        server.wait(timeout=30)


def _save(image, path: Path) -> int:
    """Write ``image`` (QImage) as a palette PNG; returns its size in bytes."""
    from PySide6 import QtCore, QtGui

    small = image.convertToFormat(
        QtGui.QImage.Format.Format_Indexed8, QtCore.Qt.ImageConversionFlag.ThresholdDither
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    if not small.save(str(path), "PNG", 0):  # 0: smallest file
        raise OSError(f"could not write {path}")
    return path.stat().st_size


def take(out: Path) -> int:
    """Drive the app through the guide's five steps, saving a picture of each."""
    from PySide6 import QtCore, QtGui, QtTest, QtWidgets

    from spectrogui.app import build_context
    from spectrogui.core.spectra.calibration_procedure import CalibrationStep
    from spectrogui.ui.main_window import MainWindow
    from spectrogui.ui.review import open_review

    app = QtWidgets.QApplication.instance() or QtWidgets.QApplication([])
    real_screen = QtGui.QGuiApplication.platformName() == "xcb"

    def pump(seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            app.processEvents(QtCore.QEventLoop.ProcessEventsFlag.AllEvents, 20)
            time.sleep(0.005)

    def until(cond, what: str, timeout: float = 30.0) -> None:
        end = time.monotonic() + timeout
        while not cond():
            if time.monotonic() > end:
                raise TimeoutError(f"screenshot: gave up waiting for {what}")
            pump(0.05)

    def shot(name: str, window: QtWidgets.QWidget, *over: QtWidgets.QWidget) -> None:
        pump(0.8)  # plots and cameras catch up
        if real_screen:
            image = window.screen().grabWindow(0).toImage()
        else:  # offscreen: the window, with its dialogs painted where they are
            image = window.grab().toImage()
            painter = QtGui.QPainter(image)
            for widget in over:  # a dialog: centred over the window, as Qt places it
                pixmap = widget.grab()
                corner = QtCore.QPoint(
                    (image.width() - pixmap.width()) // 2, (image.height() - pixmap.height()) // 2
                )
                painter.drawPixmap(corner, pixmap)
            painter.end()
        size = _save(image, out / f"{name}.png")
        print(f"saved {out / name}.png ({size // 1024} KB)", flush=True)

    def place(window: QtWidgets.QWidget) -> None:
        screen = QtGui.QGuiApplication.primaryScreen()
        area = screen.availableGeometry() if real_screen else QtCore.QRect(0, 0, *SCREEN)
        window.setGeometry(area)  # what a window manager's maximize does

    with tempfile.TemporaryDirectory() as home:
        ctx = build_context(home=home)
        ctx.settings["sequence.speed_m_s"].set(0.5)
        ctx.settings["sequence.hold_s"].set(2.0)
        ctx.settings["sequence.grip_speed"].set(1.0)
        win = MainWindow(ctx)
        win.show()
        place(win)
        win.start()
        pump(1.5)

        # 1. Calibrate: the dark reference taken, the white one asked for.
        win.workspaces.switch("collect")
        panel = win.calibration_panel
        win.docks["calibration"].raise_()
        panel.start()
        panel.record()
        until(lambda: ctx.calibration.step is CalibrationStep.WHITE_PROMPT, "the white prompt")
        pump(1.0)
        shot("1-calibrate", win)
        panel.record()
        until(lambda: ctx.calibration.step is CalibrationStep.DONE, "calibration")

        # 2. Collect a plan: a small model classifies live while the wizard grasps.
        from spectrogui.core.model.synthetic import make_sim_dataset
        from spectrogui.core.model.training import TrainingConfig, train

        classes = ("green apple/real", "green apple/fake")
        result = train(
            make_sim_dataset(1920, trials_per_class=3, seed=1),
            TrainingConfig(models=("logistic",), components=(8,), folds=3),
        )
        ctx.live.set_model(result.model)
        session = Path(home) / "sessions" / "apples-day1.sgsession"
        wiz = win.wizard
        win.docks["wizard"].raise_()
        for cid in classes:
            wiz.editor.set_checked(cid)
        wiz.editor.repeats.setValue(2)
        wiz.session_path.setText(str(session))
        if not wiz.begin():
            raise RuntimeError(f"screenshot: the plan did not begin: {wiz.message.text()}")
        wiz.run.confirm_first_motion()
        wiz.start_trial()
        until(lambda: wiz.run.sequence.phase == "HOLD", "the first HOLD", 90)
        win.docks["live"].raise_()
        pump(1.0)
        shot("2-collect", win)

        def plan_done() -> bool:
            run = wiz.run
            if run is None or run.current is None:
                return True
            if not run.running and wiz.start_button.isEnabled():
                wiz.start_trial()
            return False

        until(plan_done, "the end of the plan", 240)
        pump(1.0)
        wiz.close_plan()

        # 3. Review and relabel: the session's trials, the relabel dialog on the second.
        win.workspaces.switch("review")
        review = open_review(session, home=home, taxonomy=ctx.current_taxonomy())
        place(review)
        until(lambda: len(review.trial_list.model.trials) >= 2, "the review's trials", 60)
        review.trial_list.select_trial(review.trial_list.model.trials[1].id)
        pump(1.5)
        review.open_relabel_dialog()
        until(lambda: getattr(review, "relabel_dialog", None) is not None, "the relabel dialog")
        dialog = review.relabel_dialog
        QtTest.QTest.keyClicks(dialog.search, "green apple fake")
        QtTest.QTest.keyClicks(dialog.reason, "the fake apple was on the table")
        pump(0.5)
        shot("3-review", review, dialog)
        dialog.reject()
        review.close()
        pump(0.5)

        # 4. Train on the session: a quick logistic sweep, results and confusion shown.
        win.workspaces.switch("train")
        tab = win.training_tab
        settings = tab.settings
        from spectrogui.ui.training.settings import MODEL_NAMES

        for name, _label in MODEL_NAMES:
            settings[f"model.{name}"].set(name == "logistic")
        settings["components_min"].set(4)
        settings["components_max"].set(6)
        settings["folds"].set(3)
        # Fewer candidates than the tab's search (one preprocessing, two NMF sizes): the
        # same screens in a minute on a busy machine.
        full_config = tab.config
        tab.config = lambda: dataclasses.replace(
            full_config(),
            preprocessings=("mean",),
            components=(4, 6),
            baselines=False,
            nmf_max_rows=400,
            search_max_rows=400,
            measure_latency=False,
        )
        tab.data.add_file(session)
        until(lambda: not tab.data.loading and tab.data.paths(), "the session to load", 60)
        tab.start_training()
        t0 = time.monotonic()
        until(lambda: tab.result is not None, "training", 900)
        print(f"trained in {time.monotonic() - t0:.0f} s: {tab.status.text()}", flush=True)
        shot("4-train", win)

        # 5. Live demo: the new model decides on a real apple, big banner and belief.
        ctx.live.set_model(tab.result.model)
        win.workspaces.switch("demo")
        demo_session = Path(home) / "sessions" / "demo.sgsession"
        wiz.editor.set_checked(classes[1], False)  # one real apple
        wiz.editor.repeats.setValue(1)
        wiz.session_path.setText(str(demo_session))
        if not wiz.begin():
            raise RuntimeError(f"screenshot: the demo did not begin: {wiz.message.text()}")
        wiz.run.confirm_first_motion()
        wiz.start_trial()
        until(lambda: wiz.run.sequence.phase == "HOLD", "the demo's HOLD", 90)
        try:
            until(lambda: ctx.live.snapshot().decision is not None, "a live decision", 30)
        except TimeoutError:
            snap = ctx.live.snapshot()
            raise TimeoutError(
                f"screenshot: no live decision in 30 s: {snap.state}, {snap.message!r}, "
                f"{snap.processed} classified, {snap.out_of_view} out of view"
            ) from None
        shot("5-demo", win)
        win.close()
    shutil.copyfile(out / "2-collect.png", ROOT / "docs" / "screenshot.png")
    return 0


def main(argv: list[str]) -> int:
    out = Path(argv[0] if argv else ROOT / "docs" / "guide").resolve()
    if not os.environ.get(_CHILD):
        code = _under_xvfb([str(out)])
        if code is not None:
            return code
        print("Xvfb not found (make test-deps installs it): taking the pictures offscreen.")
        os.environ["QT_QPA_PLATFORM"] = "offscreen"
    try:
        return take(out)
    finally:
        _quit_on_error()


def _quit_on_error() -> None:
    """An error above leaves the rig's threads running: close the windows, so they stop."""
    from PySide6 import QtWidgets

    app = QtWidgets.QApplication.instance()
    for window in app.topLevelWidgets() if app is not None else []:
        window.close()


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
