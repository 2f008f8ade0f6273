"""Type-to-search variety picker, keyboard only: type, Up/Down, Enter."""

from __future__ import annotations

from PySide6 import QtCore, QtGui, QtWidgets

from spectrogui.core.taxonomy.classes import Taxonomy

__all__ = ["ClassPicker"]


class ClassPicker(QtWidgets.QWidget):
    """A search field over a list of varieties.

    Typing filters the list (every word must match the name or id; names that start with
    the text first); Up/Down move the highlight without leaving the field; Enter (or a
    double click) picks the highlighted variety and emits :attr:`varietyPicked` with its id.
    """

    varietyPicked = QtCore.Signal(str)

    def __init__(self, taxonomy: Taxonomy, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.search = QtWidgets.QLineEdit()
        self.search.setObjectName("classSearch")
        self.search.setPlaceholderText("Type to search a fruit, Enter to pick")
        self.search.setClearButtonEnabled(True)
        self.list = QtWidgets.QListWidget()
        self.list.setObjectName("classList")
        self.list.setFocusPolicy(QtCore.Qt.FocusPolicy.NoFocus)  # the field keeps the keys
        layout = QtWidgets.QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.addWidget(self.search)
        layout.addWidget(self.list, 1)
        self.search.textChanged.connect(self._filter)
        self.search.returnPressed.connect(self.pick_highlighted)
        self.search.installEventFilter(self)
        self.list.itemDoubleClicked.connect(lambda _item: self.pick_highlighted())
        self.taxonomy = taxonomy
        self.set_taxonomy(taxonomy)

    def set_taxonomy(self, taxonomy: Taxonomy) -> None:
        """Show the varieties of ``taxonomy`` (after an edit), keeping the search text."""
        self.taxonomy = taxonomy
        self._filter(self.search.text())

    def visible_ids(self) -> list[str]:
        """Variety ids listed now, top first."""
        return [
            self.list.item(i).data(QtCore.Qt.ItemDataRole.UserRole)
            for i in range(self.list.count())
        ]

    def highlighted(self) -> str | None:
        """The highlighted variety id, or None."""
        item = self.list.currentItem()
        return None if item is None else item.data(QtCore.Qt.ItemDataRole.UserRole)

    def highlight(self, variety_id: str) -> None:
        """Highlight ``variety_id`` if it is listed."""
        for i in range(self.list.count()):
            if self.list.item(i).data(QtCore.Qt.ItemDataRole.UserRole) == variety_id:
                self.list.setCurrentRow(i)
                return

    def pick_highlighted(self) -> None:
        """Pick the highlighted variety (emits :attr:`varietyPicked`)."""
        vid = self.highlighted()
        if vid is not None:
            self.varietyPicked.emit(vid)

    def _filter(self, text: str) -> None:
        previous = self.highlighted()
        seen: list[str] = []
        for cls in self.taxonomy.search(text):
            if cls.variety not in seen:
                seen.append(cls.variety)
        self.list.clear()
        for vid in seen:
            v = self.taxonomy.variety(vid)
            item = QtWidgets.QListWidgetItem(v.name)
            item.setData(QtCore.Qt.ItemDataRole.UserRole, vid)
            pix = QtGui.QPixmap(12, 12)
            pix.fill(QtGui.QColor(v.colour))
            item.setIcon(QtGui.QIcon(pix))
            self.list.addItem(item)
        if self.list.count():
            self.list.setCurrentRow(0 if text or previous not in seen else seen.index(previous))

    def eventFilter(self, obj, event) -> bool:  # noqa: N802 (Qt API)
        if obj is self.search and event.type() == QtCore.QEvent.Type.KeyPress:
            key = event.key()
            if key in (QtCore.Qt.Key.Key_Down, QtCore.Qt.Key.Key_Up) and self.list.count():
                step = 1 if key == QtCore.Qt.Key.Key_Down else -1
                row = min(max(self.list.currentRow() + step, 0), self.list.count() - 1)
                self.list.setCurrentRow(row)
                return True
        return super().eventFilter(obj, event)
