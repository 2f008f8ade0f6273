"""The review window: one session file, its trial list, the trial view, annotation lists and
the class overview, in docks whose layout is kept in QSettings.

Everything that touches the file runs on the controller's worker thread; the window only
forwards what the user does and shows the answers. A session still being recorded is
followed by a poll timer.
"""

from __future__ import annotations

import logging
from pathlib import Path

from PySide6 import QtCore, QtGui, QtWidgets

from spectrogui.core.review import count_in_range, exclusion_rows, label_rows, note_rows
from spectrogui.core.taxonomy.classes import Taxonomy, default_taxonomy
from spectrogui.ui.gui_thread_gc import GuiThreadCollection
from spectrogui.ui.review.annotations import EventListPanel, NotesPanel
from spectrogui.ui.review.class_overview import ClassOverviewPanel
from spectrogui.ui.review.controller import ReviewController
from spectrogui.ui.review.decisions_panel import DecisionsPanel
from spectrogui.ui.review.relabel_dialog import RelabelDialog
from spectrogui.ui.review.trial_list import TrialListPanel
from spectrogui.ui.review.trial_view import TrialView
from spectrogui.ui.window_layout import WindowLayout

log = logging.getLogger(__name__)

__all__ = ["ReviewWindow", "POLL_INTERVAL_MS"]

POLL_INTERVAL_MS = 1000
LAYOUT_VERSION = 2  # 2: the adaptive decisions pane
_BOTTOM_DOCKS = ("history", "exclusions", "notes", "classes", "decisions")


