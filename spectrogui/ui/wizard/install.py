"""Put the grasp wizard, the labelling panel and the waypoints into the main window."""

from __future__ import annotations

from typing import NamedTuple

from PySide6 import QtCore, QtGui

from spectrogui.core.acquisition.hub import ARM
from spectrogui.ui.labelling import LabellingPanel
from spectrogui.ui.pane_host import DockArea, PaneHost
from spectrogui.ui.wizard.waypoints_panel import WaypointsPanel
from spectrogui.ui.wizard.wizard_panel import WizardPanel

__all__ = ["install_wizard", "WizardPanes", "STOP_KEYS"]

#: Keys that stop the arm anywhere in the main window (text fields keep Space).
STOP_KEYS = ("Esc", "Space")


class WizardPanes(NamedTuple):
    """The panes :func:`install_wizard` added."""

    wizard: WizardPanel
    labelling: LabellingPanel
    waypoints: WaypointsPanel


def install_wizard(window: PaneHost, ctx) -> WizardPanes:
    """Add the wizard, labelling and waypoint docks, the Grasp menu and the Stop keys to
    ``window`` (a :class:`~spectrogui.ui.main_window.MainWindow`, through its public
    ``add_dock`` / ``menu`` / ``add_stop_key``); returns the panes."""
    store = ctx.taxonomy
    wizard = WizardPanel(
        ctx.collection, ctx.settings, lambda: store.taxonomy, manual=getattr(ctx, "manual", None)
    )
    labelling = LabellingPanel(store)

    def arm_state():
        sample = ctx.hub.latest(ARM)
        return None if sample is None else sample.data

    waypoints = WaypointsPanel(ctx.waypoints, arm_state, ctx.manual)
    window.add_dock("wizard", "Grasp wizard", wizard, DockArea.LEFT, tab_with="recording")
    window.add_dock("labelling", "Labelling", labelling, DockArea.RIGHT, tab_with="endoscope")
    window.add_dock("waypoints", "Waypoints", waypoints, DockArea.RIGHT, tab_with="labelling")

    labelling.changed.connect(wizard.apply_label_change)
    wizard.trialShown.connect(labelling.set_current)
    window.add_stop_button(wizard.stop_button)  # out of the dock: never scrolled away
    for key in STOP_KEYS:
        window.add_stop_key(key, wizard.stop)
    window.add_shutdown_hook(wizard.shutdown)
    window.add_quit_check(wizard.quit_question)

    menu = window.menu("Grasp")
    begin = menu.addAction("Begin plan")
    begin.triggered.connect(lambda: wizard.begin())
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
    return WizardPanes(wizard, labelling, waypoints)
