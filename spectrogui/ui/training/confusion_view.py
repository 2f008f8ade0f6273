"""The best model's confusion matrix on the test set as a heatmap with class labels.

Rows are the true classes, columns the predicted ones, each row normalised to 1 (so a
perfect model is a bright diagonal whatever the class sizes). Every non-empty cell is
labelled with its count of test spectra, and a colour bar beside the matrix gives the
scale (the share of the true class); hovering a cell tells its counts in words.
"""

from __future__ import annotations

import numpy as np
import pyqtgraph as pg
from PySide6 import QtCore, QtGui, QtWidgets

from spectrogui.core.taxonomy.classes import Taxonomy

__all__ = ["ConfusionView"]

#: Up to this many classes the columns are named too; beyond, numbered (names would overlap).
_NAMED_COLUMNS = 8
#: Up to this many classes every non-empty cell shows its count (beyond, the text would be
#: unreadably small; the tooltip still tells it).
_COUNTED_CLASSES = 40


def _short(name: str) -> str:
    """A compact tick label: "Green apple (real)" -> "Green apple R"."""
    for kind, tag in (("(real)", "R"), ("(fake)", "F")):
        if name.endswith(kind):
            return f"{name[: -len(kind)].strip()} {tag}"
    return name


class ConfusionView(pg.PlotWidget):
    """Heatmap of a ``TrainingResult``'s confusion matrix (true classes down, predicted
    across), labelled with the classes' display names."""

    def __init__(self, taxonomy: Taxonomy, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent=parent, background="w")
        self.setObjectName("confusionView")
        self.taxonomy = taxonomy
        self.image = pg.ImageItem(axisOrder="row-major")
        cmap = pg.colormap.get("viridis")
        self.image.setLookupTable(cmap.getLookupTable(nPts=256))
        self.addItem(self.image)
        self.colour_bar = pg.ColorBarItem(
            values=(0.0, 1.0),
            colorMap=cmap,
            label="share of the true class",
            interactive=False,
            width=10,
            orientation="horizontal",  # below the matrix: the dock is narrower than tall
        )
        self.colour_bar.setImageItem(self.image, insert_in=self.getPlotItem())
        self.cell_texts: dict[tuple[int, int], pg.TextItem] = {}  # (true, predicted) -> text
        self.setLabel("bottom", "Predicted class")
        self.setLabel("left", "True class")
        self.getViewBox().invertY(True)
        self.setMouseEnabled(x=False, y=False)
        self.setAspectLocked(True)
        self.matrix: np.ndarray | None = None  # counts (k, k)
        self.normalised: np.ndarray | None = None  # rows sum to 1
        self.classes: list[str] = []
        self.title = ""
        self.scene().sigMouseMoved.connect(self._hover)

    def show_result(self, result) -> None:
        """Draw ``result.confusion`` over ``result.classes`` (None clears)."""
        self._clear_texts()
        if result is None or result.confusion is None:
            self.image.clear()
            self.matrix = self.normalised = None
            self.classes = []
            self.setTitle("")
            return
        m = np.asarray(result.confusion, dtype=float)
        classes = [str(c) for c in result.classes]
        sums = m.sum(axis=1, keepdims=True)
        norm = np.divide(m, sums, out=np.zeros_like(m), where=sums > 0)
        self.matrix, self.normalised, self.classes = m, norm, classes
        self.image.setImage(norm, levels=(0.0, 1.0))
        self.image.setRect(QtCore.QRectF(0, 0, len(classes), len(classes)))
        self.colour_bar.setLevels((0.0, 1.0))
        if len(classes) <= _COUNTED_CLASSES:
            self._label_cells(m, norm)
        names = [_short(self.taxonomy.display_name(c)) for c in classes]
        if len(classes) <= _NAMED_COLUMNS:
            left = bottom = [(i + 0.5, n) for i, n in enumerate(names)]
        else:  # too many names side by side: number the columns, name the rows
            left = [(i + 0.5, f"{n}  {i + 1}") for i, n in enumerate(names)]
            bottom = [(i + 0.5, str(i + 1)) for i in range(len(names))]
        self.getAxis("left").setTicks([left])
        self.getAxis("bottom").setTicks([bottom])
        best = getattr(result, "best", None)
        acc = float(np.trace(m) / m.sum()) if m.sum() else float("nan")
        what = f" of {best.model}, NMF {best.components}" if best is not None else ""
        self.title = f"Confusion matrix{what}, test accuracy {100 * acc:.1f}%"
        # short lines: the title's width is the plot's minimum width, and a wider plot than
        # its dock pushes the matrix and the colour bar out of sight
        who = f"<br>{best.model}, NMF {best.components}" if best is not None else ""
        self.setTitle(f"Test accuracy {100 * acc:.1f}%{who}", size="8pt")
        self.getViewBox().autoRange(padding=0.0)

    def cell_text(self, true: int, predicted: int) -> str:
        """The count written in a cell ("" for an empty cell)."""
        item = self.cell_texts.get((true, predicted))
        return "" if item is None else item.toPlainText()

    def _clear_texts(self) -> None:
        for item in self.cell_texts.values():
            self.removeItem(item)
        self.cell_texts.clear()

    def _label_cells(self, counts: np.ndarray, norm: np.ndarray) -> None:
        k = counts.shape[0]
        font = QtGui.QFont()
        font.setPointSize(9 if k <= 10 else (7 if k <= 20 else 5))
        for (r, c), n in np.ndenumerate(counts):
            if n <= 0:
                continue
            colour = "#000000" if norm[r, c] > 0.6 else "#ffffff"  # viridis: yellow is light
            item = pg.TextItem(str(int(n)), color=colour, anchor=(0.5, 0.5))
            item.setFont(font)
            item.setPos(c + 0.5, r + 0.5)
            self.addItem(item)
            self.cell_texts[(r, c)] = item

    def _hover(self, pos) -> None:
        if self.matrix is None:
            return
        p = self.getViewBox().mapSceneToView(pos)
        col, row = int(np.floor(p.x())), int(np.floor(p.y()))
        k = len(self.classes)
        if 0 <= row < k and 0 <= col < k:
            t = self.taxonomy.display_name(self.classes[row])
            q = self.taxonomy.display_name(self.classes[col])
            n = int(self.matrix[row, col])
            self.setToolTip(
                f"true {t}, predicted {q}: {n} spectra "
                f"({100 * self.normalised[row, col]:.0f}% of {t})"
            )
        else:
            self.setToolTip("")
