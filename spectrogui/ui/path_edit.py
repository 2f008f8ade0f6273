"""A file-path field that shows a long path elided in the middle, not cut at its end.

A QLineEdit scrolled to the end shows only the path's tail, cut mid-folder; this one, while
it has no focus, draws ``/home/lab/…/day1/banana.sgsession`` (elided in the middle by
whole folders: the start and the file name stay) with the full path as its tooltip. With focus it edits the whole path
as any line edit; :meth:`text` is always the full path.
"""

from __future__ import annotations

from PySide6 import QtCore, QtGui, QtWidgets

__all__ = ["PathEdit", "elide_path"]

_MARGIN = 2  # QLineEdit's own horizontal text margin (qlineedit_p.h)


def elide_path(path: str, metrics: QtGui.QFontMetrics, width: int) -> str:
    """``path`` fitted into ``width`` px: whole if it fits; else whole folders left out in
    the middle (``/home/lab/…/day1/banana.sgsession``: the first folder and the file name
    always, then as many folders from both ends as fit); when even that is too wide,
    ``…/`` and the file name elided in its middle (Qt.ElideMiddle)."""
    if metrics.horizontalAdvance(path) <= width:
        return path
    sep = "\\" if "\\" in path and "/" not in path else "/"
    parts = path.split(sep)
    name = parts[-1]

    def fits(text: str) -> bool:
        return metrics.horizontalAdvance(text) <= width

    # parts[0] is "" for an absolute path: the head then starts with the first folder.
    head_n = 2 if parts[0] == "" else 1
    if len(parts) > head_n + 1:
        head, tail = parts[:head_n], parts[-1:]
        middle = parts[head_n:-1]
        best = None
        while True:
            shown = sep.join([*head, "…", *tail])
            if not fits(shown):
                break
            best = shown
            if not middle:
                break
            # Folders near the file name say more than those near the root: take the
            # nearest one first, then one from the start.
            if len(tail) <= len(head) - (parts[0] == ""):
                tail.insert(0, middle.pop())
            else:
                head.append(middle.pop(0))
        if best is not None:
            return best
    lead = "…" + sep if len(parts) > 1 else ""
    mode = QtCore.Qt.TextElideMode.ElideMiddle
    return lead + metrics.elidedText(name, mode, width - metrics.horizontalAdvance(lead))


class PathEdit(QtWidgets.QLineEdit):
    """A line edit for a path; :meth:`displayed_text` is what it shows now."""

    def __init__(self, text: str = "", parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(text, parent)
        self.textChanged.connect(self.setToolTip)
        self.setToolTip(text)

    def _text_rect(self) -> QtCore.QRect:
        opt = QtWidgets.QStyleOptionFrame()
        self.initStyleOption(opt)
        rect = self.style().subElementRect(
            QtWidgets.QStyle.SubElement.SE_LineEditContents, opt, self
        )
        rect = rect.marginsRemoved(self.textMargins())
        return rect.adjusted(_MARGIN, 0, -_MARGIN, 0)

    def displayed_text(self) -> str:
        """The path as drawn: whole while editing or when it fits, else elided in the
        middle to the field's width."""
        text = self.text()
        if self.hasFocus() or not text or self.echoMode() != QtWidgets.QLineEdit.EchoMode.Normal:
            return text
        return elide_path(text, self.fontMetrics(), self._text_rect().width())

    def paintEvent(self, event: QtGui.QPaintEvent) -> None:  # noqa: N802 (Qt API)
        shown = self.displayed_text()
        if shown == self.text():
            super().paintEvent(event)
            return
        painter = QtGui.QPainter(self)
        opt = QtWidgets.QStyleOptionFrame()
        self.initStyleOption(opt)
        self.style().drawPrimitive(
            QtWidgets.QStyle.PrimitiveElement.PE_PanelLineEdit, opt, painter, self
        )
        group = (
            QtGui.QPalette.ColorGroup.Active
            if self.isEnabled()
            else QtGui.QPalette.ColorGroup.Disabled
        )
        painter.setPen(self.palette().color(group, QtGui.QPalette.ColorRole.Text))
        painter.drawText(
            self._text_rect(),
            int(QtCore.Qt.AlignmentFlag.AlignVCenter | QtCore.Qt.AlignmentFlag.AlignLeft),
            shown,
        )
        painter.end()

    def focusOutEvent(self, event: QtGui.QFocusEvent) -> None:  # noqa: N802 (Qt API)
        super().focusOutEvent(event)
        self.update()  # redraw elided
