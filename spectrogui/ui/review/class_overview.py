"""Class overview: the mean spectrum of every included spectrum of a class with a +-1 std
band, the real and fake classes of one variety overlaid in two colours."""

from __future__ import annotations

import numpy as np
import pyqtgraph as pg
from PySide6 import QtCore, QtGui, QtWidgets

from spectrogui.core.review import ClassOverview, value_label
from spectrogui.core.taxonomy.classes import Taxonomy

__all__ = ["ClassOverviewPanel", "KIND_COLOURS"]

#: Colour-blind-safe pair: real blue, fake orange (other kinds grey).
KIND_COLOURS = {"real": "#0072b2", "fake": "#e69f00"}
_ALL_PHASES = "__all__"


class ClassOverviewPanel(QtWidgets.QWidget):
    """Variety and phase pickers over a plot. ``wanted(variety_id, phase or "")`` asks the
    window to compute an overview; :meth:`show_overview` draws it."""

    wanted = QtCore.Signal(str, str)

    def __init__(self, taxonomy: Taxonomy, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.taxonomy = taxonomy
        self.variety_combo = QtWidgets.QComboBox()
        self.variety_combo.setObjectName("varietyCombo")
        for v in taxonomy.varieties:
            pix = QtGui.QPixmap(12, 12)
            pix.fill(QtGui.QColor(v.colour))
            self.variety_combo.addItem(QtGui.QIcon(pix), v.name, v.id)
        self.phase_combo = QtWidgets.QComboBox()
        self.phase_combo.addItem("All phases", _ALL_PHASES)
        self.refresh_button = QtWidgets.QPushButton("Refresh")
        self.status = QtWidgets.QLabel("")
        self.status.setWordWrap(True)
        self.status.setObjectName("overviewStatus")
        self.plot = pg.PlotWidget(background="w")
        self.plot.setLabel("bottom", "Wavelength", units="nm")
        self.plot.getAxis("bottom").enableAutoSIPrefix(False)
        self.plot.getAxis("left").enableAutoSIPrefix(False)
        self.plot.showGrid(x=True, y=True, alpha=0.25)
        self.legend = self.plot.addLegend(offset=(-10, 10))
        self.items: dict[str, tuple] = {}

        bar = QtWidgets.QHBoxLayout()
        bar.addWidget(QtWidgets.QLabel("Variety"))
        bar.addWidget(self.variety_combo)
        bar.addWidget(QtWidgets.QLabel("Phase"))
        bar.addWidget(self.phase_combo)
        bar.addWidget(self.refresh_button)
        bar.addStretch(1)
        layout = QtWidgets.QVBoxLayout(self)
        layout.setContentsMargins(4, 4, 4, 4)
        layout.addLayout(bar)
        layout.addWidget(self.plot, 1)
        layout.addWidget(self.status)
        self.variety_combo.currentIndexChanged.connect(self.request)
        self.phase_combo.currentIndexChanged.connect(self.request)
        self.refresh_button.clicked.connect(self.request)

    def set_phases(self, names: list[str]) -> None:
        """Offer ``names`` in the phase picker (keeps the choice)."""
        have = [self.phase_combo.itemData(i) for i in range(1, self.phase_combo.count())]
        if have == list(names):
            return
        current = self.phase_combo.currentData()
        blocked = self.phase_combo.blockSignals(True)
        while self.phase_combo.count() > 1:
            self.phase_combo.removeItem(1)
        for name in names:
            self.phase_combo.addItem(name, name)
        self.phase_combo.setCurrentIndex(max(self.phase_combo.findData(current), 0))
        self.phase_combo.blockSignals(blocked)

    def add_phases(self, names: list[str]) -> None:
        """Offer phases seen in a trial that the picker does not list yet."""
        have = {self.phase_combo.itemData(i) for i in range(self.phase_combo.count())}
        for name in dict.fromkeys(names):
            if name not in have:
                self.phase_combo.addItem(name, name)

    def select_variety(self, variety_id: str) -> None:
        """Pick a variety (asks for its overview)."""
        idx = self.variety_combo.findData(variety_id)
        if idx >= 0:
            self.variety_combo.setCurrentIndex(idx)

    @property
    def variety_id(self) -> str:
        """The variety picked."""
        return self.variety_combo.currentData()

    @property
    def phase(self) -> str:
        """The phase picked, "" for all."""
        p = self.phase_combo.currentData()
        return "" if p in (None, _ALL_PHASES) else p

    def request(self, *_args) -> None:
        """Ask for the overview of the picked variety and phase."""
        self.status.setText("Computing\u2026")
        self.wanted.emit(self.variety_id, self.phase)

    def show_overview(self, variety_id: str, overview: ClassOverview) -> None:
        """Draw mean +- std of each class of ``variety_id`` found in ``overview``."""
        if variety_id != self.variety_id:
            return  # an answer to an older question
        self.plot.clear()
        self.legend.clear()
        self.items = {}
        variety = self.taxonomy.variety(variety_id)
        wl = overview.wavelengths
        parts = []
        for cls in variety.classes:
            stats = overview.classes.get(cls.id)
            if stats is None:
                parts.append(f"{cls.display_name}: no spectra")
                continue
            colour = QtGui.QColor(KIND_COLOURS.get(cls.kind, "#555555"))
            fill = QtGui.QColor(colour)
            fill.setAlpha(60)
            lo = self.plot.plot(wl, stats.mean - stats.std, pen=pg.mkPen(fill), connect="finite")
            hi = self.plot.plot(wl, stats.mean + stats.std, pen=pg.mkPen(fill), connect="finite")
            band = pg.FillBetweenItem(lo, hi, brush=pg.mkBrush(fill))
            self.plot.addItem(band)
            name = (
                f"{cls.display_name}: {stats.n_spectra} spectra, {stats.n_trials} "
                f"trial{'s' if stats.n_trials != 1 else ''}"
            )
            mean = self.plot.plot(
                wl, stats.mean, pen=pg.mkPen(colour, width=2), name=name, connect="finite"
            )
            self.items[cls.id] = (mean, band)
            parts.append(name)
        self.plot.setLabel("left", value_label(overview.kind))
        text = "Mean \u00b1 1 std. " + "; ".join(parts)
        if overview.note:
            text += f". Note: {overview.note}"
        self.status.setText(text)

    def show_error(self, message: str) -> None:
        """Say why there is no overview."""
        self.status.setText(message)

    def curve_of(self, class_id: str) -> np.ndarray | None:
        """The mean curve shown for ``class_id`` (y values), or None."""
        item = self.items.get(class_id)
        if item is None:
            return None
        return np.asarray(item[0].getData()[1])
