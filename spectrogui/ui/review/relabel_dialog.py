"""The relabel dialog: pick a class by typing part of its name, give a reason, Enter.

Keys: type to search; Up/Down move through the matches; Enter in the search field goes to
the reason; Enter in the reason confirms (once a class is picked and a reason given).
"""

from __future__ import annotations

from PySide6 import QtCore, QtGui, QtWidgets

from spectrogui.core.taxonomy.classes import Taxonomy

__all__ = ["RelabelDialog"]

CLASS_ROLE = QtCore.Qt.ItemDataRole.UserRole


def _swatch(colour: str) -> QtGui.QIcon:
    pix = QtGui.QPixmap(12, 12)
    pix.fill(QtGui.QColor(colour))
    return QtGui.QIcon(pix)


class RelabelDialog(QtWidgets.QDialog):
    """Choose the new class of ``trial_ids``; read :attr:`chosen_label` and :attr:`reason`
    after ``accepted``. ``current`` lists their labels now, for the heading; when they
    share one label the list starts on it (typing moves to the best match)."""

    def __init__(
        self,
        taxonomy: Taxonomy,
        trial_ids: list[int],
        current: list[str | None],
        parent: QtWidgets.QWidget | None = None,
    ) -> None:
        super().__init__(parent)
        self.taxonomy = taxonomy
        self.trial_ids = list(trial_ids)
        self.setWindowTitle(
            "Relabel trial" if len(trial_ids) == 1 else f"Relabel {len(trial_ids)} trials"
        )
        self.setObjectName("relabelDialog")
        names = sorted({taxonomy.display_name(c) for c in current})
        labels = {c for c in current if c}
        self._current = labels.pop() if len(labels) == 1 else None
        which = (
            f"trial {trial_ids[0]}"
            if len(trial_ids) == 1
            else f"{len(trial_ids)} trials ({', '.join(str(t) for t in trial_ids[:8])}"
            f"{', ...' if len(trial_ids) > 8 else ''})"
        )
        self.heading = QtWidgets.QLabel(f"New label for {which}, now: {', '.join(names)}")
        self.heading.setWordWrap(True)
        self.search = QtWidgets.QLineEdit()
        self.search.setObjectName("classSearch")
        self.search.setPlaceholderText("Type to search the classes, e.g. 'kiwi fake'")
        self.search.setClearButtonEnabled(True)
        self.list = QtWidgets.QListWidget()
        self.list.setObjectName("classList")
        self.list.setMinimumHeight(220)
        self.reason = QtWidgets.QLineEdit()
        self.reason.setObjectName("reasonEdit")
        self.reason.setPlaceholderText("Why? (required, kept in the label history)")
        self.buttons = QtWidgets.QDialogButtonBox(
            QtWidgets.QDialogButtonBox.StandardButton.Ok
            | QtWidgets.QDialogButtonBox.StandardButton.Cancel
        )
        self.ok_button = self.buttons.button(QtWidgets.QDialogButtonBox.StandardButton.Ok)
        self.ok_button.setText("Relabel")
        self.ok_button.setAutoDefault(False)
        self.ok_button.setDefault(False)
        self.hint = QtWidgets.QLabel("")
        self.hint.setStyleSheet("color: #b35900;")

        form = QtWidgets.QFormLayout()
        form.addRow("Class", self.search)
        form.addRow("", self.list)
        form.addRow("Reason", self.reason)
        layout = QtWidgets.QVBoxLayout(self)
        layout.addWidget(self.heading)
        layout.addLayout(form)
        layout.addWidget(self.hint)
        layout.addWidget(self.buttons)

        self.search.textChanged.connect(self._search)
        self.search.installEventFilter(self)
        self.search.returnPressed.connect(self._search_entered)
        self.reason.returnPressed.connect(self._confirm)
        self.reason.textChanged.connect(self._update_ok)
        self.list.currentRowChanged.connect(self._update_ok)
        self.list.itemActivated.connect(lambda _i: self.reason.setFocus())
        self.buttons.accepted.connect(self._confirm)
        self.buttons.rejected.connect(self.reject)
        self._search("")
        self.search.setFocus()
        self.resize(420, 420)

    @property
    def chosen_label(self) -> str | None:
        """Class id of the highlighted match, or None."""
        item = self.list.currentItem()
        return None if item is None else item.data(CLASS_ROLE)

    @property
    def reason_text(self) -> str:
        """The reason typed."""
        return self.reason.text().strip()

    def _search(self, text: str) -> None:
        self.list.clear()
        for cls in self.taxonomy.search(text):
            item = QtWidgets.QListWidgetItem(_swatch(cls.colour), cls.display_name)
            item.setData(CLASS_ROLE, cls.id)
            item.setToolTip(cls.id)
            self.list.addItem(item)
        if self.list.count():
            row = 0
            if not text.strip() and self._current is not None:  # start on the label now
                ids = [self.list.item(i).data(CLASS_ROLE) for i in range(self.list.count())]
                row = ids.index(self._current) if self._current in ids else 0
            self.list.setCurrentRow(row)
            self.list.scrollToItem(self.list.currentItem())
        self._update_ok()

    def eventFilter(self, obj, ev) -> bool:  # noqa: N802 (Qt API)
        if (
            obj is self.search
            and ev.type() == QtCore.QEvent.Type.KeyPress
            and ev.key() in (QtCore.Qt.Key.Key_Up, QtCore.Qt.Key.Key_Down)
        ):
            row = self.list.currentRow() + (1 if ev.key() == QtCore.Qt.Key.Key_Down else -1)
            if 0 <= row < self.list.count():
                self.list.setCurrentRow(row)
            return True
        return super().eventFilter(obj, ev)

    def _search_entered(self) -> None:
        if self.chosen_label is not None:
            self.reason.setFocus()

    def _update_ok(self, *_args) -> None:
        if self.chosen_label is None:
            self.hint.setText("No class matches: try fewer letters.")
        elif not self.reason_text:
            self.hint.setText("Give a reason for the change.")
        else:
            self.hint.setText(f"Will label as {self.taxonomy.display_name(self.chosen_label)}.")
        self.ok_button.setEnabled(self.chosen_label is not None and bool(self.reason_text))

    def _confirm(self) -> None:
        if self.ok_button.isEnabled():
            self.accept()
        elif self.chosen_label is not None:
            self.reason.setFocus()

    def keyPressEvent(self, ev: QtGui.QKeyEvent) -> None:  # noqa: N802 (Qt API)
        # Enter is handled by the fields; never let QDialog accept on its own.
        if ev.key() in (QtCore.Qt.Key.Key_Return, QtCore.Qt.Key.Key_Enter):
            ev.accept()
            return
        super().keyPressEvent(ev)
