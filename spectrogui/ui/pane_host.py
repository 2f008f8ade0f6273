"""What a pane installer gets from the main window: docks, menus, stop keys, shutdown.

Installers (``ui/wizard/install.py``, ``ui/live/install.py``, ...) add their panes through
this public surface of :class:`~spectrogui.ui.main_window.MainWindow` and nothing else, so
the window's layout code can change without them.
"""

from __future__ import annotations

import enum
from collections.abc import Callable
from typing import Protocol

from PySide6 import QtCore, QtGui, QtWidgets

__all__ = ["DockArea", "PaneHost"]


class DockArea(enum.Enum):
    """Where :meth:`PaneHost.add_dock` puts a pane."""

    LEFT = "left"
    RIGHT = "right"
    TOP = "top"
    BOTTOM = "bottom"

    @property
    def qt(self) -> QtCore.Qt.DockWidgetArea:
        """The Qt dock area."""
        return getattr(QtCore.Qt.DockWidgetArea, f"{self.name.title()}DockWidgetArea")


class PaneHost(Protocol):
    """The main window as an installer sees it."""

    #: The panes by key ("scene", "wizard", "live", ...).
    docks: dict[str, QtWidgets.QDockWidget]

    def add_dock(
        self,
        key: str,
        title: str,
        widget: QtWidgets.QWidget,
        area: DockArea = DockArea.LEFT,
        *,
        tab_with: str | None = None,
        scroll: bool = True,
    ) -> QtWidgets.QDockWidget:
        """Add ``widget`` as pane ``key`` (in a scroll area unless ``scroll`` is False);
        its toggle goes into the View menu."""
        ...

    def menu(self, name: str) -> QtWidgets.QMenu:
        """The menu-bar menu ``name``, created (before Help) when it does not exist."""
        ...

    def add_stop_button(self, button: QtWidgets.QAbstractButton) -> None:
        """Put ``button`` into the window's fixed STOP bar (always visible)."""
        ...

    def add_stop_key(
        self, key: str | QtGui.QKeySequence, stop: Callable[[], None]
    ) -> QtGui.QShortcut:
        """Make ``key`` call ``stop`` anywhere in the window."""
        ...

    def add_shutdown_hook(self, hook: Callable[[], None]) -> None:
        """Call ``hook()`` when the window shuts down, before the devices close."""
        ...

    def add_quit_check(self, check: Callable[[], str | None]) -> None:
        """Ask ``check()`` before the window quits; a text returned is put to the operator
        as a question (quit anyway?)."""
        ...
