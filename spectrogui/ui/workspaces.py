"""Workspaces: the main window arranged for one job — Collect, Review, Train or Demo.

A workspace is the set of panes a job needs, which of them are in front and how large the
big ones are. One click on the workspace bar (beside STOP) or Alt+1..4 switches; the choice
is the setting ``window.workspace`` and so survives a restart (the window's saved layout
then restores the arrangement as it was left). *View > Reset layout* puts the current
workspace back as defined: every one of its panes shown, docked in its place.
"""

from __future__ import annotations

from dataclasses import dataclass

from PySide6 import QtCore, QtGui, QtWidgets

from spectrogui.core.settings import Setting, SettingsStore

__all__ = ["WORKSPACES", "Workspace", "WorkspaceBar", "workspace_setting"]


@dataclass(frozen=True)
class Workspace:
    """One job's arrangement of the main window's panes (keys of ``window.docks``).

    ``panes``: shown (None: every pane); ``front``: raised in their tab groups;
    ``tall``: (pane, share of the window's height) for the one pane sized on arrival;
    ``big_banner``: the live decision banner in large letters (a demo seen from afar);
    ``spectrum``: the live spectrum plot in the middle (False: the panes take its room).
    """

    key: str
    title: str
    shortcut: str
    tip: str
    panes: frozenset[str] | None
    front: tuple[str, ...]
    tall: tuple[str, float] | None = None
    big_banner: bool = False
    spectrum: bool = True


WORKSPACES: tuple[Workspace, ...] = (
    Workspace(
        "collect",
        "Collect",
        "Alt+1",
        "Calibrate and record: cameras, calibration, wizard, labelling and every other pane",
        None,
        ("calibration", "wizard", "endoscope", "live"),
        tall=("live", 0.4),
    ),
    Workspace(
        "review",
        "Review",
        "Alt+2",
        "Sessions to open for review and relabelling, the recording and the classes",
        frozenset({"sessions", "recording", "labelling"}),
        ("sessions", "labelling"),
    ),
    Workspace(
        "train",
        "Train",
        "Alt+3",
        "Train a model on sessions and try it on live spectra: the training tab fills the window",
        frozenset({"training", "live"}),
        ("training",),
        spectrum=False,
    ),
    Workspace(
        "demo",
        "Demo",
        "Alt+4",
        "Live classification for an audience: big belief chart and decision banner",
        frozenset({"live", "scene"}),
        ("live", "scene"),
        tall=("live", 0.68),
        big_banner=True,
    ),
)
_BY_KEY = {w.key: w for w in WORKSPACES}
BIG_BANNER_SCALE = 2.0  # the demo banner's letters against its normal (already large) ones


def workspace_setting(store: SettingsStore) -> Setting:
    """The persistent ``window.workspace`` setting in ``store`` (added once)."""
    name = "window.workspace"
    if name in store:
        return store[name]
    return store.add(
        Setting(name, "collect", choices=[w.key for w in WORKSPACES], label="Workspace")
    )


