"""The framed "are you sure?" box the wizard and the waypoint list show before the arm moves:
a message, a button that goes ahead and one that cancels (hidden until asked)."""

from __future__ import annotations

from PySide6 import QtWidgets

__all__ = ["BOX_STYLE", "ConfirmBox"]

#: A framed box's style: ``BOX_STYLE % (object name, border colour, background colour)``.
BOX_STYLE = "QFrame#%s { border: 2px solid %s; border-radius: 6px; background: %s; }"


class ConfirmBox(QtWidgets.QFrame):
    """An orange-framed question with ``yes`` (labelled ``yes_text``, object name
    ``yes_name``) and ``no`` ("Cancel") buttons; ``text`` is the question's label. Hidden
    until the owner shows it; the owner connects the buttons."""

    def __init__(self, name: str, yes_text: str, yes_name: str, parent=None) -> None:
        super().__init__(parent)
        self.setObjectName(name)
        self.setStyleSheet(BOX_STYLE % (name, "#ef6c00", "#fff3e0"))
        self.text = QtWidgets.QLabel("")
        self.text.setWordWrap(True)
        self.yes = QtWidgets.QPushButton(yes_text)
        self.yes.setObjectName(yes_name)
        self.no = QtWidgets.QPushButton("Cancel")
        layout = QtWidgets.QVBoxLayout(self)
        layout.addWidget(self.text)
        row = QtWidgets.QHBoxLayout()
        row.addWidget(self.yes)
        row.addWidget(self.no)
        layout.addLayout(row)
        self.hide()
