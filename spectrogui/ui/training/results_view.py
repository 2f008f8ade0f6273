"""Training results: the paper's Table I (one row per model at its best component count)
and the accuracy-vs-NMF-components curves (one line per model)."""

from __future__ import annotations

import math

import pyqtgraph as pg
from PySide6 import QtCore, QtWidgets

from spectrogui.ui.training.settings import MODEL_NAMES

__all__ = [
    "ResultsTable",
    "CurvesPlot",
    "ReliabilityPlot",
    "MODEL_COLOURS",
    "model_label",
    "format_size",
    "TABLE_COLUMNS",
]

#: Line colour per model (colour-blind-safe Okabe-Ito).
MODEL_COLOURS = {
    "logistic": "#0072b2",
    "linear_svm": "#e69f00",
    "rbf_svm": "#009e73",
    "mlp": "#cc79a7",
    "plsda": "#d55e00",
    "snv_logistic": "#56b4e9",
}
_LABELS = dict(MODEL_NAMES)
TABLE_COLUMNS = ("Model", "NMF", "CV acc", "Train acc", "Test acc", "Test F1", "Size", "Inference")


def model_label(name: str) -> str:
    """What a model is called on screen ("rbf_svm" -> "RBF SVM")."""
    return _LABELS.get(name, name)


def format_size(n_bytes: float) -> str:
    """Bytes as "45.8 kB" / "93.3 MB" (powers of 1000, like the paper)."""
    if n_bytes is None or not math.isfinite(n_bytes):
        return "-"
    for unit, scale in (("MB", 1e6), ("kB", 1e3)):
        if n_bytes >= scale:
            return f"{n_bytes / scale:.1f} {unit}"
    return f"{n_bytes:.0f} B"


def _pct(value) -> str:
    return "-" if value is None or not math.isfinite(value) else f"{100 * value:.2f}"


