"""The line under the Train button: what would stop a training, and its fix as a button."""

from __future__ import annotations

from collections.abc import Sequence

from PySide6 import QtCore, QtWidgets

from spectrogui.ui.training.checks import Problem

__all__ = ["ChecksPanel"]


class ChecksPanel(QtWidgets.QWidget):
    """Shows :class:`Problem` s (red when one blocks, amber for notes) and the first fix
    offered as a button; ``fixRequested(fix)`` is emitted when it is pressed."""

    fixRequested = QtCore.Signal(str)

    def __init__(self, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.text = QtWidgets.QLabel("")
        self.text.setObjectName("trainingChecks")
        self.text.setWordWrap(True)
        self.text.setTextFormat(QtCore.Qt.TextFormat.PlainText)
        self.fix_button = QtWidgets.QPushButton("")
        self.fix_button.setObjectName("fixButton")
        self.fix_button.hide()
        self.problems: list[Problem] = []
        self._fix: str | None = None
        layout = QtWidgets.QHBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.addWidget(self.text, 1)
        layout.addWidget(self.fix_button, 0, QtCore.Qt.AlignmentFlag.AlignTop)
        self.fix_button.clicked.connect(self._pressed)

    @property
    def blocking(self) -> list[Problem]:
        """The problems shown that stop a training."""
        return [p for p in self.problems if p.blocking]

    def show_problems(self, problems: Sequence[Problem]) -> None:
        """Show ``problems`` (none: the panel is empty)."""
        self.problems = list(problems)
        self.text.setText("\n".join(p.text for p in self.problems))
        self.text.setStyleSheet("color: #c62828;" if self.blocking else "color: #8a6d00;")
        self.text.setVisible(bool(self.problems))
        fix = next((p for p in self.problems if p.fix), None)
        self._fix = fix.fix if fix else None
        self.fix_button.setText(fix.fix_label if fix else "")
        self.fix_button.setVisible(fix is not None)

    def _pressed(self) -> None:
        if self._fix is not None:
            self.fixRequested.emit(self._fix)
