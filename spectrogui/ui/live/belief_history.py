"""Belief over time for the classes currently most believed (the paper's belief figure):
one line per class from the trial start, with the threshold kappa and the decision time."""

from __future__ import annotations

import numpy as np
import pyqtgraph as pg
from PySide6 import QtCore, QtWidgets

from spectrogui.core.taxonomy.classes import Taxonomy
from spectrogui.ui.live.belief_chart import kind_colour

__all__ = ["BeliefHistory"]


class BeliefHistory(pg.PlotWidget):
    """``show_snapshot(snapshot)`` draws ``history`` (m, top) against ``history_t``."""

    def __init__(self, taxonomy: Taxonomy, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent=parent, background="w")
        self.setObjectName("beliefHistory")
        self.taxonomy = taxonomy
        self.setLabel("bottom", "Time since trial start", units="s")
        self.setLabel("left", "Belief")
        self.getAxis("bottom").enableAutoSIPrefix(False)
        self.setYRange(0.0, 1.05, padding=0)
        self.showGrid(x=True, y=True, alpha=0.2)
        self.legend = self.addLegend(offset=(-10, 10))
        self.kappa_line = pg.InfiniteLine(
            pos=0.95,
            angle=0,
            movable=False,
            pen=pg.mkPen("#777777", width=1, style=QtCore.Qt.PenStyle.DashLine),
        )
        self.addItem(self.kappa_line)
        self.decision_line = pg.InfiniteLine(
            angle=90, movable=False, pen=pg.mkPen("#333333", width=1)
        )
        self.decision_line.hide()
        self.addItem(self.decision_line)
        self.lines: dict[str, pg.PlotDataItem] = {}

    def show_snapshot(self, snap) -> None:
        """Redraw from a ``LiveSnapshot``."""
        self.kappa_line.setValue(snap.kappa)
        wanted = tuple(snap.history_classes)
        for cid in list(self.lines):
            if cid not in wanted:
                self.removeItem(self.lines.pop(cid))
                self.legend.removeItem(self.taxonomy.display_name(cid))
        t = np.asarray(snap.history_t)
        for j, cid in enumerate(wanted):
            line = self.lines.get(cid)
            if line is None:
                cls = self.taxonomy.get(cid)
                dashed = cls is not None and cls.kind == "fake"
                pen = pg.mkPen(
                    kind_colour(self.taxonomy, cid).darker(115),
                    width=2,
                    style=QtCore.Qt.PenStyle.DashLine if dashed else QtCore.Qt.PenStyle.SolidLine,
                )
                line = self.plot([], [], pen=pen, name=self.taxonomy.display_name(cid))
                self.lines[cid] = line
            line.setData(t, snap.history[:, j])
        if snap.decided_at_s is not None:
            self.decision_line.setValue(snap.decided_at_s)
            self.decision_line.show()
        else:
            self.decision_line.hide()
