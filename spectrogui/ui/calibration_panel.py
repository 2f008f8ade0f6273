"""The calibration workflow on screen: prompts, record buttons, progress, staleness."""

from __future__ import annotations

import time

from PySide6 import QtCore, QtWidgets

from spectrogui.core.spectra.calibration_procedure import CalibrationFlow, CalibrationStep

__all__ = ["CalibrationPanel"]


def _set_text(widget, text: str) -> None:
    """Set a label's or button's text only when it changed (avoids relayout per tick)."""
    if widget.text() != text:
        widget.setText(text)


class CalibrationPanel(QtWidgets.QWidget):
    """Shows a :class:`CalibrationFlow` and sends it the technician's clicks.

    :meth:`refresh` (the display timer's tick) pulls the flow's snapshot and redraws only
    when its version moved, or when the age/staleness line would read differently (a new
    minute, other spectrometer settings, another validity period); ``redraws`` counts the
    redraws. The flow advances by itself: the panel only reads it.
    """

    calibrationChanged = QtCore.Signal()  # a new calibration is in force

    def __init__(self, flow: CalibrationFlow, max_age_min, parent=None) -> None:
        super().__init__(parent)
        self.flow = flow
        self.max_age_min = max_age_min  # Setting
        self._last_step = flow.step
        self._shown: tuple | None = None  # (flow version, staleness inputs) on screen
        #: Redraws so far (a tick where nothing shown changed is not one).
        self.redraws = 0
        # Focus rests on the panel (not on the next pane) when its buttons are disabled.
        self.setFocusPolicy(QtCore.Qt.FocusPolicy.ClickFocus)
        self.prompt = QtWidgets.QLabel(flow.prompt)
        self.prompt.setObjectName("calibrationPrompt")
        self.prompt.setWordWrap(True)
        self.start_button = QtWidgets.QPushButton("Calibrate…")
        self.start_button.setObjectName("calibrateButton")
        self.start_button.setToolTip("Record new dark and white references (Ctrl+K)")
        self.record_button = QtWidgets.QPushButton("Record dark")
        self.record_button.setObjectName("recordReferenceButton")
        self.record_button.setToolTip("Record the reference the prompt asks for (Ctrl+R)")
        self.cancel_button = QtWidgets.QPushButton("Cancel")
        self.progress = QtWidgets.QProgressBar()
        self.progress.setRange(0, 100)
        self.progress.setTextVisible(True)
        self.recorded_label = QtWidgets.QLabel("")
        self.recorded_label.setObjectName("calibrationRecorded")
        self.recorded_label.setWordWrap(True)
        self.recorded_label.setStyleSheet("color: #2e7d32;")
        self.state_label = QtWidgets.QLabel("")
        self.state_label.setObjectName("calibrationState")
        self.state_label.setWordWrap(True)
        self.error_label = QtWidgets.QLabel("")
        self.error_label.setObjectName("calibrationError")
        self.error_label.setWordWrap(True)
        self.error_label.setStyleSheet("color: #c62828;")

        buttons = QtWidgets.QHBoxLayout()
        buttons.addWidget(self.start_button)
        buttons.addWidget(self.record_button)
        buttons.addWidget(self.cancel_button)
        layout = QtWidgets.QVBoxLayout(self)
        layout.addWidget(self.prompt)
        layout.addLayout(buttons)
        layout.addWidget(self.progress)
        layout.addWidget(self.recorded_label)
        layout.addWidget(self.state_label)
        layout.addWidget(self.error_label)
        layout.addStretch(1)

        self.start_button.clicked.connect(self.start)
        self.record_button.clicked.connect(self.record)
        self.cancel_button.clicked.connect(self.cancel)
        if flow.load_error:
            self.error_label.setText(f"Stored calibration not loaded: {flow.load_error}")
        self.refresh()

    def showEvent(self, event) -> None:  # noqa: N802 (Qt API)
        super().showEvent(event)
        self._fit_scroll_area()

    def _fit_scroll_area(self) -> None:
        """The pane scrolls up and down, never sideways: the scroll area it sits in (its
        dock's) is kept at least as wide as the buttons, so the prompt wraps in view
        instead of running out of the pane's right edge."""
        parent = self.parentWidget()
        area = parent.parentWidget() if parent is not None else None  # viewport -> area
        if not isinstance(area, QtWidgets.QScrollArea):
            return
        bar = area.verticalScrollBar().sizeHint().width()
        width = self.minimumSizeHint().width() + bar
        if area.minimumWidth() < width:
            area.setMinimumWidth(width)
        area.setHorizontalScrollBarPolicy(QtCore.Qt.ScrollBarPolicy.ScrollBarAlwaysOff)

    def start(self) -> None:
        """Begin at the dark step."""
        self.flow.start()
        self.refresh()

    def record(self) -> None:
        """Record the reference the prompt asks for."""
        self.flow.record()
        self.refresh()

    def cancel(self) -> None:
        """Abandon the workflow; the previous calibration stays."""
        self.flow.cancel()
        self.refresh()

    def refresh(self) -> None:
        """Redraw if anything shown changed; cheap otherwise (every display tick)."""
        flow = self.flow
        if (flow.version, *self._staleness_inputs(flow.calibration)) == self._shown:
            return  # checked before copying a snapshot: most ticks end here
        snap = flow.snapshot()
        self._shown = (snap.version, *self._staleness_inputs(snap.calibration))
        self.redraws += 1
        step = snap.step
        if step is not self._last_step:
            if step is CalibrationStep.DONE:
                self.calibrationChanged.emit()
            self._last_step = step
        _set_text(self.prompt, snap.prompt)
        prompting = step in (CalibrationStep.DARK_PROMPT, CalibrationStep.WHITE_PROMPT)
        # An instruction to act stands out; a status line does not.
        style = (
            "font-weight: bold; font-size: 11pt; color: #0b4f8a;"
            if prompting or snap.recording
            else ""
        )
        if self.prompt.styleSheet() != style:  # re-styling is costly
            self.prompt.setStyleSheet(style)
        self._keep_focus_off(self.record_button, prompting)
        self.record_button.setEnabled(prompting)
        _set_text(
            self.record_button,
            "Record white"
            if step in (CalibrationStep.WHITE_PROMPT, CalibrationStep.WHITE_RECORDING)
            else "Record dark",
        )
        cancellable = step not in (CalibrationStep.IDLE, CalibrationStep.DONE)
        self._keep_focus_off(self.cancel_button, cancellable)
        self.cancel_button.setEnabled(cancellable)
        self._keep_focus_off(self.start_button, not snap.recording)
        self.start_button.setEnabled(not snap.recording)
        if prompting and self._holds_focus():
            self.record_button.setFocus()  # the next reference is what to do next
        _set_text(self.recorded_label, self._describe_recorded(snap))
        self.progress.setVisible(snap.recording)
        self.progress.setValue(int(snap.progress * 100))
        if snap.error:
            _set_text(self.error_label, snap.error)
        elif not snap.load_error:
            _set_text(self.error_label, "")
        _set_text(self.state_label, self._describe_state(snap.calibration))

    def _keep_focus_off(self, button: QtWidgets.QWidget, enabled: bool) -> None:
        """A button about to be disabled hands keyboard focus to the panel itself, so it
        never jumps on into the next pane (the integration time: a key would change it)."""
        if not enabled and button.hasFocus():
            self.setFocus(QtCore.Qt.FocusReason.OtherFocusReason)

    def _holds_focus(self) -> bool:
        focus = QtWidgets.QApplication.focusWidget()
        return focus is self or (focus is not None and self.isAncestorOf(focus))

    @staticmethod
    def _describe_recorded(snap) -> str:
        """What was recorded in this calibration: 'Dark recorded at 08:21, 20 spectra.'"""

        def line(kind: str, ref) -> str:
            at = time.strftime("%H:%M", time.localtime(ref.acquired_at))
            n = ref.n_scans
            return f"✓ {kind} recorded at {at}, {n} spectr{'um' if n == 1 else 'a'}."

        step = snap.step
        if step is CalibrationStep.DONE and snap.calibration is not None:
            cal = snap.calibration
            return line("Dark", cal.dark) + " " + line("White", cal.white)
        if snap.dark is not None and step in (
            CalibrationStep.WHITE_PROMPT,
            CalibrationStep.WHITE_RECORDING,
        ):
            return line("Dark", snap.dark)
        return ""

    def _staleness_inputs(self, cal) -> tuple:
        """What the state line of calibration ``cal`` depends on besides the flow: the
        minute (its age), the spectrometer's settings and the validity period."""
        if cal is None:
            return ()
        minute = int((time.time() - cal.white.acquired_at) // 60)
        return (minute, self.flow.hub.spectrometer_settings(), self.max_age_min.value)

    def _describe_state(self, cal) -> str:
        if cal is None:
            return "<b>Not calibrated</b>: reflectance is unavailable."
        age_min = (time.time() - cal.white.acquired_at) / 60.0
        text = (
            f"References from {time.strftime('%H:%M', time.localtime(cal.white.acquired_at))}"
            f" ({age_min:.0f} min ago), {cal.integration_time_ms:g} ms x "
            f"{cal.scans_to_average}, {int(cal.mask.sum())} of {cal.n_pixels} pixels usable."
        )
        stale = self.flow.staleness(max_age_s=self.max_age_min.value * 60.0)
        if stale:
            text += "<br><span style='color:#d97a00'><b>Stale:</b> " + "; ".join(stale) + "</span>"
        return text
