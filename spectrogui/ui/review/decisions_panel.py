"""The adaptive grasps of a session, per class: how many decided before contact (and
rightly), when the filter decided (median seconds after CLOSE began), the finger opening
and the distance still to close at the decision, and the grip forces applied."""

from __future__ import annotations

import math

from PySide6 import QtCore, QtWidgets

from spectrogui.core.taxonomy.classes import Taxonomy

__all__ = ["DecisionsPanel", "COLUMNS"]

#: The table's columns.
COLUMNS = (
    "Class",
    "Trials",
    "Decided before contact",
    "Right",
    "Decision time (s)",
    "Opening at decision (mm)",
    "Still to close (mm)",
    "Grip force (N)",
)


def _num(value: float, digits: int) -> str:
    return "–" if value is None or not math.isfinite(value) else f"{value:.{digits}f}"


class DecisionsPanel(QtWidgets.QWidget):
    """Shows a list of :class:`~spectrogui.core.review.decisions.ClassDecisions`
    (:meth:`show_overview`); says so when the session has no adaptive trials."""

    def __init__(self, taxonomy: Taxonomy, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.taxonomy = taxonomy
        self.note = QtWidgets.QLabel("Reading the adaptive trials…")
        self.note.setObjectName("decisionsNote")
        self.note.setWordWrap(True)
        self.table = QtWidgets.QTableWidget(0, len(COLUMNS))
        self.table.setObjectName("decisionsTable")
        self.table.setHorizontalHeaderLabels(list(COLUMNS))
        self.table.setEditTriggers(QtWidgets.QAbstractItemView.EditTrigger.NoEditTriggers)
        self.table.verticalHeader().setVisible(False)
        self.table.horizontalHeader().setSectionResizeMode(
            QtWidgets.QHeaderView.ResizeMode.ResizeToContents
        )
        layout = QtWidgets.QVBoxLayout(self)
        layout.addWidget(self.note)
        layout.addWidget(self.table, 1)

    def show_overview(self, rows) -> None:
        """One row per class of the session's adaptive trials."""
        self.table.setRowCount(len(rows))
        for r, c in enumerate(rows):
            cells = (
                self.taxonomy.display_name(c.label) if c.label else "(no label)",
                str(c.trials),
                f"{c.decided} of {c.trials}",
                f"{c.right} of {c.decided}",
                _num(c.time_s, 2),
                _num(c.opening_mm, 1),
                _num(c.distance_mm, 1),
                ", ".join(f"{f:g}" for f in c.grip_force_n),
            )
            for col, text in enumerate(cells):
                item = QtWidgets.QTableWidgetItem(text)
                if col:
                    item.setTextAlignment(
                        QtCore.Qt.AlignmentFlag.AlignRight | QtCore.Qt.AlignmentFlag.AlignVCenter
                    )
                self.table.setItem(r, col, item)
        n = sum(c.trials for c in rows)
        self.note.setText(
            "No adaptive trials in this session: the decisions are shown for grasps run "
            "with Adaptive grasp ticked."
            if not rows
            else f"{n} adaptive trial{'s' if n != 1 else ''}: medians over the trials that "
            "decided before contact (time from the start of CLOSE)."
        )

    def cell(self, row: int, column: str) -> str:
        """The text in ``row`` under the heading ``column``."""
        item = self.table.item(row, COLUMNS.index(column))
        return item.text() if item is not None else ""
