"""The demo workspace: ``spectrogui --rig replay:SESSION --model MODEL --demo`` opens with
the model classifying the replayed spectra and the live belief chart and banner large."""

from __future__ import annotations

from PySide6 import QtCore

from spectrogui.core.model.model_file import save_model

from ..test_live_classification import model  # noqa: F401  (fixture)


def test_demo_workspace_replays_with_the_model_loaded_and_the_live_panel_large(
    qtbot,
    open_window,
    tmp_path,
    model,  # noqa: F811
):
    from spectrogui.cli import main  # the --record path makes a short session to replay

    src = tmp_path / "src.sgsession"
    assert (
        main(["record", "--sim", "--seconds", "1", "--out", str(src), "--label", "banana/real"])
        == 0
    )
    save_model(model, tmp_path / "m.sgmodel")
    win = open_window(
        rig=f"replay:{src}", replay_loop=True, model_path=tmp_path / "m.sgmodel", demo=True
    )
    assert win.windowTitle() == "SpectroGUI — replay: src.sgsession"
    assert win.workspaces.button("demo").isChecked()
    dock = win.docks["live"]
    qtbot.waitUntil(lambda: dock.isVisible() and dock.height() > 0.3 * win.height(), timeout=5000)
    assert win.ctx.live.model is not None
    assert win.ctx.rig.spectrometer.identity.backend == "replay"
    qtbot.waitUntil(
        lambda: win.ctx.live.snapshot().state in ("classifying", "decided"), timeout=15000
    )
    panel = win.live_panel
    big = panel.banner.font().pointSizeF()
    qtbot.waitUntil(lambda: panel.banner.text().startswith(("Classifying", "Banana")), timeout=5000)
    assert panel.chart.height() > 0.25 * win.height(), "the belief chart is big"
    assert not win.docks["wizard"].isVisible() and not win.docks["training"].isVisible()
    qtbot.mouseClick(win.workspaces.button("collect"), QtCore.Qt.MouseButton.LeftButton)
    assert panel.banner.font().pointSizeF() <= big / 1.9, "Demo's banner is twice Collect's"
