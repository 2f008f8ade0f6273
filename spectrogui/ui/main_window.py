"""The main window: docked panes around the live spectrum, fed by a display timer.

The window pulls the newest samples from the hub's ring buffers about 30 times a second and
redraws what changed; it never waits on a device. Panes pull their domain object's
versioned snapshot on the same tick and redraw only when its ``version`` moved; nothing here
advances domain state (the plan run and the calibration flow advance by themselves in
core). Installers add panes, menus, stop keys and shutdown hooks through the public
:class:`~spectrogui.ui.pane_host.PaneHost` methods. Layout (dock positions, sizes) is saved to
QSettings every few seconds when it changed and on close, so a crash keeps it too.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

from PySide6 import QtCore, QtGui, QtWidgets

from spectrogui.app import AppContext
from spectrogui.core.acquisition.hub import ENDOSCOPE, SCENE, SPECTRUM
from spectrogui.core.spectra.display import DisplayMode
from spectrogui.ui.calibration_panel import CalibrationPanel
from spectrogui.ui.camera_view import CameraView
from spectrogui.ui.device_settings_panel import DeviceSettingsPanel
from spectrogui.ui.gui_thread_gc import GuiThreadCollection
from spectrogui.ui.help import install_help
from spectrogui.ui.live import install_training_and_live
from spectrogui.ui.pane_host import DockArea
from spectrogui.ui.recording_panel import RecordingPanel
from spectrogui.ui.review import open_review, open_session_dialog
from spectrogui.ui.sim_table_panel import SimTablePanel
from spectrogui.ui.spectrum_plot import SpectrumPlot
from spectrogui.ui.status_bar import DeviceStatusBar
from spectrogui.ui.window_layout import WindowLayout
from spectrogui.ui.window_title import window_title
from spectrogui.ui.wizard.install import install_wizard
from spectrogui.ui.workspaces import install_workspaces

log = logging.getLogger(__name__)

__all__ = ["MainWindow", "DockArea"]

DISPLAY_HZ = 30
STATUS_EVERY_TICKS = 6  # status bar and panels at 5 Hz: numbers people read, not watch
LAYOUT_VERSION = 5  # 3: STOP bar, tabbed left docks, scrolling panes; 4: workspaces; 5: tall left
LEFT_COLUMN_PX = 320  # the control column's least width (wider when its forms need it)


class MainWindow(QtWidgets.QMainWindow):
    """SpectroGUI's main window for one :class:`AppContext`.

    Owns the context's life cycle from :meth:`start` to close: closing the window stops
    every acquisition thread and closes every device.
    """

    def __init__(self, ctx: AppContext, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.ctx = ctx
        # cycles (with their Qt widgets) are collected here, never on a device thread
        self.gui_gc = GuiThreadCollection()
        self.gui_gc.start()
        self.setWindowTitle(window_title(ctx.rig))
        self.setObjectName("SpectroGUIMainWindow")
        self.setDockOptions(
            QtWidgets.QMainWindow.DockOption.AnimatedDocks
            | QtWidgets.QMainWindow.DockOption.AllowNestedDocks
            | QtWidgets.QMainWindow.DockOption.AllowTabbedDocks
        )
        self.layout_keeper = WindowLayout(self, ctx.home / "window.ini", "window", LAYOUT_VERSION)
        self._shut_down = False
        self._last_spectrum_seq = -1
        self._tick = 0

        self.spectrum_plot = SpectrumPlot(ctx.hub.wavelengths, ctx.settings)
        self.setCentralWidget(self.spectrum_plot)
        self.scene_view = CameraView("Scene camera")
        self.endoscope_view = CameraView("Endoscope")
        self.device_panel = DeviceSettingsPanel(ctx.settings)
        self.calibration_panel = CalibrationPanel(
            ctx.calibration, ctx.settings["calibration.max_age_min"]
        )
        self.calibration_panel.calibrationChanged.connect(self._calibration_changed)
        self.spectrum_plot.set_calibration(ctx.calibration.calibration)
        self.recording_panel = RecordingPanel(
            ctx.recording,
            ctx.settings,
            ctx.current_taxonomy(),
            calibration=lambda: ctx.calibration.calibration,
            review=lambda path: open_review(path, home=ctx.home, taxonomy=ctx.current_taxonomy()),
        )

        self.docks: dict[str, QtWidgets.QDockWidget] = {}
        self._dock_home: dict[str, tuple] = {}  # key -> (area, tab_with) for Reset layout
        self._menus: dict[str, QtWidgets.QMenu] = {}
        self._shutdown_hooks: list[Callable[[], None]] = []
        self._quit_checks: list[Callable[[], str | None]] = []
        #: Keyboard shortcuts that stop the arm anywhere in the window (:meth:`add_stop_key`).
        self.stop_keys: list[QtGui.QShortcut] = []
        self._tabs_pending = False
        self.stop_bar = self._make_stop_bar()
        self._build_menus()
        self.add_dock("scene", "Scene camera", self.scene_view, DockArea.RIGHT, scroll=False)
        self.add_dock(
            "endoscope", "Endoscope camera", self.endoscope_view, DockArea.RIGHT, scroll=False
        )
        self.add_dock("calibration", "Calibration", self.calibration_panel, DockArea.LEFT)
        self.add_dock(
            "device", "Spectrometer", self.device_panel, DockArea.LEFT, tab_with="calibration"
        )
        self.add_dock("recording", "Recording", self.recording_panel, DockArea.LEFT)
        self.sim_panel: SimTablePanel | None = None
        if ctx.world is not None:
            self.sim_panel = SimTablePanel(ctx.world, ctx.manual)
            self.add_dock(
                "sim", "Simulated table", self.sim_panel, DockArea.LEFT, tab_with="recording"
            )

        self.status = DeviceStatusBar(ctx.hub.streams)
        self.setStatusBar(self.status)
        self.wizard, self.labelling_panel, self.waypoints_panel = install_wizard(self, ctx)
        self.training_tab, self.live_panel = install_training_and_live(self, ctx)
        self.workspaces = install_workspaces(self, ctx)  # Collect/Review/Train/Demo, Alt+1..4
        install_help(self, ctx)  # Help: guide, log file/folder, About; the error dialog
        self._fit_screen()
        self._dock_corners()
        self._restore_layout()

        self.display_timer = QtCore.QTimer(self)
        self.display_timer.setInterval(int(1000 / DISPLAY_HZ))
        self.display_timer.timeout.connect(self.refresh)

    def _fit_screen(self) -> None:
        """Start at 1400x860 or the screen's free area, whichever is smaller."""
        screen = self.screen() or QtGui.QGuiApplication.primaryScreen()
        free = screen.availableGeometry() if screen is not None else QtCore.QRect(0, 0, 1400, 860)
        self.resize(min(1400, free.width()), min(860, free.height()))

    def _dock_corners(self) -> None:
        """The left column runs the window's full height (the wizard's forms get it on a
        768 px screen); the bottom panes (live, training) span the middle and the right."""
        self.setCorner(
            QtCore.Qt.Corner.BottomLeftCorner, QtCore.Qt.DockWidgetArea.LeftDockWidgetArea
        )

    # -- construction ----------------------------------------------------------------------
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
        """Add ``widget`` as the pane ``key`` (unique; it names the pane in the saved
        layout) titled ``title``, in ``area`` or as a tab beside the pane ``tab_with``
        (remembered, so *Reset layout* puts it back there). Its show/hide toggle goes into
        the View menu. ``scroll``: the pane scrolls in its dock (forms); False for a pane
        that scales to any size (video, plots). Returns the dock; :attr:`docks` ``[key]``
        finds it later."""
        if key in self.docks:
            raise ValueError(f"the window already has a pane {key!r}")
        if tab_with is not None and tab_with not in self.docks:
            raise ValueError(f"no pane {tab_with!r} to put {key!r} beside")
        area = DockArea(area)
        dock = QtWidgets.QDockWidget(title, self)
        dock.setObjectName(f"dock_{key}")  # saveState() identifies docks by objectName
        # A pane scrolls inside its dock rather than forcing its full height on the window:
        # the window then fits a 1366x768 screen with every pane reachable.
        dock.setWidget(_scrolling(widget) if scroll else widget)
        # Tabs are made once the window is shown (tabify_home): QMainWindow (Qt 6.x) leaves
        # stale, visible tab bars behind when docks of several areas are tabified before.
        self.addDockWidget(self._dock_home[tab_with][0].qt if tab_with else area.qt, dock)
        self.docks[key] = dock
        self._dock_home[key] = (area, tab_with)
        self.menu("View").insertAction(self._view_panes_end, dock.toggleViewAction())
        return dock

    def menu(self, name: str) -> QtWidgets.QMenu:
        """The menu-bar menu ``name`` ("File", "View", "Calibration", "Recording", "Help",
        or one an installer adds, e.g. "Grasp"), created when it does not exist yet: before
        Help, with ``&`` before its first letter unless ``name`` has a ``&`` of its own.
        Add actions to it with ``addAction``."""
        plain = name.replace("&", "")
        found = self._menus.get(plain)
        if found is not None:
            return found
        created = QtWidgets.QMenu(name if "&" in name else "&" + name, self)
        created.setObjectName(f"menu_{plain}")
        help_menu = self._menus.get("Help")
        if help_menu is not None:
            self.menuBar().insertMenu(help_menu.menuAction(), created)
        else:
            self.menuBar().addMenu(created)
        self._menus[plain] = created
        return created

    def add_stop_button(self, button: QtWidgets.QAbstractButton) -> None:
        """Put ``button`` (the arm's STOP) into the window's STOP bar: a fixed bar above
        the panes that cannot be closed, moved or scrolled away."""
        button.setParent(None)
        button.setSizePolicy(
            QtWidgets.QSizePolicy.Policy.Expanding, QtWidgets.QSizePolicy.Policy.Fixed
        )
        self.stop_bar.addWidget(button)

    def add_stop_key(self, key: str | QtGui.QKeySequence, stop: Callable[[], None]):
        """Make ``key`` call ``stop`` anywhere in the window (the arm's Stop: Esc, Space;
        a text field with focus keeps its own keys). Returns the shortcut, also kept in
        :attr:`stop_keys`."""
        shortcut = QtGui.QShortcut(QtGui.QKeySequence(key), self)
        shortcut.setContext(QtCore.Qt.ShortcutContext.WindowShortcut)
        shortcut.activated.connect(stop)
        self.stop_keys.append(shortcut)
        return shortcut

    def add_shutdown_hook(self, hook: Callable[[], None]) -> None:
        """Call ``hook()`` when the window shuts down, before the context stops its threads
        and devices (a pane stops its timers and workers there). Hooks run once, in order."""
        self._shutdown_hooks.append(hook)

    def add_quit_check(self, check: Callable[[], str | None]) -> None:
        """Before quitting (Ctrl+Q, File > Quit, the window's close button) call
        ``check()``; a text it returns (a plan is open...) is asked: quit anyway?"""
        self._quit_checks.append(check)

    def request_quit(self) -> bool:
        """Quit unless a quit check asks and the operator says No; True if closed."""
        if not self._may_quit():
            return False
        self.close()
        return True

    def _may_quit(self) -> bool:
        questions = []
        for check in self._quit_checks:
            try:
                question = check()
            except Exception:  # a pane's bug must not keep the app from quitting
                log.exception("main window: a quit check failed")
                question = None
            if question:
                questions.append(question)
        if not questions:
            return True
        yes, no = QtWidgets.QMessageBox.StandardButton.Yes, QtWidgets.QMessageBox.StandardButton.No
        box = QtWidgets.QMessageBox(
            QtWidgets.QMessageBox.Icon.Warning,
            "Quit SpectroGUI?",
            "\n\n".join(questions) + "\n\nQuit anyway?",
            yes | no,
            self,
        )
        box.setObjectName("quitQuestion")
        box.setDefaultButton(no)
        return box.exec() == yes

    def _make_stop_bar(self) -> QtWidgets.QToolBar:
        """The STOP bar: a toolbar at the top that has no close, move or hide handle."""
        bar = QtWidgets.QToolBar("STOP", self)
        bar.setObjectName("stopBar")
        bar.setMovable(False)
        bar.setFloatable(False)
        bar.toggleViewAction().setVisible(False)
        bar.toggleViewAction().setEnabled(False)  # not in the window's context menu
        bar.setContextMenuPolicy(QtCore.Qt.ContextMenuPolicy.PreventContextMenu)
        self.addToolBar(QtCore.Qt.ToolBarArea.TopToolBarArea, bar)
        return bar

    def _build_menus(self) -> None:
        for name in ("File", "View", "Calibration", "Recording", "Help"):
            self.menu(name)  # in this order; installers' menus go before Help
        file_menu = self.menu("File")
        open_action = file_menu.addAction("&Open session\u2026")
        open_action.setShortcut(QtGui.QKeySequence.StandardKey.Open)
        open_action.triggered.connect(
            lambda: open_session_dialog(self, self.ctx.home, taxonomy=self.ctx.current_taxonomy())
        )
        file_menu.addSeparator()
        quit_action = file_menu.addAction("&Quit")
        # Ctrl+Q even where the platform names no Quit key (offscreen, bare X servers)
        quit_keys = QtGui.QKeySequence.keyBindings(QtGui.QKeySequence.StandardKey.Quit)
        quit_action.setShortcuts(quit_keys or [QtGui.QKeySequence("Ctrl+Q")])
        quit_action.triggered.connect(self.request_quit)

        view = self.menu("View")
        group = QtGui.QActionGroup(self)
        self.mode_actions: dict[DisplayMode, QtGui.QAction] = {}
        for i, mode in enumerate(DisplayMode, start=1):
            act = view.addAction(mode.label)
            act.setCheckable(True)
            act.setShortcut(QtGui.QKeySequence(f"Ctrl+{i}"))
            act.triggered.connect(lambda _c=False, m=mode: self.set_display_mode(m))
            group.addAction(act)
            self.mode_actions[mode] = act
        self._sync_mode_actions()
        self.ctx.settings["display.mode"].add_listener(
            lambda _v: QtCore.QMetaObject.invokeMethod(
                self, "_sync_mode_actions", QtCore.Qt.ConnectionType.QueuedConnection
            )
        )
        view.addSeparator()
        self._view_panes_end = view.addSeparator()  # add_dock puts pane toggles before it
        reset = view.addAction("Reset layout")
        reset.triggered.connect(self.reset_layout)
        full = view.addAction("Full screen")
        full.setShortcut(QtGui.QKeySequence("F11"))
        full.triggered.connect(
            lambda: self.showNormal() if self.isFullScreen() else self.showFullScreen()
        )

        cal = self.menu("Calibration")
        start = cal.addAction("Start calibration")
        start.setShortcut(QtGui.QKeySequence("Ctrl+K"))
        start.triggered.connect(self._start_calibration)
        record = cal.addAction("Record reference")
        record.setShortcut(QtGui.QKeySequence("Ctrl+R"))
        record.triggered.connect(self.calibration_panel.record)

        rec = self.menu("Recording")
        rec.addAction("Record to session…").triggered.connect(self.recording_panel.choose_file)
        trial = rec.addAction("Start / stop trial")
        trial.setShortcut(QtGui.QKeySequence("Ctrl+T"))
        trial.triggered.connect(self.recording_panel.toggle_trial)
        rec.addAction("Stop recording").triggered.connect(self.recording_panel.stop_recording)

        help_menu = self.menu("Help")
        keys = help_menu.addAction("Keyboard shortcuts")
        keys.setShortcut(QtGui.QKeySequence.StandardKey.HelpContents)
        keys.triggered.connect(self._show_shortcuts)

    def _start_calibration(self) -> None:
        """Calibration > Start (Ctrl+K): bring the calibration pane to the front (it shares
        a tab with the spectrometer's), begin, and give its Record button the keys."""
        dock = self.docks["calibration"]
        dock.show()
        dock.raise_()
        self.calibration_panel.start()
        self.calibration_panel.record_button.setFocus()

    @QtCore.Slot()
    def _sync_mode_actions(self) -> None:
        mode = DisplayMode(self.ctx.settings["display.mode"].value)
        self.mode_actions[mode].setChecked(True)

    def set_display_mode(self, mode: DisplayMode) -> None:
        """Switch the plot to ``mode`` (also Ctrl+1/2/3)."""
        self.ctx.settings["display.mode"].set(DisplayMode(mode).value)
        idx = self.spectrum_plot.mode_combo.findData(DisplayMode(mode).value)
        self.spectrum_plot.mode_combo.setCurrentIndex(idx)

    def _show_shortcuts(self) -> None:
        QtWidgets.QMessageBox.information(
            self,
            "Keyboard shortcuts",
            (
                "Ctrl+1 / Ctrl+2 / Ctrl+3: raw counts / dark-corrected / reflectance\n"
                "Ctrl+K: start calibration\nCtrl+R: record the reference asked for\n"
                "Ctrl+T: start / stop a trial\nCtrl+O: open a session for review\n"
                "Ctrl+Return: start the wizard's next trial\nEsc or Space: stop the arm\n"
                "Ctrl+L: pick the class (type, arrows, Enter)\n"
                "Ctrl+Shift+T / Ctrl+Shift+L: training / live classification\n"
                "Alt+1 / Alt+2 / Alt+3 / Alt+4: workspace Collect / Review / Train / Demo\n"
                "F11: full screen\nCtrl+Q: quit"
            ),
        )

    # -- life cycle ----------------------------------------------------------------------------
    def start(self) -> None:
        """Start acquisition and the display timer."""
        self.ctx.start()
        self._refresh_status()  # device names and settings on screen from the start
        self.display_timer.start()
        self.layout_keeper.start()

    def shutdown(self) -> None:
        """Stop timers, save the layout, stop all threads and close devices. Idempotent."""
        if self._shut_down:
            return
        self._shut_down = True
        self.display_timer.stop()
        self.layout_keeper.stop()
        hooks, self._shutdown_hooks = self._shutdown_hooks, []
        for hook in hooks:
            try:
                hook()
            except Exception:  # one pane's bug must not keep the devices running
                log.exception("main window: a shutdown hook failed")
        self.ctx.shutdown()
        self.gui_gc.stop()  # its threads are joined: automatic collection is safe again

    def closeEvent(self, event: QtGui.QCloseEvent) -> None:  # noqa: N802 (Qt API)
        # The window manager's close button asks like Ctrl+Q; close() from code does not.
        if event.spontaneous() and not self._shut_down and not self._may_quit():
            event.ignore()
            return
        self.hide()  # the window goes at once; threads are joined behind it
        self.shutdown()
        super().closeEvent(event)

    # -- layout persistence ------------------------------------------------------------------
    def _restore_layout(self) -> None:
        if not self.layout_keeper.restore():
            self._tabs_pending = True
            self._default_sizes()

    def tabify_home(self) -> None:
        """Tab the docks that share a place by default (the workspace raises its own)."""
        for key, (_area, tab_with) in self._dock_home.items():
            if tab_with is not None:
                self.tabifyDockWidget(self.docks[tab_with], self.docks[key])

    def showEvent(self, event: QtGui.QShowEvent) -> None:  # noqa: N802 (Qt API)
        super().showEvent(event)
        if self._tabs_pending:
            self._tabs_pending = False
            self.workspaces.arrange(place=False)

    def createPopupMenu(self) -> QtWidgets.QMenu:  # noqa: N802 (Qt API)
        """The panes' context menu, without an entry that would hide the STOP bar."""
        menu = super().createPopupMenu()
        if menu is not None:
            menu.removeAction(self.stop_bar.toggleViewAction())
        return menu

    def _default_sizes(self) -> None:
        """Control column as wide as its widest form needs (up to 38 % of the window),
        camera column for 4:3 video (up to 21 %), calibration short above the wizard."""
        horizontal = QtCore.Qt.Orientation.Horizontal
        width = max(self.width(), 800)
        left_area = QtCore.Qt.DockWidgetArea.LeftDockWidgetArea
        scroll_bar = self.style().pixelMetric(QtWidgets.QStyle.PixelMetric.PM_ScrollBarExtent)
        needed = max(
            (
                d.widget().widget().minimumSizeHint().width() + scroll_bar + 16
                for d in self.docks.values()
                if self.dockWidgetArea(d) == left_area and d.isVisibleTo(self)
            ),
            default=LEFT_COLUMN_PX,
        )
        left = min(max(LEFT_COLUMN_PX, needed), int(0.38 * width))
        self.resizeDocks([self.docks["scene"]], [min(420, int(0.21 * width))], horizontal)
        self.resizeDocks([self.docks["calibration"]], [left], horizontal)
        calibration, wizard = self.docks["calibration"], self.docks.get("wizard")
        if wizard is not None and calibration.isVisibleTo(self) and wizard.isVisibleTo(self):
            self.resizeDocks([calibration], [200], QtCore.Qt.Orientation.Vertical)

    def reset_layout(self) -> None:
        """Put the current workspace back as it starts: each of its panes shown, docked in
        its place (View > Reset layout)."""
        self.workspaces.arrange(place=True)

    def place_docks_home(self) -> None:
        """Dock every pane (un-floated, shown) in the place it was added to."""
        for dock in self.docks.values():
            dock.setFloating(False)
            self.removeDockWidget(dock)
        for key, dock in self.docks.items():
            area, tab_with = self._dock_home[key]
            self.addDockWidget((self._dock_home[tab_with][0] if tab_with else area).qt, dock)
            dock.show()

    def settle_layout(self) -> None:
        """After docks were re-tabbed: hide stale tab bars now and once the layout settled,
        restore the default sizes and save."""
        self._hide_stale_tab_bars()
        QtCore.QTimer.singleShot(50, self, self._hide_stale_tab_bars)

    def _bar_beside_its_docks(self, bar: QtWidgets.QTabBar) -> bool:
        """Whether ``bar`` lies against the edge of a shown pane it has a tab for (as the
        live bar of a tab group does)."""
        titles = {bar.tabText(i) for i in range(bar.count())}
        g = bar.geometry()
        for dock in self.docks.values():
            if dock.windowTitle() not in titles or not dock.isVisible():
                continue
            d = dock.geometry()
            if abs(g.left() - d.left()) <= 2 and (
                abs(g.top() - d.bottom()) <= 6 or abs(g.bottom() - d.top()) <= 6
            ):
                return True
        return False

    def _hide_stale_tab_bars(self) -> None:
        """Hide tab bars QMainWindow left behind after re-tabbing: empty ones, and ones
        showing part of a group that a later bar shows whole."""
        bars = [
            b
            for b in self.findChildren(QtWidgets.QTabBar)
            if b.parent() is self and b.isVisibleTo(self)
        ]
        tabs = [{b.tabText(i) for i in range(b.count())} for b in bars]
        stale = set()
        for i in range(len(bars)):
            later = tabs[i + 1 :]
            if not tabs[i] or any(tabs[i] < other for other in later):
                stale.add(i)
        # Two bars with the same tabs: the one QMainWindow placed at the edge of its
        # panes is live, the other was left where the group used to be.
        for i in range(len(bars)):
            twins = [j for j in range(len(bars)) if j not in stale and tabs[j] == tabs[i]]
            if len(twins) > 1:
                beside = [j for j in twins if self._bar_beside_its_docks(bars[j])]
                stale.update(j for j in twins if j not in (beside or twins[-1:]))
        for i in stale:
            bars[i].hide()
        self._default_sizes()
        self.layout_keeper.save()

    # -- display ---------------------------------------------------------------------------------
    def _calibration_changed(self) -> None:
        self.spectrum_plot.set_calibration(self.ctx.calibration.calibration)
        if (
            self.ctx.calibration.calibration is not None
            and self.spectrum_plot.mode is DisplayMode.RAW
        ):
            self.set_display_mode(DisplayMode.REFLECTANCE)

    def refresh(self) -> None:
        """Pull the newest samples and redraw what changed (the display timer's tick); each
        pane's ``refresh`` returns at once when its snapshot did not move."""
        hub = self.ctx.hub
        sample = hub.latest(SPECTRUM)
        if sample is not None and sample.seq != self._last_spectrum_seq:
            self._last_spectrum_seq = sample.seq
            reading = sample.data
            self.spectrum_plot.show_spectrum(reading.counts, reading.integration_time_ms)
        for stream, view in ((SCENE, self.scene_view), (ENDOSCOPE, self.endoscope_view)):
            frame = hub.latest(stream)
            if frame is not None:
                view.show_frame(frame.data.image, frame.t_ns, frame.seq)
        self.calibration_panel.refresh()
        self.recording_panel.refresh()
        self.wizard.refresh()
        if self.sim_panel is not None:
            self.sim_panel.refresh()  # follows the world at once (calibration moves things)
        self._tick += 1
        if self._tick % STATUS_EVERY_TICKS == 0:
            self._refresh_status()
        for event in hub.drain_events():
            if event.kind == "error":
                self.status.showMessage(event.message, 10000)
        for message in self.ctx.manual.drain_messages():
            self.status.showMessage(message, 10000)

    def _refresh_status(self) -> None:
        """Numbers people read rather than watch: status bar, applied settings."""
        hub = self.ctx.hub
        stats = hub.stats()
        for stream, view in ((SCENE, self.scene_view), (ENDOSCOPE, self.endoscope_view)):
            st = stats[stream]
            if st.state != "running" and st.error:
                view.show_message(st.error)
        self.status.update_stats(stats, hub.identities())
        self.device_panel.show_applied(*hub.spectrometer_settings(), hub.identities().get(SPECTRUM))


def _scrolling(widget: QtWidgets.QWidget) -> QtWidgets.QScrollArea:
    """``widget`` in a frameless scroll area that resizes it (its pane's dock content)."""
    area = QtWidgets.QScrollArea()
    area.setObjectName(f"scroll_{widget.objectName() or type(widget).__name__}")
    area.setWidgetResizable(True)
    area.setFrameShape(QtWidgets.QFrame.Shape.NoFrame)
    area.setWidget(widget)
    return area
