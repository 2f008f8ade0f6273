"""The Sessions pane: the session files in the session folder, newest first, to review.

Double-click (or *Review*) opens one in a review window; *Other file…* asks for any file.
The folder is listed when the pane is shown and on *Refresh* (a directory listing, no file
is opened), so it never slows the live display.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

from PySide6 import QtCore, QtWidgets

from spectrogui.core.session import SESSION_SUFFIX

__all__ = ["SessionList", "list_sessions"]


def list_sessions(folder: str | Path) -> list[tuple[Path, float, int]]:
    """``(path, modified time in s since the epoch, size in bytes)`` of the session files
    in ``folder``, newest first; an absent or unreadable folder lists none."""
    found = []
    try:
        for path in Path(folder).glob(f"*{SESSION_SUFFIX}"):
            try:
                st = path.stat()
            except OSError:
                continue
            found.append((path, st.st_mtime, st.st_size))
    except OSError:
        return []
    return sorted(found, key=lambda row: row[1], reverse=True)


def _size_text(size: int) -> str:
    mb = size / 1e6
    return f"{mb:.1f} MB" if mb >= 0.1 else f"{size / 1e3:.0f} kB"


class SessionList(QtWidgets.QWidget):
    """Sessions of ``folder()`` (called at each listing: the folder setting may change);
    ``review(path)`` opens one, ``choose()`` asks for another file."""

    def __init__(
        self,
        folder: Callable[[], str | Path],
        review: Callable[[Path], object],
        choose: Callable[[], object],
        parent: QtWidgets.QWidget | None = None,
    ) -> None:
        super().__init__(parent)
        self.setObjectName("sessionList")
        self.folder = folder
        self.review = review
        self.folder_label = QtWidgets.QLabel("")
        self.folder_label.setWordWrap(True)
        self.list = QtWidgets.QListWidget()
        self.list.setObjectName("sessionListView")
        self.list.itemActivated.connect(lambda _item: self.open_selected())
        self.list.currentRowChanged.connect(lambda _row: self._sync_buttons())
        self.review_button = QtWidgets.QPushButton("Review")
        self.review_button.setToolTip("Open the selected session in a review window")
        self.review_button.clicked.connect(self.open_selected)
        self.other_button = QtWidgets.QPushButton("Other file…")
        self.other_button.clicked.connect(lambda: choose())
        self.refresh_button = QtWidgets.QPushButton("Refresh")
        self.refresh_button.clicked.connect(self.refresh)
        buttons = QtWidgets.QHBoxLayout()
        for b in (self.review_button, self.other_button, self.refresh_button):
            buttons.addWidget(b)
        layout = QtWidgets.QVBoxLayout(self)
        layout.addWidget(self.folder_label)
        layout.addWidget(self.list, 1)
        layout.addLayout(buttons)
        self.refresh()

    def refresh(self) -> None:
        """List the folder again (the selection stays on the same file when it is there)."""
        folder = Path(self.folder())
        current = self.selected()
        rows = list_sessions(folder)
        self.list.clear()
        for path, mtime, size in rows:
            when = time.strftime("%Y-%m-%d %H:%M", time.localtime(mtime))
            item = QtWidgets.QListWidgetItem(f"{path.name}\n{when} · {_size_text(size)}")
            item.setData(QtCore.Qt.ItemDataRole.UserRole, str(path))
            item.setToolTip(str(path))
            self.list.addItem(item)
            if current is not None and path == current:
                self.list.setCurrentItem(item)
        if self.list.currentRow() < 0 and rows:
            self.list.setCurrentRow(0)
        n = len(rows)
        self.folder_label.setText(
            f"{n} session{'s' if n != 1 else ''} in {folder}" if n else f"No sessions in {folder}"
        )
        self._sync_buttons()

    def selected(self) -> Path | None:
        """The selected session file, if any."""
        item = self.list.currentItem()
        return Path(item.data(QtCore.Qt.ItemDataRole.UserRole)) if item is not None else None

    def open_selected(self) -> None:
        """Open the selected session in a review window."""
        path = self.selected()
        if path is not None:
            self.review(path)

    def _sync_buttons(self) -> None:
        self.review_button.setEnabled(self.selected() is not None)

    def showEvent(self, event) -> None:  # noqa: N802 (Qt API)
        super().showEvent(event)
        self.refresh()
