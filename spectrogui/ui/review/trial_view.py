"""The trial view: the timeline of one trial with the spectrum and camera frames under its
cursor, a header naming the trial, and the inline editor that excludes a marked range."""

from __future__ import annotations

import numpy as np
from PySide6 import QtCore, QtGui, QtWidgets

from spectrogui.core.review import (
    CAMERA_STREAMS,
    RAW,
    REFLECTANCE,
    TrialData,
    count_in_range,
    nearest_index,
    step_index,
)
from spectrogui.core.taxonomy.classes import Taxonomy
from spectrogui.ui.review.cursor_views import CursorSpectrumPlot, FrameView
from spectrogui.ui.review.timeline import TimelineView

__all__ = ["TrialView"]

_STREAM_TITLES = {"scene": "Scene camera", "endoscope": "Endoscope"}


class TrialView(QtWidgets.QWidget):
    """Shows a :class:`~spectrogui.core.review.TrialData` and keeps the cursor.

    Signals: ``cursorMoved(t_s)``; ``frameWanted(stream, frame_id)`` when the cursor reaches
    a frame not on screen (answer with :meth:`show_frame`); ``excludeRequested(a_s, b_s,
    reason)`` when the user confirms an exclusion; ``kindChanged(kind)`` raw/reflectance.
    """

    cursorMoved = QtCore.Signal(float)
    frameWanted = QtCore.Signal(str, int)
    excludeRequested = QtCore.Signal(float, float, str)
    kindChanged = QtCore.Signal(str)

    def __init__(self, taxonomy: Taxonomy, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.taxonomy = taxonomy
        self.data: TrialData | None = None
        self.cursor_index: int | None = None
        self.cursor_s = 0.0
        self._writable = True

        self.header = QtWidgets.QLabel("Open a session and pick a trial")
        self.header.setObjectName("trialHeader")
        self.header.setStyleSheet("font-weight: bold; font-size: 11pt;")
        self.header.setSizePolicy(
            QtWidgets.QSizePolicy.Policy.Ignored, QtWidgets.QSizePolicy.Policy.Preferred
        )
        self.kind_combo = QtWidgets.QComboBox()
        self.kind_combo.setObjectName("valueKind")
        self.kind_combo.addItem("Raw counts", RAW)
        self.kind_combo.addItem("Reflectance", REFLECTANCE)
        self.kind_combo.setToolTip("Reflectance needs a calibration stored in the session")
        self.select_button = QtWidgets.QToolButton()
        self.select_button.setText("Exclude range")
        self.select_button.setObjectName("excludeRangeButton")
        self.select_button.setCheckable(True)
        self.select_button.setToolTip(
            "Drag on the timeline to mark samples to exclude (Shift+drag works at any time)"
        )
        hint = QtWidgets.QLabel(
            "Click or drag to scrub \u00b7 \u2190/\u2192 one spectrum "
            "\u00b7 Home/End \u00b7 Shift+drag marks a range to exclude"
        )
        hint.setStyleSheet("color: #666;")

        self.timeline = TimelineView()
        self.spectrum = CursorSpectrumPlot()
        self.frame_views = {s: FrameView(_STREAM_TITLES.get(s, s)) for s in CAMERA_STREAMS}

        # inline exclusion editor, shown when a range is marked
        self.exclude_bar = QtWidgets.QFrame()
        self.exclude_bar.setObjectName("excludeBar")
        self.exclude_bar.setFrameShape(QtWidgets.QFrame.Shape.StyledPanel)
        self.exclude_bar.setStyleSheet("#excludeBar { background: #fff3e0; }")
        self.exclude_label = QtWidgets.QLabel("")
        self.exclude_reason = QtWidgets.QLineEdit()
        self.exclude_reason.setObjectName("excludeReason")
        self.exclude_reason.setPlaceholderText("Reason (required), Enter to exclude, Esc to cancel")
        self.exclude_ok = QtWidgets.QPushButton("Exclude")
        self.exclude_ok.setObjectName("excludeConfirm")
        self.exclude_cancel = QtWidgets.QPushButton("Cancel")
        bar = QtWidgets.QHBoxLayout(self.exclude_bar)
        bar.setContentsMargins(6, 3, 6, 3)
        bar.addWidget(self.exclude_label)
        bar.addWidget(self.exclude_reason, 1)
        bar.addWidget(self.exclude_ok)
        bar.addWidget(self.exclude_cancel)
        self.exclude_bar.hide()

        top = QtWidgets.QHBoxLayout()
        top.addWidget(self.header, 1)
        top.addWidget(QtWidgets.QLabel("Show"))
        top.addWidget(self.kind_combo)
        top.addWidget(self.select_button)

        side = QtWidgets.QSplitter(QtCore.Qt.Orientation.Vertical)
        side.addWidget(self.spectrum)
        for view in self.frame_views.values():
            side.addWidget(view)
        side.setSizes([260, 200, 200])
        self.splitter = QtWidgets.QSplitter(QtCore.Qt.Orientation.Horizontal)
        self.splitter.setObjectName("trialSplitter")
        self.splitter.addWidget(self.timeline)
        self.splitter.addWidget(side)
        self.splitter.setStretchFactor(0, 3)
        self.splitter.setStretchFactor(1, 2)
        self.side_splitter = side

        layout = QtWidgets.QVBoxLayout(self)
        layout.setContentsMargins(4, 4, 4, 4)
        layout.addLayout(top)
        layout.addWidget(hint)
        layout.addWidget(self.splitter, 1)
        layout.addWidget(self.exclude_bar)

        t = self.timeline
        t.cursorDragged.connect(self.move_to_time)
        t.stepRequested.connect(self.step)
        t.jumpRequested.connect(self.jump)
        t.selectionChanged.connect(self._selection_changed)
        t.selectionFinished.connect(self._selection_finished)
        self.select_button.toggled.connect(self._select_mode)
        self.exclude_ok.clicked.connect(self._confirm_exclusion)
        self.exclude_reason.returnPressed.connect(self._confirm_exclusion)
        self.exclude_reason.textChanged.connect(self._update_exclude_ok)
        self.exclude_cancel.clicked.connect(self.cancel_exclusion)
        self.kind_combo.currentIndexChanged.connect(
            lambda _i: self.kindChanged.emit(self.kind_combo.currentData())
        )
        esc = QtGui.QShortcut(QtGui.QKeySequence(QtCore.Qt.Key.Key_Escape), self.exclude_bar)
        esc.setContext(QtCore.Qt.ShortcutContext.WidgetWithChildrenShortcut)
        esc.activated.connect(self.cancel_exclusion)

    # -- state -------------------------------------------------------------------------------
    @property
    def kind(self) -> str:
        """Raw counts or reflectance, as picked."""
        return self.kind_combo.currentData()

    def set_reflectance_available(self, available: bool, why: str = "") -> None:
        """Offer reflectance only with a calibration; say why not in the tooltip."""
        item = self.kind_combo.model().item(1)
        item.setEnabled(available)
        self.kind_combo.setToolTip("Raw counts or reflectance" if available else why)
        if not available and self.kind_combo.currentIndex() == 1:
            self.kind_combo.setCurrentIndex(0)

    def set_kind(self, kind: str) -> None:
        """Pick raw or reflectance without asking for a reload."""
        blocked = self.kind_combo.blockSignals(True)
        self.kind_combo.setCurrentIndex(max(self.kind_combo.findData(kind), 0))
        self.kind_combo.blockSignals(blocked)

    def set_writable(self, writable: bool) -> None:
        """Allow or forbid marking exclusions."""
        self._writable = writable
        self.select_button.setEnabled(writable)
        if not writable:
            self.cancel_exclusion()

    def set_data(self, data: TrialData | None) -> None:
        """Show a trial. The same trial again (live growth, a reload after an annotation)
        keeps the view and the cursor; a cursor on the last spectrum follows new ones."""
        old = self.data
        same = old is not None and data is not None and old.trial_id == data.trial_id
        following = same and old.n_spectra > 0 and self.cursor_index == old.n_spectra - 1
        self.data = data
        self.timeline.set_data(data, reset_view=not same)
        if not same:
            self.cancel_exclusion()
            for view in self.frame_views.values():
                view.show_message("No frames")
        self._update_header()
        if data is None:
            self.cursor_index = None
            self.spectrum.clear()
            return
        if same and not following:
            self.move_to_time(self.cursor_s, emit=False)
        elif same and following:
            self._set_index(data.n_spectra - 1, emit=False)
        else:
            self._set_index(0 if data.n_spectra else None, emit=False)

    def _update_header(self) -> None:
        d = self.data
        if d is None:
            self.header.setText("No trial selected")
            return
        t = d.trial
        parts = [f"Trial {t.id}", self.taxonomy.display_name(t.label), t.status]
        if t.excluded:
            parts.append("EXCLUDED")
        parts.append(f"{d.end_s:.1f} s" if t.duration_s is None else f"{t.duration_s:.1f} s")
        parts.append(f"{d.n_spectra} spectra")
        if t.object_id:
            parts.append(f"object {t.object_id}")
        if t.rotation_deg is not None:
            parts.append(f"rotation {t.rotation_deg:g}\u00b0")
        self.header.setText("  \u00b7  ".join(parts))
        self.header.setToolTip(" \u00b7 ".join(parts))

    # -- cursor ------------------------------------------------------------------------------
    def move_to_time(self, t_s: float, emit: bool = True) -> None:
        """Put the cursor on the spectrum nearest ``t_s`` (or at ``t_s`` without spectra)."""
        d = self.data
        if d is None:
            return
        idx = nearest_index(d.t_s, t_s)
        if idx is None:
            self.cursor_index = None
            self.cursor_s = float(min(max(t_s, 0.0), max(d.end_s, 0.0)))
            self._show_cursor(emit)
        else:
            self._set_index(idx, emit)

    def step(self, delta: int) -> None:
        """Move the cursor ``delta`` spectra (arrow keys)."""
        if self.data is not None:
            self._set_index(step_index(self.cursor_index, delta, self.data.n_spectra))

    def jump(self, to_end: bool) -> None:
        """Cursor to the first or last spectrum (Home/End)."""
        if self.data is not None and self.data.n_spectra:
            self._set_index(self.data.n_spectra - 1 if to_end else 0)

    def _set_index(self, idx: int | None, emit: bool = True) -> None:
        self.cursor_index = idx
        if idx is not None:
            self.cursor_s = float(self.data.t_s[idx])
        self._show_cursor(emit)

    def _show_cursor(self, emit: bool) -> None:
        d = self.data
        self.timeline.set_cursor(self.cursor_s)
        idx = self.cursor_index
        if idx is None:
            self.spectrum.clear(f"No spectrum \u00b7 t = {self.cursor_s:.3f} s")
        else:
            excluded = bool(d.spectra.excluded[idx])
            phase = d.spectra.phase[idx]
            caption = (
                f"Spectrum {idx + 1} of {d.n_spectra} \u00b7 t = {self.cursor_s:.3f} s"
                + (f" \u00b7 {phase}" if phase else "")
                + (" \u00b7 EXCLUDED" if excluded else "")
            )
            self.spectrum.show_spectrum(d.wavelengths, d.values[idx], d.kind, caption, excluded)
        for stream, view in self.frame_views.items():
            ids, times = d.frames.get(stream, (np.empty(0), np.empty(0)))
            j = nearest_index(times, self.cursor_s)
            if j is None:
                view.show_message("No frames")
            elif view.frame_id != int(ids[j]):
                self.frameWanted.emit(stream, int(ids[j]))
        if emit:
            self.cursorMoved.emit(self.cursor_s)

    def show_frame(self, stream: str, frame_id: int, image: np.ndarray) -> None:
        """Show a decoded frame if it is still the one nearest the cursor."""
        d = self.data
        view = self.frame_views.get(stream)
        if d is None or view is None:
            return
        ids, times = d.frames.get(stream, (np.empty(0), np.empty(0)))
        hit = np.flatnonzero(ids == frame_id)
        if not hit.size:
            return
        j = int(hit[0])
        near = nearest_index(times, self.cursor_s)
        if near is not None and int(ids[near]) == frame_id:
            view.show_session_frame(
                image,
                frame_id,
                f"{view.title} \u00b7 t = {times[j]:.2f} s \u00b7 frame {j + 1} of {ids.size}",
            )

    def wanted_frames(self) -> dict[str, int]:
        """The frame nearest the cursor per camera stream."""
        out = {}
        if self.data is None:
            return out
        for stream, (ids, times) in self.data.frames.items():
            j = nearest_index(times, self.cursor_s)
            if j is not None:
                out[stream] = int(ids[j])
        return out

    # -- exclusions --------------------------------------------------------------------------
    def _select_mode(self, on: bool) -> None:
        self.timeline.select_mode = on

    def _selection_changed(self, a: float, b: float) -> None:
        n = count_in_range(self.data.t_s, a, b) if self.data is not None else 0
        self.exclude_label.setText(
            f"Exclude {min(a, b):.2f}\u2013{max(a, b):.2f} s ({n} spectr{'um' if n == 1 else 'a'}):"
        )

    def _selection_finished(self, a: float, b: float) -> None:
        if self.data is None or not self._writable:
            self.timeline.clear_selection()
            return
        self._selection_changed(a, b)
        self.exclude_bar.show()
        self._update_exclude_ok()
        self.exclude_reason.setFocus()

    def _update_exclude_ok(self, *_args) -> None:
        self.exclude_ok.setEnabled(bool(self.exclude_reason.text().strip()))

    def _confirm_exclusion(self) -> None:
        sel = self.timeline.selection()
        reason = self.exclude_reason.text().strip()
        if sel is None or not reason or self.data is None:
            return
        self.cancel_exclusion()
        self.excludeRequested.emit(sel[0], sel[1], reason)

    def cancel_exclusion(self) -> None:
        """Drop the marked range and hide the editor."""
        self.timeline.clear_selection()
        self.exclude_bar.hide()
        self.exclude_reason.clear()
        if self.select_button.isChecked():
            self.select_button.setChecked(False)
        self.timeline.setFocus()
