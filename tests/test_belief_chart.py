"""The live panel in the main window on the simulated rig: load a model in the training tab,
use it live, run grasps; the belief bars move, end on the grasped object's class, and the
banner announces it."""

from __future__ import annotations

import numpy as np
import pytest
from PySide6 import QtCore, QtWidgets

from spectrogui.app import build_context
from spectrogui.core.grasp.sequence import GraspSequence, SequenceConfig
from spectrogui.core.model.model_file import save_model
from spectrogui.core.spectra.calibration_procedure import CalibrationStep
from spectrogui.core.taxonomy.classes import default_taxonomy
from tests.conftest import LIVE_CLASSES

CLASSES = list(LIVE_CLASSES)
LEFT = QtCore.Qt.MouseButton.LeftButton


@pytest.fixture(scope="module")
def model_file(tmp_path_factory, live_model):
    path = tmp_path_factory.mktemp("model") / "live.sgmodel"
    save_model(live_model, path)
    return path


@pytest.fixture
def window(qtbot, app_home):
    from spectrogui.ui.main_window import MainWindow

    ctx = build_context(home=app_home)
    win = MainWindow(ctx)
    qtbot.addWidget(win)
    win.show()
    win.activateWindow()
    qtbot.waitUntil(lambda: QtWidgets.QApplication.activeWindow() is win, timeout=3000)
    win.start()
    seqs = []
    yield win, seqs
    for seq in seqs:
        seq.close()
    win.close()


def calibrate(qtbot, win) -> None:
    panel = win.calibration_panel
    qtbot.mouseClick(panel.start_button, LEFT)
    qtbot.mouseClick(panel.record_button, LEFT)
    # Click when a person could: the button says "Record white" and is enabled (the pane
    # redraws on its display tick, a moment after the flow reached the white prompt).
    qtbot.waitUntil(
        lambda: (
            panel.flow.step is CalibrationStep.WHITE_PROMPT
            and panel.record_button.isEnabled()
            and panel.record_button.text() == "Record white"
        ),
        timeout=10000,
    )
    qtbot.mouseClick(panel.record_button, LEFT)
    qtbot.waitUntil(lambda: panel.flow.step is CalibrationStep.DONE, timeout=10000)


def test_belief_bars_follow_a_grasp_and_the_banner_names_the_object(
    qtbot, monkeypatch, tmp_path, window, model_file
):
    win, seqs = window
    ctx = win.ctx
    tax = default_taxonomy()
    panel = win.live_panel
    chart = panel.chart
    calibrate(qtbot, win)
    ctx.world.place(None)
    ctx.world.tcp_pose = ctx.world.HOME

    # Training tab (Ctrl+Shift+T): load the model file and use it for live classification.
    qtbot.keyClick(
        win,
        QtCore.Qt.Key.Key_T,
        QtCore.Qt.KeyboardModifier.ControlModifier | QtCore.Qt.KeyboardModifier.ShiftModifier,
    )
    qtbot.waitUntil(lambda: not win.docks["training"].visibleRegion().isEmpty(), timeout=3000)
    monkeypatch.setattr(
        QtWidgets.QFileDialog,
        "getOpenFileName",
        staticmethod(lambda *a, **k: (str(model_file), "")),
    )
    qtbot.mouseClick(win.training_tab.model_box.load_button, LEFT)
    qtbot.mouseClick(win.training_tab.model_box.use_button, LEFT)
    qtbot.waitUntil(lambda: "Model:" in panel.model_label.text(), timeout=3000)
    assert not win.docks["live"].visibleRegion().isEmpty(), "the live panel comes to the front"
    assert len(chart.classes) == len(CLASSES)
    assert chart.top_class() is None  # nothing believed before a grasp
    qtbot.waitUntil(lambda: "Waiting for an object" in panel.state_label.text(), timeout=5000)

    # Record into a session so the grasp is a trial (the engine resets at its start).
    ctx.recording.start(tmp_path / "demo.sgsession")
    seq = GraspSequence(
        ctx.rig.arm,
        ctx.rig.gripper,
        recorder=ctx.recording.recorder,
        hub=ctx.hub,
        config=SequenceConfig(speed_m_s=1.0, grip_speed=0.3, hold_s=0.3),
    )
    seqs.append(seq)
    for label in ("banana/fake", "green apple/real"):
        ctx.world.place(label)
        heights = set()
        seq.start(label)

        def ended():
            heights.add(tuple(np.round(chart.heights, 3)))
            return seq.result is not None and not seq.running

        qtbot.waitUntil(ended, timeout=40000)
        assert seq.result.status == "completed"
        qtbot.waitUntil(lambda: panel.banner.decision == label, timeout=5000)
        # the bars moved (from nothing, or from the last object, to this one)
        assert len(heights) >= 2, heights
        assert chart.top_class() == label
        assert chart.belief_of()[label] >= 0.95
        assert tax.display_name(label) in panel.banner.text()
        assert "%" in panel.banner.text()
    # the history shows the top classes from the trial start, the latency is on screen
    assert panel.history.lines and "green apple/real" in panel.history.lines
    assert "Latency p50" in panel.latency_label.text()
    assert " ms" in panel.latency_label.text()
    # redraws only when something changed: fewer than one per timer tick
    snap = ctx.live.snapshot()
    assert snap.decision == "green apple/real"
    before = panel.redraws
    ctx.world.place(None)
    ctx.world.tcp_pose = ctx.world.HOME
    qtbot.wait(300)
    qtbot.waitUntil(lambda: ctx.live.snapshot().out_of_view > snap.out_of_view, timeout=3000)
    after = panel.redraws
    qtbot.wait(500)
    assert panel.redraws - after <= 2, "redrawn although nothing changed"
    assert after - before < 30
    # the decision stays on screen until the next trial; "New trial" clears it
    assert panel.banner.decision == "green apple/real"
    qtbot.mouseClick(panel.reset_button, LEFT)
    qtbot.waitUntil(lambda: panel.banner.decision is None, timeout=2000)
    assert chart.top_class() is None
    # kappa is a persistent setting on the panel, applied to the engine and the chart
    panel.kappa.setFocus()
    panel.kappa.selectAll()
    qtbot.keyClicks(panel.kappa.lineEdit(), "0.9")
    qtbot.keyClick(panel.kappa.lineEdit(), QtCore.Qt.Key.Key_Return)
    assert ctx.settings["live.kappa"].value == pytest.approx(0.9)
    assert ctx.live.kappa == pytest.approx(0.9)
    qtbot.waitUntil(lambda: abs(chart.kappa_line.value() - 0.9) < 1e-9, timeout=2000)
