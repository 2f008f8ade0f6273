"""Live classification on screen: the belief over every class as bars grouped by variety,
the decision banner, the belief history and the live-path latency, pulled from
:class:`spectrogui.core.model.live_engine.LiveClassification`."""

from __future__ import annotations

from spectrogui.ui.live.belief_chart import BeliefChart
from spectrogui.ui.live.belief_history import BeliefHistory
from spectrogui.ui.live.decision_banner import DecisionBanner
from spectrogui.ui.live.install import install_training_and_live
from spectrogui.ui.live.live_panel import LivePanel

__all__ = [
    "BeliefChart",
    "BeliefHistory",
    "DecisionBanner",
    "LivePanel",
    "install_training_and_live",
]
