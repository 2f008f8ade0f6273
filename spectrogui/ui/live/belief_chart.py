"""Bar chart of the Bayes filter's belief over every class, grouped by fruit variety.

Each variety is a pair of bars side by side in the variety's taxonomy colour: the real
class solid, its fake twin a light shade with a dark outline, so real and fake read apart
at a glance. A dashed line marks the decision threshold kappa.
"""

from __future__ import annotations

import numpy as np
import pyqtgraph as pg
from PySide6 import QtGui, QtWidgets

from spectrogui.core.taxonomy.classes import Taxonomy

__all__ = ["BeliefChart", "kind_colour"]

_GROUP_GAP = 0.8  # empty space between two varieties, in bar widths


def kind_colour(taxonomy: Taxonomy, class_id: str) -> QtGui.QColor:
    """The bar colour of a class: its variety's colour; lightened for fake classes."""
    colour = QtGui.QColor(taxonomy.colour(class_id))
    cls = taxonomy.get(class_id)
    kind = cls.kind if cls is not None else (class_id.split("/", 1)[1] if "/" in class_id else "")
    if kind == "fake":
        colour = colour.lighter(165)
    return colour


class BeliefChart(pg.PlotWidget):
    """Belief (0..1) per class. :meth:`set_classes` lays the bars out for a model's classes
    (taxonomy order, grouped by variety); :meth:`show_belief` sets their heights."""

    def __init__(self, taxonomy: Taxonomy, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent=parent, background="w")
        self.setObjectName("beliefChart")
        self.taxonomy = taxonomy
        self.setLabel("left", "Belief")
        self.setYRange(0.0, 1.05, padding=0)
        self.setMouseEnabled(x=False, y=False)
        self.hideButtons()
        self.showGrid(y=True, alpha=0.2)
        font = QtGui.QFont()
        font.setPointSizeF(7.5)
        self.getAxis("bottom").setStyle(
            tickFont=font, autoExpandTextSpace=True, hideOverlappingLabels=False
        )
        self.getAxis("bottom").setHeight(36)  # room for two-line variety names
        self.kappa_line = pg.InfiniteLine(
            pos=0.95,
            angle=0,
            movable=False,
            pen=pg.mkPen("#555555", width=1, style=pg.QtCore.Qt.PenStyle.DashLine),
            label="κ",
            labelOpts={"position": 0.02, "color": "#555555"},
        )
        self.addItem(self.kappa_line)
        self.bars: pg.BarGraphItem | None = None
        self.classes: tuple[str, ...] = ()
        self.order: np.ndarray = np.zeros(0, dtype=int)  # bar i shows class order[i]
        self.x = np.zeros(0)
        self.heights = np.zeros(0)
        self.redraws = 0
        self.unknown_title: str | None = None

    def set_kappa(self, kappa: float) -> None:
        """Move the threshold line to ``kappa``."""
        self.kappa_line.setValue(float(kappa))

    def set_classes(self, classes) -> None:
        """Lay out one bar per class of ``classes`` (the model's order), grouped by variety
        in taxonomy order. Heights start at 0."""
        classes = tuple(str(c) for c in classes)
        if classes == self.classes and self.bars is not None:
            return
        self.classes = classes
        if self.bars is not None:
            self.removeItem(self.bars)
            self.bars = None
        tax = self.taxonomy
        order = sorted(range(len(classes)), key=lambda i: tax.order_key(classes[i]))
        x, ticks, pos, last_variety, group_start = [], [], 0.0, None, 0.0
        for i in order:
            variety = tax.variety_of(classes[i]) or classes[i]
            if last_variety is not None and variety != last_variety:
                ticks.append(((group_start + pos - 1) / 2, self._variety_name(last_variety)))
                pos += _GROUP_GAP
                group_start = pos
            elif last_variety is None:
                group_start = pos
            x.append(pos)
            pos += 1.0
            last_variety = variety
        if last_variety is not None:
            ticks.append(((group_start + pos - 1) / 2, self._variety_name(last_variety)))
        self.order = np.array(order, dtype=int)
        self.x = np.array(x, dtype=float)
        self.heights = np.zeros(len(classes))
        if not classes:
            self.getAxis("bottom").setTicks([[]])
            return
        brushes = [pg.mkBrush(kind_colour(tax, classes[i])) for i in order]
        pens = [pg.mkPen(QtGui.QColor(tax.colour(classes[i])).darker(130), width=1) for i in order]
        self.bars = pg.BarGraphItem(
            x=self.x, height=self.heights, width=0.9, brushes=brushes, pens=pens
        )
        self.addItem(self.bars)
        self.getAxis("bottom").setTicks([ticks])
        self.setXRange(-0.8, pos - 0.2, padding=0)

    def _variety_name(self, variety_id: str) -> str:
        try:
            name = self.taxonomy.variety(variety_id).name
        except KeyError:
            name = variety_id
        return name.replace(" ", "\n", 1)  # two short lines overlap less than one long

    def show_belief(self, belief) -> None:
        """Set the bar heights from ``belief`` (k,) in the model's class order (None: 0)."""
        if self.bars is None:
            return
        h = (
            np.zeros(len(self.classes))
            if belief is None
            else np.asarray(belief, dtype=float)[self.order]
        )
        if h.shape == self.heights.shape and np.array_equal(h, self.heights):
            return
        self.heights = h
        self.bars.setOpts(height=h)
        self.redraws += 1

    def show_unknown(self, unknown: bool) -> None:
        """Title the chart "unknown material" while the object is unlike the training data
        (its bars then show the belief on hold, not evidence)."""
        title = "Unknown material: unlike the training data" if unknown else None
        if title != self.unknown_title:
            self.unknown_title = title
            self.setTitle(title, color="#6b4e00")

    def belief_of(self) -> dict[str, float]:
        """``{class id: bar height}`` as drawn."""
        return {self.classes[i]: float(h) for i, h in zip(self.order, self.heights)}

    def top_class(self) -> str | None:
        """The class with the tallest bar (None when every bar is 0)."""
        if self.heights.size == 0 or not np.any(self.heights > 0):
            return None
        return self.classes[int(self.order[int(np.argmax(self.heights))])]
