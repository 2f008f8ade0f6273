"""Put the grasp wizard, the labelling panel and the waypoints into the main window."""

from __future__ import annotations

from PySide6 import QtCore, QtGui, QtWidgets

from spectrogui.core.acquisition.hub import ARM
from spectrogui.ui.labelling import LabellingPanel
from spectrogui.ui.wizard.waypoints_panel import WaypointsPanel
from spectrogui.ui.wizard.wizard_panel import WizardPanel

__all__ = ["install_wizard"]


def install_wizard(window, ctx) -> WizardPanel:
    """Add the wizard, labelling and waypoint docks and the Collect menu to ``window``
    (a :class:`~spectrogui.ui.main_window.MainWindow`); returns the wizard panel."""
    store = ctx.taxonomy
    wizard = WizardPanel(ctx.collection, ctx.settings, lambda: store.taxonomy)
    labelling = LabellingPanel(store)

    def arm_state():
        sample = ctx.hub.latest(ARM)
        return None if sample is None else sample.data

    waypoints = WaypointsPanel(ctx.waypoints, arm_state, ctx.manual)
    left = QtCore.Qt.DockWidgetArea.LeftDockWidgetArea
    right = QtCore.Qt.DockWidgetArea.RightDockWidgetArea
    window._add_dock("wizard", "Grasp wizard", wizard, left, tab_with="recording")
    window._add_dock("labelling", "Labelling", labelling, right, tab_with="endoscope")
    window._add_dock("waypoints", "Waypoints", waypoints, right, tab_with="labelling")

    labelling.changed.connect(wizard.apply_label_change)
    wizard.trialShown.connect(labelling.set_current)
    window._stop_keys = wizard.install_stop_keys(window)

    menu = window.menuBar().addMenu("&Grasp")
    begin = menu.addAction("Begin plan")
    begin.triggered.connect(wizard.begin)
    start = menu.addAction("Start trial")
    start.setShortcut(QtGui.QKeySequence("Ctrl+Return"))
    start.setShortcutContext(QtCore.Qt.ShortcutContext.WidgetShortcut)  # the panel owns it
    start.triggered.connect(wizard.start_trial)
    stop = menu.addAction("Stop the arm\tEsc / Space")
    stop.triggered.connect(wizard.stop)
    menu.addSeparator()
    pick = menu.addAction("Pick the class…")
    pick.setShortcut(QtGui.QKeySequence("Ctrl+L"))
    pick.triggered.connect(
        lambda: (
            window.docks["labelling"].show(),
            window.docks["labelling"].raise_(),
            labelling.picker.search.setFocus(),
            labelling.picker.search.selectAll(),
        )
    )
    view = next((a.menu() for a in window.menuBar().actions() if a.text() == "&View"), None)
    if isinstance(view, QtWidgets.QMenu):
        for key in ("wizard", "labelling", "waypoints"):
            view.addAction(window.docks[key].toggleViewAction())
    window.wizard_panel, window.labelling_panel, window.waypoints_panel = (
        wizard,
        labelling,
        waypoints,
    )
    return wizard