class ResultsTable(QtWidgets.QTableWidget):
    """One row per :class:`ResultRow`: model, components, CV/train/test accuracy (%),
    test macro-F1 (%), model size and inference time per spectrum (µs). The best row is
    bold."""

    def __init__(self, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(0, len(TABLE_COLUMNS), parent)
        self.setObjectName("resultsTable")
        self.setHorizontalHeaderLabels(list(TABLE_COLUMNS))
        self.setEditTriggers(QtWidgets.QAbstractItemView.EditTrigger.NoEditTriggers)
        self.verticalHeader().setVisible(False)
        self.horizontalHeader().setSectionResizeMode(
            QtWidgets.QHeaderView.ResizeMode.ResizeToContents
        )
        self.rows: list = []  # the ResultRows shown, in order

    def show_result(self, result) -> None:
        """Fill the table from a ``TrainingResult`` (None clears it)."""
        rows = [] if result is None else list(result.table)
        best = None if result is None else result.best
        self._fill(rows, best)

    def add_row(self, row) -> None:
        """Show one ``ResultRow`` as soon as its model is tested (replaces an earlier row
        of the same model); the best row is marked when the whole result is shown."""
        rows = [r for r in self.rows if r.model != row.model] + [row]
        self._fill(rows, None)

    def _fill(self, rows: list, best) -> None:
        self.rows = list(rows)
        self.setRowCount(len(rows))
        for r, row in enumerate(rows):
            cells = (
                model_label(row.model),
                str(row.components),
                _pct(row.cv_accuracy),
                _pct(row.train_accuracy),
                _pct(row.test_accuracy),
                _pct(row.test_macro_f1),
                format_size(row.size_bytes),
                "-" if row.inference_us is None else f"{row.inference_us:.1f} µs",
            )
            is_best = best is not None and (
                row is best
                or (
                    row.model == getattr(best, "model", None)
                    and row.components == getattr(best, "components", None)
                )
            )
            for c, text in enumerate(cells):
                item = QtWidgets.QTableWidgetItem(text)
                if c > 0:
                    item.setTextAlignment(
                        QtCore.Qt.AlignmentFlag.AlignRight | QtCore.Qt.AlignmentFlag.AlignVCenter
                    )
                if is_best:
                    font = item.font()
                    font.setBold(True)
                    item.setFont(font)
                    item.setToolTip("Best model (highest cross-validated accuracy)")
                self.setItem(r, c, item)

    def cell_text(self, row: int, column: str) -> str:
        """Text shown in ``row`` under the header ``column`` (for tests and copying)."""
        item = self.item(row, TABLE_COLUMNS.index(column))
        return "" if item is None else item.text()


class CurvesPlot(pg.PlotWidget):
    """Cross-validated accuracy (%) against the number of NMF components, a line per model
    (the paper's training-history figure)."""

    def __init__(self, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent=parent, background="w")
        self.setObjectName("curvesPlot")
        self.setLabel("bottom", "NMF components")
        self.setLabel("left", "CV accuracy", units="%")
        self.getAxis("left").enableAutoSIPrefix(False)
        self.showGrid(x=True, y=True, alpha=0.25)
        self.setMouseEnabled(x=False, y=False)
        self.legend = self.addLegend(offset=(-10, -10))
        self.curves: dict[str, pg.PlotDataItem] = {}
        self.points: dict[str, dict[int, float]] = {}  # model -> {components: accuracy 0..1}

    def show_result(self, result) -> None:
        """Draw ``result.curves`` (None clears)."""
        self.clear_curves()
        if result is None:
            return
        for name, curve in result.curves.items():
            self.points[name] = dict(curve)
            self._draw(name)
        self.enableAutoRange()

    def clear_curves(self) -> None:
        """Remove every line (a new training starts)."""
        for item in self.curves.values():
            self.removeItem(item)
        self.legend.clear()
        self.curves.clear()
        self.points.clear()

    def add_point(self, model: str, components: int, accuracy: float) -> None:
        """Add (or raise) the point of ``model`` at ``components`` (accuracy 0..1) as soon
        as its cross-validation is done."""
        self.points.setdefault(model, {})[int(components)] = float(accuracy)
        self._draw(model)
        self.enableAutoRange()

    def _draw(self, name: str) -> None:
        curve = self.points[name]
        xs = sorted(curve)
        ys = [100.0 * curve[x] for x in xs]
        if name in self.curves:
            self.curves[name].setData(xs, ys)
            return
        colour = MODEL_COLOURS.get(name, "#555555")
        self.curves[name] = self.plot(
            xs,
            ys,
            pen=pg.mkPen(colour, width=2),
            symbol="o",
            symbolSize=6,
            symbolBrush=colour,
            symbolPen=None,
            name=model_label(name),
        )


class ReliabilityPlot(pg.PlotWidget):
    """The best model's reliability diagram on the test split: accuracy (%) against mean
    confidence (%) per confidence bin, with the diagonal of perfect calibration; the title
    gives the split and the top-label ECE."""

    def __init__(self, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent=parent, background="w")
        self.setObjectName("reliabilityPlot")
        self.setLabel("bottom", "Confidence", units="%")
        self.setLabel("left", "Accuracy", units="%")
        for axis in ("bottom", "left"):
            self.getAxis(axis).enableAutoSIPrefix(False)
        self.showGrid(x=True, y=True, alpha=0.25)
        self.setMouseEnabled(x=False, y=False)
        self.setXRange(0, 100, padding=0.02)
        self.setYRange(0, 100, padding=0.02)
        self.plot([0, 100], [0, 100], pen=pg.mkPen("#999999", width=1, style=QtCore.Qt.DashLine))
        self.points = self.plot([], [], pen=pg.mkPen("#0072b2", width=2), symbol="o")
        self.title = ""

    def show_result(self, result) -> None:
        """Draw ``result.reliability`` (None clears)."""
        table = [] if result is None else list(getattr(result, "reliability", []) or [])
        xs = [100.0 * r["confidence"] for r in table]
        ys = [100.0 * r["accuracy"] for r in table]
        self.points.setData(xs, ys)
        ece = None if result is None else getattr(result, "ece", None)
        if result is None or ece is None or not math.isfinite(ece):
            self.title = ""
        else:
            self.title = f"{result.split} split: ECE {100 * ece:.1f} %"
        self.setTitle(self.title or None, size="8pt")
