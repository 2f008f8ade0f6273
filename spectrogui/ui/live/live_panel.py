"""The live classification panel: model, state and latency, the decision banner, the belief
bar chart and the belief history, pulled from :meth:`LiveClassification.snapshot` on a
~30 Hz timer and redrawn only when the snapshot changed."""

from __future__ import annotations

import math

from PySide6 import QtCore, QtWidgets

from spectrogui.core.model.live_engine import LiveClassification, LiveSnapshot
from spectrogui.core.settings import SettingsStore
from spectrogui.core.taxonomy.classes import Taxonomy
from spectrogui.ui.bindings import bind
from spectrogui.ui.live.belief_chart import BeliefChart
from spectrogui.ui.live.belief_history import BeliefHistory
from spectrogui.ui.live.decision_banner import DecisionBanner, FittingLabel
from spectrogui.ui.live.live_settings import apply_live_settings, live_settings

__all__ = ["LivePanel", "REFRESH_HZ", "latency_text"]

REFRESH_HZ = 30


def _ms(value: float) -> str:
    return "-" if value is None or not math.isfinite(value) else f"{value:.1f} ms"


def latency_text(snap: LiveSnapshot) -> str:
    """One line of live-path figures: latency p50/p99 (arrival to belief), compute p50,
    spectra classified, dropped and out of view, and the newest spectrum's NIR level
    against the in-view level (why nothing is classified)."""
    lat = snap.latency
    text = (
        f"Latency p50 {_ms(lat.p50_ms)}, p99 {_ms(lat.p99_ms)} (compute p50 "
        f"{_ms(lat.compute_p50_ms)}) · {snap.processed} classified, {snap.dropped} "
        f"dropped, {snap.out_of_view} out of view"
    )
    level, min_level = getattr(snap, "level", math.nan), getattr(snap, "min_level", math.nan)
    if math.isfinite(level) and math.isfinite(min_level):
        text += f" · NIR level {level:.2f} (in view from {min_level:.2f})"
    return text


class LivePanel(QtWidgets.QWidget):
    """Shows one :class:`LiveClassification`. ``redraws`` counts redraws (a snapshot that
    did not change is not redrawn). The New trial button starts a new belief by hand. With
    ``settings`` (the app's store) kappa, the sample limit and the in-view level are
    editable and persistent."""

    def __init__(
        self,
        engine: LiveClassification,
        taxonomy: Taxonomy,
        settings: SettingsStore | None = None,
        parent: QtWidgets.QWidget | None = None,
    ) -> None:
        super().__init__(parent)
        self.engine = engine
        self.taxonomy = taxonomy
        self._unlisten: list = []
        self.model_label = QtWidgets.QLabel("No model")
        self.model_label.setObjectName("liveModel")
        self.model_label.setTextInteractionFlags(
            QtCore.Qt.TextInteractionFlag.TextSelectableByMouse
        )
        # A long model name is cut at the pane's edge (whole in the tooltip) rather than
        # widening the pane past a 1366 px screen.
        self.model_label.setSizePolicy(
            QtWidgets.QSizePolicy.Policy.Ignored, QtWidgets.QSizePolicy.Policy.Preferred
        )
        self.model_label.setMinimumWidth(120)
        self.state_label = FittingLabel("")
        self.state_label.setObjectName("liveState")
        self.latency_label = QtWidgets.QLabel("")
        self.latency_label.setObjectName("liveLatency")
        self.reset_button = QtWidgets.QPushButton("New trial")
        self.reset_button.setObjectName("liveReset")
        self.reset_button.setToolTip("Start a new belief (uniform prior) now")
        self.stop_button = QtWidgets.QPushButton("Stop classifying")
        self.stop_button.setObjectName("liveStop")
        self.banner = DecisionBanner(taxonomy)
        self.chart = BeliefChart(taxonomy)
        self.history = BeliefHistory(taxonomy)

        top = QtWidgets.QHBoxLayout()
        top.addWidget(self.model_label, 1)
        self.kappa = self.max_samples = self.min_level = None
        if settings is not None:
            live = live_settings(settings)
            self._unlisten = apply_live_settings(live, engine)
            self.kappa = QtWidgets.QDoubleSpinBox()
            self.kappa.setDecimals(2)
            self.kappa.setSingleStep(0.01)
            self.max_samples = QtWidgets.QSpinBox()
            self.min_level = QtWidgets.QDoubleSpinBox()
            self.min_level.setDecimals(2)
            self.min_level.setSingleStep(0.01)
            for key, widget in (
                ("kappa", self.kappa),
                ("max_samples", self.max_samples),
                ("min_level", self.min_level),
            ):
                widget.setObjectName(f"live_{key}")
                top.addWidget(QtWidgets.QLabel(live[key].label))
                top.addWidget(bind(live[key], widget))
        top.addWidget(self.reset_button)
        top.addWidget(self.stop_button)
        plots = QtWidgets.QSplitter(QtCore.Qt.Orientation.Horizontal)
        plots.addWidget(self.chart)
        plots.addWidget(self.history)
        plots.setStretchFactor(0, 3)
        plots.setStretchFactor(1, 2)
        layout = QtWidgets.QVBoxLayout(self)
        layout.addLayout(top)
        layout.addWidget(self.state_label)
        layout.addWidget(self.banner)
        layout.addWidget(plots, 1)
        layout.addWidget(self.latency_label)

        self.reset_button.clicked.connect(lambda: self.engine.reset())
        self.stop_button.clicked.connect(lambda: self.engine.set_model(None))
        self.redraws = 0
        self._version = -1
        self._tick = 0
        self.snapshot: LiveSnapshot | None = None
        self.timer = QtCore.QTimer(self)
        self.timer.setInterval(int(1000 / REFRESH_HZ))
        self.timer.timeout.connect(self.refresh)
        self.timer.start()

    def refresh(self) -> None:
        """Pull a snapshot and redraw if it changed (the timer's tick)."""
        snap = self.engine.snapshot()
        self._tick += 1
        if snap.version == self._version:
            if self._tick % 6 == 0:  # counters move without a redraw: 5 Hz is enough
                lat = latency_text(snap)
                if self.latency_label.text() != lat:
                    self.latency_label.setText(lat)
            return
        self._version = snap.version
        self.snapshot = snap
        self.redraws += 1
        if snap.model_id:
            text = (
                f"Model: {snap.model_name} (id {snap.model_id[:12]}), {len(snap.classes)} classes"
            )
        else:
            text = "No model"
        if self.model_label.text() != text:
            self.model_label.setText(text)
            self.model_label.setToolTip(text)
        if self.state_label.text() != snap.message:
            self.state_label.setText(snap.message)
        self.stop_button.setEnabled(bool(snap.model_id))
        self.chart.set_kappa(snap.kappa)
        self.chart.set_classes(snap.classes)
        self.chart.show_belief(snap.belief)
        self.chart.show_unknown(getattr(snap, "unknown", False))
        self.banner.show_snapshot(snap)
        self.history.show_snapshot(snap)
        lat = latency_text(snap)
        if self.latency_label.text() != lat:
            self.latency_label.setText(lat)

    def stop(self) -> None:
        """Stop the refresh timer and the settings listeners (the window is closing)."""
        self.timer.stop()
        for unlisten in self._unlisten:
            unlisten()
        self._unlisten.clear()