class ReviewWindow(QtWidgets.QMainWindow):
    """Review and annotate the session file at ``path``.

    ``settings_path``: INI file for the window layout (default: none kept). ``author``:
    name recorded with annotations (default: the login name). ``poll_interval_ms``: how
    often to look for data another process records into the file. ``read_only``: True
    never writes to the file (annotations off); None decides by the file's permissions.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        settings_path: str | Path | None = None,
        taxonomy: Taxonomy | None = None,
        author: str | None = None,
        poll_interval_ms: int = POLL_INTERVAL_MS,
        read_only: bool | None = None,
        parent: QtWidgets.QWidget | None = None,
    ) -> None:
        super().__init__(parent)
        if parent is not None:
            self.setWindowFlag(QtCore.Qt.WindowType.Window, True)
        self.path = Path(path)
        self.gui_gc = GuiThreadCollection()  # cycles collected here, not on the worker
        self.gui_gc.start()
        self.taxonomy = taxonomy or default_taxonomy()
        self.setObjectName("SpectroGUIReviewWindow")
        self.setWindowTitle(f"{self.path.name} \u2014 SpectroGUI review")
        self.setDockOptions(
            QtWidgets.QMainWindow.DockOption.AnimatedDocks
            | QtWidgets.QMainWindow.DockOption.AllowNestedDocks
            | QtWidgets.QMainWindow.DockOption.AllowTabbedDocks
        )
        self.error_box: QtWidgets.QMessageBox | None = None
        self.relabel_dialog: RelabelDialog | None = None
        self.exclude_dialog: QtWidgets.QInputDialog | None = None
        self.last_message = ""
        self._closed = False

        self.controller = ReviewController(
            self.path, self.taxonomy, author=author, read_only=read_only, parent=self
        )
        self.trial_list = TrialListPanel(self.taxonomy)
        self.trial_view = TrialView(self.taxonomy)
        self.history_panel = EventListPanel("No label changes yet.")
        self.exclusions_panel = EventListPanel("No exclusions.")
        self.notes_panel = NotesPanel()
        self.class_panel = ClassOverviewPanel(self.taxonomy)
        self.decisions_panel = DecisionsPanel(self.taxonomy)
        self.placeholder = QtWidgets.QLabel(f"Opening {self.path}\u2026")
        self.placeholder.setAlignment(QtCore.Qt.AlignmentFlag.AlignCenter)
        self.placeholder.setWordWrap(True)
        self.stack = QtWidgets.QStackedWidget()
        self.stack.addWidget(self.placeholder)
        self.stack.addWidget(self.trial_view)
        self.setCentralWidget(self.stack)

        self.docks: dict[str, QtWidgets.QDockWidget] = {}
        left = QtCore.Qt.DockWidgetArea.LeftDockWidgetArea
        bottom = QtCore.Qt.DockWidgetArea.BottomDockWidgetArea
        self._add_dock("trials", "Trials", self.trial_list, left)
        self._add_dock("history", "Label history", self.history_panel, bottom)
        self._add_dock("exclusions", "Exclusions", self.exclusions_panel, bottom)
        self._add_dock("notes", "Notes", self.notes_panel, bottom)
        self._add_dock("classes", "Class overview", self.class_panel, bottom)
        self._add_dock("decisions", "Adaptive decisions", self.decisions_panel, bottom)
        self._tabify_bottom()

        self.mode_label = QtWidgets.QLabel("")
        self.statusBar().addPermanentWidget(self.mode_label)
        self._build_menus()
        self._connect()
        self.resize(1500, 950)
        self.layout_keeper = WindowLayout(
            self,
            settings_path,
            "review",
            LAYOUT_VERSION,
            splitters={"splitter": self.trial_view.splitter, "side": self.trial_view.side_splitter},
        )
        if not self.layout_keeper.restore():
            self._default_sizes()

        self.poll_timer = QtCore.QTimer(self)
        self.poll_timer.setInterval(int(poll_interval_ms))
        self.poll_timer.timeout.connect(self.controller.poll)
        self.controller.open()

    # -- construction ----------------------------------------------------------------------
    def _add_dock(self, key: str, title: str, widget: QtWidgets.QWidget, area) -> None:
        dock = QtWidgets.QDockWidget(title, self)
        dock.setObjectName(f"review_dock_{key}")
        dock.setWidget(widget)
        self.addDockWidget(area, dock)
        self.docks[key] = dock

    def _tabify_bottom(self) -> None:
        first = self.docks[_BOTTOM_DOCKS[0]]
        for key in _BOTTOM_DOCKS[1:]:
            self.tabifyDockWidget(first, self.docks[key])
        first.raise_()

    def _build_menus(self) -> None:
        bar = self.menuBar()
        file_menu = bar.addMenu("&File")
        close = file_menu.addAction("&Close review")
        close.setShortcut(QtGui.QKeySequence.StandardKey.Close)
        close.triggered.connect(self.close)

        edit = bar.addMenu("&Edit")
        self.undo_action = edit.addAction("&Undo")
        self.undo_action.setShortcut(QtGui.QKeySequence("Ctrl+Z"))
        self.undo_action.setEnabled(False)
        self.undo_action.triggered.connect(self.controller.undo)
        edit.addSeparator()
        self.relabel_action = edit.addAction("&Relabel selected trials\u2026")
        self.relabel_action.setShortcut(QtGui.QKeySequence("Ctrl+L"))
        self.relabel_action.triggered.connect(self.open_relabel_dialog)
        self.exclude_range_action = edit.addAction("Mark a range to &exclude")
        self.exclude_range_action.setShortcut(QtGui.QKeySequence("Ctrl+E"))
        self.exclude_range_action.triggered.connect(
            lambda: self.trial_view.select_button.setChecked(True)
        )
        self.exclude_trial_action = edit.addAction("Exclude the whole &trial\u2026")
        self.exclude_trial_action.triggered.connect(self.open_exclude_trial_dialog)
        self.note_action = edit.addAction("Add a &note")
        self.note_action.setShortcut(QtGui.QKeySequence("Ctrl+N"))
        self.note_action.triggered.connect(self._focus_note)
        self.writable_actions = [
            self.relabel_action,
            self.exclude_range_action,
            self.exclude_trial_action,
            self.note_action,
        ]

        view = bar.addMenu("&View")
        for dock in self.docks.values():
            view.addAction(dock.toggleViewAction())
        view.addSeparator()
        reset = view.addAction("Reset layout")
        reset.triggered.connect(self.reset_layout)

        help_menu = bar.addMenu("&Help")
        keys = help_menu.addAction("Keyboard shortcuts")
        keys.setShortcut(QtGui.QKeySequence.StandardKey.HelpContents)
        keys.triggered.connect(self._show_shortcuts)

    def _connect(self) -> None:
        c, tl, tv = self.controller, self.trial_list, self.trial_view
        c.opened.connect(self._opened)
        c.openFailed.connect(self._open_failed)
        c.trialsChanged.connect(tl.set_trials)
        c.trialLoaded.connect(self._trial_loaded)
        c.frameReady.connect(tv.show_frame)
        c.overviewReady.connect(self.class_panel.show_overview)
        c.decisionsReady.connect(self.decisions_panel.show_overview)
        c.message.connect(self.show_message)
        tl.currentTrialChanged.connect(lambda tid: c.show_trial(None if tid < 0 else tid))
        tl.relabelRequested.connect(self.open_relabel_dialog)
        tl.excludeTrialRequested.connect(self.open_exclude_trial_dialog)
        tv.frameWanted.connect(c.want_frame)
        tv.kindChanged.connect(c.set_kind)
        tv.excludeRequested.connect(self._exclude_range)
        self.history_panel.revertRequested.connect(c.revert_label)
        self.exclusions_panel.revertRequested.connect(c.revert_exclusion)
        self.notes_panel.noteRequested.connect(self._add_note)
        self.class_panel.wanted.connect(c.overview)
        self.docks["classes"].visibilityChanged.connect(self._classes_shown)
        c.annotated.connect(self._annotated)
        c.undoChanged.connect(self._undo_changed)

    # -- session -------------------------------------------------------------------------------
    def _opened(self, summary) -> None:
        self.stack.setCurrentWidget(self.trial_view)
        self.trial_list.set_frame_streams(set(summary.frame_streams))
        self.trial_list.set_trials(summary.trials)
        writable = not summary.read_only
        self.trial_list.set_writable(writable)
        self.trial_view.set_writable(writable)
        self.history_panel.set_writable(writable)
        self.exclusions_panel.set_writable(writable)
        self.notes_panel.set_writable(writable)
        for act in self.writable_actions:
            act.setEnabled(writable)
        cal = summary.calibration is not None
        self.trial_view.set_reflectance_available(cal, summary.calibration_note)
        if cal:
            self.trial_view.set_kind("reflectance")
            self.controller.kind = "reflectance"
        self.class_panel.set_phases(summary.phase_names)
        n = len(summary.trials)
        self.mode_label.setText(
            ("read-only \u00b7 " if summary.read_only else "")
            + ("reflectance" if cal else "raw counts (no calibration)")
        )
        self.show_message(f"Opened {self.path.name}: {n} trial{'s' if n != 1 else ''}.")
        if summary.trials:
            self.trial_list.select_trial(summary.trials[0].id)
        else:
            self.trial_view.set_data(None)
        self.controller.decisions()
        self.poll_timer.start()
        self.layout_keeper.start()
        if (
            self.docks["classes"].isVisible()
            and not self.docks["classes"].visibleRegion().isEmpty()
        ):
            self.class_panel.request()

    def _open_failed(self, message: str) -> None:
        self.placeholder.setText(f"Could not open the session.\n\n{message}")
        self.show_message(message)
        box = QtWidgets.QMessageBox(
            QtWidgets.QMessageBox.Icon.Critical,
            "Cannot open session",
            f"Could not open the session.\n\n{message}",
            QtWidgets.QMessageBox.StandardButton.Close,
            self,
        )
        box.setObjectName("openErrorBox")
        box.finished.connect(lambda _r: self.close())
        self.error_box = box
        box.open()

    def _trial_loaded(self, data) -> None:
        self.trial_view.set_data(data)
        if data is None:
            for panel in (self.history_panel, self.exclusions_panel, self.notes_panel):
                panel.set_rows([])
            return
        origin = data.trial.start_ns
        self.history_panel.set_rows(label_rows(data.history, self.taxonomy, origin))
        self.exclusions_panel.set_rows(exclusion_rows(data.exclusions, origin))
        self.notes_panel.set_rows(note_rows(data.notes, origin))
        self.class_panel.add_phases([p.name for p in data.phases])

    def show_message(self, text: str) -> None:
        """Show ``text`` on the status line (and keep it in :attr:`last_message`)."""
        self.last_message = text
        self.statusBar().showMessage(text, 15000)

    # -- annotations -----------------------------------------------------------------------------
    def open_relabel_dialog(self) -> None:
        """Ask for the new label of the selected trials (Ctrl+L)."""
        ids = self.trial_list.selected_trial_ids()
        if not ids or not self.controller.writable:
            return
        labels = {t.id: t.label for t in self.trial_list.model.trials}
        dialog = RelabelDialog(self.taxonomy, ids, [labels.get(i) for i in ids], self)
        dialog.setAttribute(QtCore.Qt.WidgetAttribute.WA_DeleteOnClose)

        def accepted() -> None:
            new = dialog.chosen_label
            changed = [i for i in dialog.trial_ids if labels.get(i) != new]
            if changed:
                self.controller.relabel(changed, new, dialog.reason_text)
            else:
                self.show_message(
                    f"Already labelled {self.taxonomy.display_name(new)}: nothing changed."
                )

        dialog.accepted.connect(accepted)
        dialog.destroyed.connect(lambda *_: setattr(self, "relabel_dialog", None))
        self.relabel_dialog = dialog
        dialog.open()

    def open_exclude_trial_dialog(self) -> None:
        """Ask for the reason to exclude the current trial."""
        tid = self.trial_list.current_trial_id()
        if tid is None or not self.controller.writable:
            return
        dialog = QtWidgets.QInputDialog(self)
        dialog.setWindowTitle("Exclude trial")
        dialog.setLabelText(f"Exclude all of trial {tid} from training. Reason:")
        dialog.setOkButtonText("Exclude")
        dialog.setAttribute(QtCore.Qt.WidgetAttribute.WA_DeleteOnClose)

        def accepted(text: str) -> None:
            if text.strip():
                self.controller.exclude_trial(tid, text.strip())
            else:
                self.show_message("Not excluded: give a reason.")

        dialog.textValueSelected.connect(accepted)
        dialog.destroyed.connect(lambda *_: setattr(self, "exclude_dialog", None))
        self.exclude_dialog = dialog
        dialog.open()

    def _exclude_range(self, a_s: float, b_s: float, reason: str) -> None:
        data = self.trial_view.data
        if data is None:
            return
        origin = data.trial.start_ns
        start_ns = origin + int(round(min(a_s, b_s) * 1e9))
        end_ns = origin + int(round(max(a_s, b_s) * 1e9))
        n = count_in_range(data.t_s, a_s, b_s)
        self.controller.exclude_range(data.trial_id, start_ns, end_ns, reason, n)

    def _add_note(self, text: str, at_cursor: bool) -> None:
        data = self.trial_view.data
        if data is None:
            self.show_message("Pick a trial first: notes belong to a trial.")
            return
        t_ns = (
            data.trial.start_ns + int(round(self.trial_view.cursor_s * 1e9)) if at_cursor else None
        )
        self.controller.add_note(text, data.trial_id, t_ns)

    def _focus_note(self) -> None:
        self.docks["notes"].show()
        self.docks["notes"].raise_()
        self.notes_panel.edit.setFocus()

    # -- class overview ----------------------------------------------------------------------
    def _classes_shown(self, visible: bool) -> None:
        if visible and self.controller.summary is not None:
            data = self.trial_view.data
            variety = self.taxonomy.variety_of(data.trial.label) if data is not None else None
            if (
                variety is not None
                and variety in {v.id for v in self.taxonomy.varieties}
                and variety != self.class_panel.variety_id
            ):
                self.class_panel.select_variety(variety)  # asks for it
            else:
                self.class_panel.request()

    def _annotated(self, list_name: str, _text: str) -> None:
        """Bring the list that shows the change to the front; refresh the overview."""
        dock = self.docks.get(list_name)
        if dock is not None and dock.toggleViewAction().isChecked():  # not closed by the user
            dock.raise_()
        if list_name == "history":
            self._refresh_overview_if_shown()
            self.controller.decisions()  # a relabel changes which decisions were right

    def _undo_changed(self, text: str) -> None:
        self.undo_action.setEnabled(bool(text))
        self.undo_action.setText(f"&Undo: {text.rstrip('.')}" if text else "&Undo")

    def _refresh_overview_if_shown(self) -> None:
        dock = self.docks["classes"]
        if dock.isVisible() and not dock.visibleRegion().isEmpty():
            self.class_panel.request()

    # -- layout --------------------------------------------------------------------------------
    def _default_sizes(self) -> None:
        self.resizeDocks([self.docks["trials"]], [520], QtCore.Qt.Orientation.Horizontal)
        self.resizeDocks([self.docks["history"]], [270], QtCore.Qt.Orientation.Vertical)

    def reset_layout(self) -> None:
        """Put every pane back where it starts."""
        for key, dock in self.docks.items():
            dock.setFloating(False)
            dock.show()
            area = (
                QtCore.Qt.DockWidgetArea.LeftDockWidgetArea
                if key == "trials"
                else QtCore.Qt.DockWidgetArea.BottomDockWidgetArea
            )
            self.addDockWidget(area, dock)
        self._tabify_bottom()
        self._default_sizes()
        self.layout_keeper.save()

    def _show_shortcuts(self) -> None:
        box = QtWidgets.QMessageBox(
            QtWidgets.QMessageBox.Icon.Information,
            "Keyboard shortcuts",
            (
                "In the timeline: Left/Right one spectrum, Home/End first/last,\n"
                "click or drag the red line to scrub, Shift+drag to mark a range to exclude,\n"
                "mouse wheel to zoom time.\n\n"
                "Ctrl+L: relabel the selected trials\nCtrl+E: mark a range to exclude\n"
                "Ctrl+Z: undo the last relabel or exclusion\n"
                "Ctrl+N: write a note\nCtrl+W: close the review"
            ),
            QtWidgets.QMessageBox.StandardButton.Ok,
            self,
        )
        box.setAttribute(QtCore.Qt.WidgetAttribute.WA_DeleteOnClose)
        box.open()

    # -- life cycle ----------------------------------------------------------------------------
    def shutdown(self) -> None:
        """Stop polling, save the layout, close the file and join the worker. Idempotent."""
        if self._closed:
            return
        self._closed = True
        self.poll_timer.stop()
        self.layout_keeper.stop()
        for dialog in (self.relabel_dialog, self.exclude_dialog, self.error_box):
            if dialog is not None:
                try:
                    if dialog.isVisible():
                        dialog.done(0)
                except RuntimeError:  # already deleted
                    pass
        self.controller.close()
        self.gui_gc.stop()

    def closeEvent(self, event: QtGui.QCloseEvent) -> None:  # noqa: N802 (Qt API)
        self.hide()
        self.shutdown()
        super().closeEvent(event)
