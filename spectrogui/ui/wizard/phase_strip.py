"""A row of the grasp phases with the current one lit."""

from __future__ import annotations

from PySide6 import QtWidgets

from spectrogui.core.grasp.sequence import PHASES, phase_name

__all__ = ["PhaseStrip"]

_DONE = "background: #c8e6c9; color: #1b5e20;"
_NOW = "background: #1565c0; color: white; font-weight: bold;"
_TODO = "background: #eeeeee; color: #616161;"
_BAD = "background: #c62828; color: white; font-weight: bold;"


class PhaseStrip(QtWidgets.QWidget):
    """HOME, PRE-GRASP, ... HOME as labels: done green, current blue, a stop red."""

    def __init__(self, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        layout = QtWidgets.QHBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.setSpacing(2)
        self.labels: list[QtWidgets.QLabel] = []
        for phase in PHASES:
            label = QtWidgets.QLabel(phase_name(phase))
            label.setMargin(4)
            layout.addWidget(label)
            self.labels.append(label)
        self.current: int = -1
        self.show_phase(-1)

    def show_phase(self, index: int, *, stopped: bool = False) -> None:
        """Light phase ``index`` (-1: none yet; ``len(PHASES)``: all done)."""
        self.current = index
        for i, label in enumerate(self.labels):
            if i < index:
                label.setStyleSheet(_DONE)
            elif i == index:
                label.setStyleSheet(_BAD if stopped else _NOW)
            else:
                label.setStyleSheet(_TODO)

    def lit_text(self) -> str:
        """The current phase's text ("" if none)."""
        if 0 <= self.current < len(self.labels):
            return self.labels[self.current].text()
        return ""
