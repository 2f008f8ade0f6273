"""The best model's confusion matrix on the test set as a heatmap with class labels.

Rows are the true classes, columns the predicted ones, each row normalised to 1 (so a
perfect model is a bright diagonal whatever the class sizes); hovering a cell tells its
counts.
"""

from __future__ import annotations

import numpy as np
import pyqtgraph as pg
from PySide6 import QtCore, QtWidgets

from spectrogui.core.taxonomy.classes import Taxonomy

__all__ = ["ConfusionView"]

#: Up to this many classes the columns are named too; beyond, numbered (names would overlap).
_NAMED_COLUMNS = 8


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
        self.image.setLookupTable(pg.colormap.get("viridis").getLookupTable(nPts=256))
        self.addItem(self.image)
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
        what = f" of {best.model} ({best.components} NMF)" if best is not None else ""
        self.title = f"Confusion matrix{what}, test accuracy {100 * acc:.1f}%"
        self.setTitle(self.title, size="9pt")
        self.getViewBox().autoRange(padding=0.0)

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
