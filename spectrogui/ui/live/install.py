"""Adds the training tab and the live classification panel to the main window.

One call from :class:`~spectrogui.ui.main_window.MainWindow`'s constructor (after its
menus are built, before the layout is restored) keeps the window's own code free of both:
two tabbed docks at the bottom, a Classification menu (Ctrl+Shift+T training, Ctrl+Shift+L
live: Ctrl+T and Ctrl+L are taken by trials and the wizard), and their shutdown when the
window closes.
"""

from __future__ import annotations

from PySide6 import QtGui, QtWidgets

from spectrogui.ui.live.live_panel import LivePanel
from spectrogui.ui.live.restore import restore_training_and_live
from spectrogui.ui.pane_host import DockArea, PaneHost
from spectrogui.ui.training import TrainingTab

__all__ = ["install_training_and_live", "TRAINING_SHORTCUT", "LIVE_SHORTCUT"]

TRAINING_SHORTCUT = "Ctrl+Shift+T"
LIVE_SHORTCUT = "Ctrl+Shift+L"


def _show_dock(dock: QtWidgets.QDockWidget) -> None:
    dock.show()
    dock.raise_()
    pane = dock.widget()
    (pane.widget() if isinstance(pane, QtWidgets.QScrollArea) else pane).setFocus()


def install_training_and_live(win: PaneHost, ctx) -> tuple[TrainingTab, LivePanel | None]:
    """Give ``win`` (a MainWindow of ``ctx``) the training tab and, when ``ctx.live`` is
    set, the live panel; returns both (the panel None without ``ctx.live``)."""
    taxonomy = ctx.current_taxonomy()
    tab = TrainingTab(ctx.settings, taxonomy)
    engine = getattr(ctx, "live", None)
    panel = LivePanel(engine, taxonomy, ctx.settings) if engine is not None else None
    if panel is not None:
        win.add_dock("live", "Live classification", panel, DockArea.BOTTOM)
        win.add_dock("training", "Training", tab, DockArea.BOTTOM, tab_with="live")
    else:
        win.add_dock("training", "Training", tab, DockArea.BOTTOM)

    def use_live(model) -> None:
        try:
            engine.set_model(model)
        except Exception as err:  # the model cannot classify: say why, keep the old one
            tab.messages.show_message(f"This model cannot classify live spectra: {err}", True)
            return
        tab.messages.show_message(
            f"Live classification now uses {getattr(model, 'name', 'the model')}.", False
        )
        _show_dock(win.docks["live"])

    if panel is not None:
        tab.useForLive.connect(use_live)
    else:
        tab.model_box.use_button.setEnabled(False)
        tab.model_box.use_button.setToolTip("Live classification is not available here.")

    menu = win.menu("C&lassification")  # Alt+L: Alt+C is the Calibration menu's
    show_training = menu.addAction("Training")
    show_training.setShortcut(QtGui.QKeySequence(TRAINING_SHORTCUT))
    show_training.triggered.connect(lambda: _show_dock(win.docks["training"]))
    if panel is not None:
        show_live = menu.addAction("Live classification")
        show_live.setShortcut(QtGui.QKeySequence(LIVE_SHORTCUT))
        show_live.triggered.connect(lambda: _show_dock(win.docks["live"]))
        menu.addAction("New trial (reset the belief)").triggered.connect(lambda: engine.reset())
    restore_training_and_live(ctx, tab, panel)  # files and live model of the last run
    win.add_shutdown_hook(tab.shutdown)
    if panel is not None:
        win.add_shutdown_hook(panel.stop)
    return tab, panel
