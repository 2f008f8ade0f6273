"""The grasp-sequence wizard: plan, waypoints, and one labelled grasp after another."""

from spectrogui.ui.wizard.plan_editor import PlanEditor
from spectrogui.ui.wizard.plan_table import PlanTable
from spectrogui.ui.wizard.waypoints_panel import WaypointsPanel
from spectrogui.ui.wizard.wizard_panel import WizardPanel

__all__ = ["PlanEditor", "PlanTable", "WaypointsPanel", "WizardPanel"]
