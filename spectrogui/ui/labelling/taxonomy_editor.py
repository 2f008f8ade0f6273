"""Edit the taxonomy in the app: add a variety, rename one, change its colour."""

from __future__ import annotations

from PySide6 import QtGui, QtWidgets

from spectrogui.core.taxonomy.classes import TaxonomyError
from spectrogui.core.taxonomy.editing import TaxonomyStore

__all__ = ["TaxonomyEditor"]


class TaxonomyEditor(QtWidgets.QWidget):
    """Buttons acting on a :class:`TaxonomyStore`; ``selected()`` gives the variety to act on.

    The name field serves both *Add* (a new variety with that name) and *Rename* (the
    selected variety gets that name). Problems are shown in :attr:`message`.
    """

    def __init__(self, store: TaxonomyStore, selected, parent=None) -> None:
        super().__init__(parent)
        self.store = store
        self.selected = selected
        self.name = QtWidgets.QLineEdit()
        self.name.setObjectName("varietyName")
        self.name.setPlaceholderText("Variety name")
        self.add_button = QtWidgets.QPushButton("Add")
        self.add_button.setToolTip("Add a variety with this name (one class per kind)")
        self.rename_button = QtWidgets.QPushButton("Rename")
        self.rename_button.setToolTip("Give the highlighted variety this name (ids stay)")
        self.colour_button = QtWidgets.QPushButton("Colour…")
        self.colour_button.setToolTip("Choose the highlighted variety's colour")
        self.message = QtWidgets.QLabel("")
        self.message.setObjectName("taxonomyMessage")
        self.message.setWordWrap(True)
        row = QtWidgets.QHBoxLayout()
        row.addWidget(self.name, 1)
        row.addWidget(self.add_button)
        row.addWidget(self.rename_button)
        row.addWidget(self.colour_button)
        layout = QtWidgets.QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.addLayout(row)
        layout.addWidget(self.message)
        self.add_button.clicked.connect(self.add)
        self.rename_button.clicked.connect(self.rename)
        self.colour_button.clicked.connect(self.choose_colour)
        if store.load_error:
            self._say(store.load_error, error=True)

    def _say(self, text: str, *, error: bool = False) -> None:
        self.message.setStyleSheet("color: #c62828;" if error else "")
        self.message.setText(text)

    def add(self) -> None:
        """Add a variety named by the field."""
        try:
            vid = self.store.add_variety(self.name.text())
        except TaxonomyError as err:
            self._say(err.problem if hasattr(err, "problem") else str(err), error=True)
            return
        self._say(
            f"Added {self.store.taxonomy.variety(vid).name}: classes "
            + ", ".join(c.id for c in self.store.taxonomy.variety(vid).classes)
            + "."
        )
        self.name.clear()

    def rename(self) -> None:
        """Rename the selected variety to the field's text."""
        vid = self.selected()
        if vid is None:
            self._say("Highlight a variety to rename first.", error=True)
            return
        try:
            self.store.rename(vid, self.name.text())
        except TaxonomyError as err:
            self._say(err.problem, error=True)
            return
        self._say(f"Renamed {vid!r} to {self.name.text().strip()}.")
        self.name.clear()

    def choose_colour(self) -> None:
        """Ask for the selected variety's new colour."""
        vid = self.selected()
        if vid is None:
            self._say("Highlight a variety to colour first.", error=True)
            return
        current = QtGui.QColor(self.store.taxonomy.variety(vid).colour)
        colour = QtWidgets.QColorDialog.getColor(current, self, "Variety colour")
        if not colour.isValid():
            return
        try:
            self.store.recolour(vid, colour.name())
        except TaxonomyError as err:
            self._say(err.problem, error=True)
            return
        self._say(f"{self.store.taxonomy.variety(vid).name} is now {colour.name()}.")
