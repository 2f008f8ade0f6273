"""Annotation lists of the open trial: label history and exclusions (each entry revertible,
reverted ones struck through) and notes (add at the cursor or for the whole trial)."""

from __future__ import annotations

from PySide6 import QtCore, QtGui, QtWidgets

from spectrogui.core.review import HistoryRow

__all__ = ["EventListPanel", "NotesPanel"]

EVENT_ID_ROLE = QtCore.Qt.ItemDataRole.UserRole


def _fill_tree(tree: QtWidgets.QTreeWidget, rows: list[HistoryRow], columns) -> None:
    selected = {it.data(0, EVENT_ID_ROLE) for it in tree.selectedItems()}
    tree.clear()
    for row in rows:
        item = QtWidgets.QTreeWidgetItem([getattr(row, c) for c in columns])
        item.setData(0, EVENT_ID_ROLE, row.event_id)
        tip = f"#{row.event_id}: {row.change}" + ("" if row.active else "  (reverted)")
        for col in range(len(columns)):
            item.setToolTip(col, tip)
            if not row.active:
                font = item.font(col)
                font.setStrikeOut(True)
                item.setFont(col, font)
                item.setForeground(col, QtGui.QBrush(QtGui.QColor("#9a9a9a")))
        tree.addTopLevelItem(item)
        if row.event_id in selected:
            item.setSelected(True)
    tree.scrollToBottom()


class EventListPanel(QtWidgets.QWidget):
    """A list of annotation events (time, author, change, reason) with a Revert button.

    ``revertRequested(event_id)`` for the selected entry.
    """

    revertRequested = QtCore.Signal(int)
    COLUMNS = ("when", "author", "change", "reason")

    def __init__(self, empty_text: str, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.tree = QtWidgets.QTreeWidget()
        self.tree.setHeaderLabels(["Time", "Author", "Change", "Reason"])
        self.tree.setRootIsDecorated(False)
        self.tree.setAlternatingRowColors(True)
        self.tree.setUniformRowHeights(True)
        self.tree.header().setStretchLastSection(True)
        for col, width in ((0, 150), (1, 80), (2, 260)):
            self.tree.setColumnWidth(col, width)
        self.empty = QtWidgets.QLabel(empty_text)
        self.empty.setStyleSheet("color: #777;")
        self.revert_button = QtWidgets.QPushButton("Revert")
        self.revert_button.setToolTip("Undo the selected change (the undo is itself recorded)")
        self.revert_button.setEnabled(False)
        bar = QtWidgets.QHBoxLayout()
        bar.addWidget(self.empty)
        bar.addStretch(1)
        bar.addWidget(self.revert_button)
        layout = QtWidgets.QVBoxLayout(self)
        layout.setContentsMargins(4, 4, 4, 4)
        layout.addWidget(self.tree, 1)
        layout.addLayout(bar)
        self._writable = True
        self.rows: list[HistoryRow] = []
        self.tree.itemSelectionChanged.connect(self._update_button)
        self.revert_button.clicked.connect(self._revert)

    def set_rows(self, rows: list[HistoryRow]) -> None:
        """Show ``rows`` (oldest first), keeping the selection."""
        self.rows = list(rows)
        _fill_tree(self.tree, self.rows, self.COLUMNS)
        self.empty.setVisible(not rows)
        self._update_button()

    def set_writable(self, writable: bool) -> None:
        """Disable reverting for a read-only session."""
        self._writable = writable
        self._update_button()

    def item_for(self, event_id: int) -> QtWidgets.QTreeWidgetItem | None:
        """The list item of an event."""
        for i in range(self.tree.topLevelItemCount()):
            item = self.tree.topLevelItem(i)
            if item.data(0, EVENT_ID_ROLE) == event_id:
                return item
        return None

    def _selected_id(self) -> int | None:
        items = self.tree.selectedItems()
        return items[0].data(0, EVENT_ID_ROLE) if items else None

    def _update_button(self) -> None:
        eid = self._selected_id()
        row = next((r for r in self.rows if r.event_id == eid), None)
        # a reverted entry is undone already; revert the revert to bring it back
        self.revert_button.setEnabled(self._writable and row is not None and row.active)
        self.revert_button.setToolTip(
            "Already reverted: select its revert to undo that"
            if row is not None and not row.active
            else "Undo the selected change (the undo is itself recorded)"
        )

    def _revert(self) -> None:
        eid = self._selected_id()
        if eid is not None:
            self.revert_button.setEnabled(False)  # until the list is refreshed
            self.revertRequested.emit(int(eid))


class NotesPanel(QtWidgets.QWidget):
    """The trial's notes and a field to add one: Enter or "Add at cursor" pins it to the
    cursor time, "Add to trial" to the whole trial. ``noteRequested(text, at_cursor)``."""

    noteRequested = QtCore.Signal(str, bool)
    COLUMNS = ("when", "author", "reason", "change")

    def __init__(self, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.tree = QtWidgets.QTreeWidget()
        self.tree.setHeaderLabels(["Time", "Author", "Where", "Note"])
        self.tree.setRootIsDecorated(False)
        self.tree.setAlternatingRowColors(True)
        self.tree.header().setStretchLastSection(True)
        for col, width in ((0, 150), (1, 80), (2, 80)):
            self.tree.setColumnWidth(col, width)
        self.edit = QtWidgets.QLineEdit()
        self.edit.setObjectName("noteEdit")
        self.edit.setPlaceholderText("Write a note, Enter adds it at the cursor time")
        self.at_cursor_button = QtWidgets.QPushButton("Add at cursor")
        self.trial_button = QtWidgets.QPushButton("Add to trial")
        bar = QtWidgets.QHBoxLayout()
        bar.addWidget(self.edit, 1)
        bar.addWidget(self.at_cursor_button)
        bar.addWidget(self.trial_button)
        layout = QtWidgets.QVBoxLayout(self)
        layout.setContentsMargins(4, 4, 4, 4)
        layout.addWidget(self.tree, 1)
        layout.addLayout(bar)
        self.rows: list[HistoryRow] = []
        self.edit.returnPressed.connect(lambda: self._add(True))
        self.at_cursor_button.clicked.connect(lambda: self._add(True))
        self.trial_button.clicked.connect(lambda: self._add(False))
        self.edit.textChanged.connect(self._update_buttons)
        self._writable = True
        self._update_buttons()

    def set_rows(self, rows: list[HistoryRow]) -> None:
        """Show the notes (``change`` is the text, ``reason`` where it points)."""
        self.rows = list(rows)
        _fill_tree(self.tree, self.rows, self.COLUMNS)

    def set_writable(self, writable: bool) -> None:
        """Disable adding notes for a read-only session."""
        self._writable = writable
        self.edit.setEnabled(writable)
        self._update_buttons()

    def _update_buttons(self) -> None:
        ok = self._writable and bool(self.edit.text().strip())
        self.at_cursor_button.setEnabled(ok)
        self.trial_button.setEnabled(ok)

    def _add(self, at_cursor: bool) -> None:
        text = self.edit.text().strip()
        if not text or not self._writable:
            return
        self.edit.clear()
        self.noteRequested.emit(text, at_cursor)
