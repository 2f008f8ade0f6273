"""The plan at a glance: per-class progress bars, the overall bar and the ETA."""

from __future__ import annotations

from PySide6 import QtCore, QtGui, QtWidgets

from spectrogui.core.grasp.plan_run import ClassProgress

__all__ = ["PlanTable", "format_duration"]


def format_duration(seconds: float) -> str:
    """``"1 h 05 min"``, ``"4 min 10 s"``, ``"35 s"``."""
    s = max(0, int(round(seconds)))
    if s >= 3600:
        return f"{s // 3600} h {s % 3600 // 60:02d} min"
    if s >= 60:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s} s"


class PlanTable(QtWidgets.QWidget):
    """A row per class (colour, name, ``done / total``, a bar) above the plan's totals."""

    def __init__(self, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.table = QtWidgets.QTableWidget(0, 3)
        self.table.setObjectName("planTable")
        self.table.setHorizontalHeaderLabels(["Class", "Done", "Progress"])
        self.table.verticalHeader().setVisible(False)
        self.table.setEditTriggers(QtWidgets.QAbstractItemView.EditTrigger.NoEditTriggers)
        self.table.setSelectionMode(QtWidgets.QAbstractItemView.SelectionMode.NoSelection)
        self.table.horizontalHeader().setSectionResizeMode(
            0, QtWidgets.QHeaderView.ResizeMode.Stretch
        )
        self.overall = QtWidgets.QProgressBar()
        self.overall.setObjectName("planProgress")
        self.overall.setFormat("%v of %m trials")
        self.eta = QtWidgets.QLabel("")
        self.eta.setObjectName("planEta")
        layout = QtWidgets.QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.addWidget(self.table, 1)
        row = QtWidgets.QHBoxLayout()
        row.addWidget(self.overall, 1)
        row.addWidget(self.eta)
        layout.addLayout(row)

    def show_progress(
        self,
        rows: list[ClassProgress],
        names,
        colours,
        done: int,
        total: int,
        eta_s: float | None,
        current_label: str | None = None,
    ) -> None:
        """Show ``rows``; ``names(label)`` / ``colours(label)`` give display name and colour."""
        if self.table.rowCount() != len(rows):
            self.table.setRowCount(len(rows))
        for r, row in enumerate(rows):
            name = self.table.item(r, 0)
            if name is None:
                name = QtWidgets.QTableWidgetItem()
                self.table.setItem(r, 0, name)
                self.table.setItem(r, 1, QtWidgets.QTableWidgetItem())
                bar = QtWidgets.QProgressBar()
                bar.setTextVisible(False)
                self.table.setCellWidget(r, 2, bar)
            text = names(row.label) + ("  ◀ now" if row.label == current_label else "")
            if name.text() != text:
                name.setText(text)
                pix = QtGui.QPixmap(12, 12)
                pix.fill(QtGui.QColor(colours(row.label)))
                name.setIcon(QtGui.QIcon(pix))
            notes = [f"{row.failed} failed"] if row.failed else []
            if getattr(row, "stopped", 0):
                notes.append(f"{row.stopped} stopped")
            count = f"{row.done} / {row.total}" + (f"  ({', '.join(notes)})" if notes else "")
            self.table.item(r, 1).setText(count)
            bar = self.table.cellWidget(r, 2)
            bar.setMaximum(row.total)
            bar.setValue(row.done)
        self.overall.setMaximum(max(total, 1))
        self.overall.setValue(done)
        if eta_s is None:
            self.eta.setText("")
        elif done >= total:
            self.eta.setText("done")
        else:
            self.eta.setText(f"about {format_duration(eta_s)} left")

    def row_texts(self) -> list[tuple[str, str]]:
        """``(class, done)`` texts of every row, for people and tests."""
        return [
            (self.table.item(r, 0).text(), self.table.item(r, 1).text())
            for r in range(self.table.rowCount())
            if self.table.item(r, 0) is not None
        ]

    def sizeHint(self) -> QtCore.QSize:  # noqa: N802 (Qt API)
        return QtCore.QSize(360, 220)
