"""The decision banner: the class decided for this grasp, in big letters, with confidence.

Shown once the belief passes kappa (or after n samples); cleared when the next trial starts
(the engine's snapshot then carries no decision); greyed as "Last: ..." once the object
left (the fingers let go, or it was out of view for a while).
"""

from __future__ import annotations

from PySide6 import QtCore, QtGui, QtWidgets

from spectrogui.core.taxonomy.classes import Taxonomy

__all__ = ["DecisionBanner", "FittingLabel"]


class FittingLabel(QtWidgets.QLabel):
    """A word-wrapped label that takes the height its pane gives it.

    A pane in a scroll area with a height-for-width child is made as tall as it *prefers*
    (here: the belief plots' full size hint), which scrolls the plots out of a dock that
    fits the screen.
    """

    def __init__(self, text: str = "", parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(text, parent)
        self.setWordWrap(True)

    def hasHeightForWidth(self) -> bool:  # noqa: N802 (Qt API)
        return False


class DecisionBanner(FittingLabel):
    """``show_snapshot(snapshot)`` shows the decision (display name, confidence, time) on
    the variety's colour, or, before a decision, what the classifier is doing."""

    def __init__(self, taxonomy: Taxonomy, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__("", parent)
        self.setObjectName("decisionBanner")
        self.taxonomy = taxonomy
        self.setAlignment(QtCore.Qt.AlignmentFlag.AlignCenter)
        self.setMinimumHeight(56)
        font = self.font()
        font.setPointSizeF(max(font.pointSizeF(), 9.0) * 2.0)
        font.setBold(True)
        self.setFont(font)
        self.decision: str | None = None
        self._style = ""
        self._restyle("#eeeeee", "#555555")

    def _restyle(self, background: str, foreground: str) -> None:
        style = (
            f"QLabel#decisionBanner {{ background: {background}; color: {foreground}; "
            "border-radius: 6px; padding: 6px; }"
        )
        if style != self._style:
            self._style = style
            self.setStyleSheet(style)

    def show_snapshot(self, snap) -> None:
        """Update from a ``LiveSnapshot``."""
        if snap.decision is not None and getattr(snap, "released", False):
            # The object left (fingers opened, or out of view): greyed, until the next one.
            name = self.taxonomy.display_name(snap.decision)
            text = f"Last: {name} — {100 * (snap.confidence or 0.0):.0f}%"
            self._restyle("#eeeeee", "#777777")
        elif snap.decision is not None:
            name = self.taxonomy.display_name(snap.decision)
            conf = 100 * (snap.confidence or 0.0)
            n = snap.decided_after
            how = f" after {n} spectr{'um' if n == 1 else 'a'}"
            if snap.decided_by == "samples":
                how += " (below κ)"
            text = f"{name} — {conf:.0f}%{how}"
            colour = QtGui.QColor(self.taxonomy.colour(snap.decision))
            fg = "#000000" if colour.lightnessF() > 0.55 else "#ffffff"
            self._restyle(colour.name(), fg)
        elif getattr(snap, "unknown", False):
            text = f"Unknown material — {snap.n_unknown} spectra unlike the training data"
            self._restyle("#fff3cd", "#6b4e00")
        else:
            if snap.state == "classifying":
                text = f"Classifying… {snap.n_updates} spectra"
            else:
                # The headline only ("No model"): the panel's state line says the rest.
                text = (snap.message or snap.state).split(":", 1)[0]
            self._restyle("#eeeeee", "#555555")
        self.decision = snap.decision
        if self.text() != text:
            self.setText(text)
