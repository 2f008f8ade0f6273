"""A main window's layout kept in an INI file: geometry, docks and splitters.

:class:`WindowLayout` restores the layout when a window opens, saves it every few seconds
while it changes (its own timer, so a crash keeps the last arrangement) and when the window
shuts down. Used by the main window and the review window.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from PySide6 import QtCore, QtWidgets

__all__ = ["WindowLayout"]


class WindowLayout(QtCore.QObject):
    """Layout of ``window`` under ``group`` in the INI file ``path`` (None: not kept).

    ``version``: the dock layout's version (a saved state of another version is ignored);
    ``splitters``: extra splitters to keep, by key. :meth:`restore` returns False when there
    was nothing usable to restore (the caller then applies its defaults). :meth:`start`
    begins saving every ``interval_ms`` when the layout changed; :meth:`stop` stops that and
    saves once more.
    """

    def __init__(
        self,
        window: QtWidgets.QMainWindow,
        path: str | Path | None,
        group: str,
        version: int,
        *,
        splitters: Mapping[str, QtWidgets.QSplitter] | None = None,
        interval_ms: int = 3000,
    ) -> None:
        super().__init__(window)
        self.window = window
        self.group = group
        self.version = int(version)
        self.splitters = dict(splitters or {})
        self.settings = (
            QtCore.QSettings(str(path), QtCore.QSettings.Format.IniFormat)
            if path is not None
            else None
        )
        self._saved_state = b""
        self.timer = QtCore.QTimer(self)
        self.timer.setInterval(int(interval_ms))
        self.timer.timeout.connect(self.save_if_changed)

    def restore(self) -> bool:
        """Apply the saved geometry, docks and splitters; False if no dock state applied."""
        if self.settings is None:
            return False
        geometry = self.settings.value(f"{self.group}/geometry")
        if geometry is not None:
            self.window.restoreGeometry(geometry)
        for key, splitter in self.splitters.items():
            value = self.settings.value(f"{self.group}/{key}")
            if value is not None:
                splitter.restoreState(value)
        state = self.settings.value(f"{self.group}/state")
        return state is not None and self.window.restoreState(state, self.version)

    def save(self) -> None:
        """Write the layout now."""
        if self.settings is None:
            return
        state = self.window.saveState(self.version)
        self.settings.setValue(f"{self.group}/geometry", self.window.saveGeometry())
        self.settings.setValue(f"{self.group}/state", state)
        for key, splitter in self.splitters.items():
            self.settings.setValue(f"{self.group}/{key}", splitter.saveState())
        self.settings.sync()
        self._saved_state = bytes(state)

    def save_if_changed(self) -> None:
        """Write the layout if the docks moved since the last save."""
        if bytes(self.window.saveState(self.version)) != self._saved_state:
            self.save()

    def start(self) -> None:
        """Save every few seconds from now on when the layout changed."""
        self.timer.start()

    def stop(self) -> None:
        """Stop the periodic saving and save once more."""
        self.timer.stop()
        self.save()