class WorkspaceBar(QtWidgets.QToolBar):
    """The workspace buttons of a main window ``win`` (exclusive, one checked), also in
    *View > Workspace* with their shortcuts.

    ``win`` provides ``docks``, ``place_docks_home()`` (every pane docked in its home
    place, shown), ``tabify_home()`` and ``settle_layout()``; ``banner`` is the live
    decision banner (None without live classification).
    """

    def __init__(self, win, setting: Setting, banner: QtWidgets.QWidget | None = None) -> None:
        super().__init__("Workspace", win)
        self.setObjectName("workspaceBar")
        self.win = win
        self.setting = setting
        self.banner = banner
        self._banner_font = banner.font() if banner is not None else None
        self._banner_height = banner.minimumHeight() if banner is not None else 0
        self.setMovable(False)
        self.setFloatable(False)
        self.toggleViewAction().setVisible(False)
        self.setToolButtonStyle(QtCore.Qt.ToolButtonStyle.ToolButtonTextOnly)
        self.group = QtGui.QActionGroup(self)
        self.group.setExclusive(True)
        self.actions_by_key: dict[str, QtGui.QAction] = {}
        for ws in WORKSPACES:
            act = QtGui.QAction(ws.title, self)
            act.setObjectName(f"workspace_{ws.key}")
            act.setCheckable(True)
            act.setShortcut(QtGui.QKeySequence(ws.shortcut))
            act.setShortcutContext(QtCore.Qt.ShortcutContext.WindowShortcut)
            act.setToolTip(f"{ws.tip} ({ws.shortcut})")
            act.triggered.connect(lambda _c=False, k=ws.key: self.switch(k))
            self.group.addAction(act)
            self.addAction(act)
            self.actions_by_key[ws.key] = act
        self.actions_by_key[self.current.key].setChecked(True)

    @property
    def current(self) -> Workspace:
        """The workspace chosen now."""
        return _BY_KEY.get(self.setting.value, WORKSPACES[0])

    def button(self, key: str) -> QtWidgets.QToolButton:
        """The bar's button of workspace ``key`` (what a person clicks)."""
        return self.widgetForAction(self.actions_by_key[key])

    def switch(self, key: str) -> None:
        """Make ``key`` the workspace (saved) and arrange the window for it."""
        self.setting.set(key)
        self.actions_by_key[key].setChecked(True)
        self.arrange(place=True)

    def arrange(self, *, place: bool) -> None:
        """Show the current workspace's panes, hide the others, raise its front panes and
        give its tall pane its share of the height. ``place``: first dock every pane back in
        its home place (un-floated) — Reset layout and a switch; False for a window whose
        panes were just added there."""
        ws = self.current
        win = self.win
        if place:
            win.place_docks_home()
        for key, dock in win.docks.items():
            dock.setVisible(ws.panes is None or key in ws.panes)
        win.tabify_home()
        for key in ws.front:
            dock = win.docks.get(key)
            if dock is not None and dock.isVisibleTo(win):
                dock.raise_()
        self.apply_look()
        win.settle_layout()
        # Once the docks are laid out: a size given before that is overridden.
        QtCore.QTimer.singleShot(60, win, self._size_tall_pane)

    def _size_tall_pane(self) -> None:
        ws, win = self.current, self.win
        if ws.tall is not None and ws.tall[0] in win.docks:
            dock = win.docks[ws.tall[0]]
            height = int(win.height() * ws.tall[1])
            win.resizeDocks([dock], [height], QtCore.Qt.Orientation.Vertical)

    def apply_look(self) -> None:
        """What the window's saved layout does not keep: whether the live spectrum plot
        is shown and how big the decision banner is, for the current workspace."""
        ws = self.current
        self.win.centralWidget().setVisible(ws.spectrum)
        self._style_banner(ws.big_banner)

    def _style_banner(self, big: bool) -> None:
        if self.banner is None or self._banner_font is None:
            return
        font = QtGui.QFont(self._banner_font)
        if big:
            font.setPointSizeF(self._banner_font.pointSizeF() * BIG_BANNER_SCALE)
        self.banner.setFont(font)
        self.banner.setMinimumHeight(
            int(self._banner_height * BIG_BANNER_SCALE) if big else self._banner_height
        )

    def menu_actions(self) -> list[QtGui.QAction]:
        """The workspace actions, for *View > Workspace*."""
        return list(self.actions_by_key.values())


def install_workspaces(win, ctx) -> WorkspaceBar:
    """Give the main window ``win`` (of the app context ``ctx``) its Sessions pane, the
    workspace bar at the top left (before STOP) and *View > Workspace*; returns the bar
    (``win.workspaces``). With ``ctx.demo`` (``--demo``) the Demo workspace is chosen."""
    from spectrogui.ui.pane_host import DockArea
    from spectrogui.ui.review import open_review, open_session_dialog
    from spectrogui.ui.session_list import SessionList

    def review(path):
        return open_review(path, home=ctx.home, taxonomy=ctx.current_taxonomy())

    sessions = SessionList(
        lambda: ctx.settings["recording.folder"].value,
        review,
        lambda: open_session_dialog(win, ctx.home, taxonomy=ctx.current_taxonomy()),
    )
    win.add_dock("sessions", "Sessions", sessions, DockArea.LEFT, tab_with="recording")
    setting = workspace_setting(ctx.settings)
    if getattr(ctx, "demo", False):
        setting.set("demo")
    live = getattr(win, "live_panel", None)
    bar = WorkspaceBar(win, setting, banner=live.banner if live is not None else None)
    bar.apply_look()  # also when the saved layout is restored instead of arranged
    win.insertToolBar(win.stop_bar, bar)
    view = win.menu("View")
    submenu = QtWidgets.QMenu("&Workspace", view)
    submenu.setObjectName("menu_Workspace")
    for act in bar.menu_actions():
        submenu.addAction(act)
    first = view.actions()[0] if view.actions() else None
    view.insertMenu(first, submenu)
    view.insertSeparator(first)
    win.session_list = sessions
    return bar
