"""Record a session from the live window: file, trial label, start/stop, what was written."""

from __future__ import annotations

import shutil
import time
from pathlib import Path

from PySide6 import QtCore, QtWidgets

from spectrogui.core.session import SESSION_SUFFIX, SessionError
from spectrogui.core.session.recording import RecordingControl, default_session_path
from spectrogui.core.settings import SettingsStore
from spectrogui.core.taxonomy.classes import Taxonomy

__all__ = ["RecordingPanel", "disk_use_text"]


def _size(n_bytes: float) -> str:
    for unit in ("B", "kB", "MB", "GB"):
        if n_bytes < 1000 or unit == "GB":
            return f"{n_bytes:.0f} {unit}" if unit == "B" else f"{n_bytes:.1f} {unit}"
        n_bytes /= 1000.0
    return f"{n_bytes:.1f} TB"  # pragma: no cover


def disk_use_text(path: Path) -> str:
    """'Session 12.3 MB on disk · 41.2 GB free' for the session file ``path`` (with its
    write-ahead log), or "" when neither can be read."""
    path = Path(path)
    used = 0
    for part in (path, path.with_name(path.name + "-wal")):
        try:
            used += part.stat().st_size
        except OSError:
            pass
    try:
        free = shutil.disk_usage(path.parent).free
    except OSError:
        return f"Session {_size(used)} on disk" if used else ""
    return f"Session {_size(used)} on disk · {_size(free)} free"


class RecordingPanel(QtWidgets.QWidget):
    """Drives a :class:`RecordingControl`; :meth:`refresh` is called by the display timer.

    ``calibration`` is a callable returning the calibration in force (stored with the
    session); ``review`` opens a review window for a path (it follows the recording).
    A refresh redraws only when the recording's state (file, trial, stopping, error)
    changed, and its figures (spectra written, queue, MB/s) at most ``STATS_HZ`` times a
    second while recording; ``redraws`` counts the redraws.
    """

    STATS_HZ = 5.0  # figures people read, not watch

    def __init__(
        self,
        control: RecordingControl,
        settings: SettingsStore,
        taxonomy: Taxonomy,
        *,
        calibration=lambda: None,
        review=None,
        parent=None,
    ) -> None:
        super().__init__(parent)
        self.control = control
        self.settings = settings
        self.taxonomy = taxonomy
        self.calibration = calibration
        self.review = review
        self.file_label = QtWidgets.QLabel("Not recording")
        self.file_label.setObjectName("recordingFile")
        self.file_label.setWordWrap(True)
        self.new_button = QtWidgets.QPushButton("Record to…")
        self.new_button.setToolTip("Choose a session file (new or existing) and start recording")
        self.stop_button = QtWidgets.QPushButton("Stop recording")
        self.label_combo = QtWidgets.QComboBox()
        self.label_combo.setObjectName("trialLabel")
        self.label_combo.setEditable(True)  # type to search; unknown text is kept as is
        self.label_combo.setInsertPolicy(QtWidgets.QComboBox.InsertPolicy.NoInsert)
        self.label_combo.addItem("(no label)", "")
        for cls in taxonomy.classes:
            self.label_combo.addItem(cls.display_name, cls.id)
        self.label_combo.completer().setFilterMode(QtCore.Qt.MatchFlag.MatchContains)
        self.label_combo.completer().setCompletionMode(
            QtWidgets.QCompleter.CompletionMode.PopupCompletion
        )
        idx = self.label_combo.findData(settings["recording.label"].value)
        self.label_combo.setCurrentIndex(max(idx, 0))
        self.label_combo.currentIndexChanged.connect(
            lambda i: settings["recording.label"].set(self.label_combo.itemData(i) or "")
        )
        self.trial_button = QtWidgets.QPushButton("Start trial")
        self.trial_button.setObjectName("trialButton")
        self.trial_button.setToolTip("Start or stop a trial with this label (Ctrl+T)")
        self.review_button = QtWidgets.QPushButton("Review…")
        self.review_button.setToolTip("Open this session in a review window that follows it")
        self.stats_label = QtWidgets.QLabel("")
        self.stats_label.setObjectName("recordingStats")
        self.stats_label.setWordWrap(True)
        self.disk_label = QtWidgets.QLabel("")
        self.disk_label.setObjectName("sessionDiskUse")
        self.disk_label.setWordWrap(True)
        self.disk_label.setStyleSheet("color: #555;")
        self.error_label = QtWidgets.QLabel("")
        self.error_label.setWordWrap(True)
        self.error_label.setStyleSheet("color: #c62828;")

        files = QtWidgets.QHBoxLayout()
        files.addWidget(self.new_button)
        files.addWidget(self.stop_button)
        files.addWidget(self.review_button)
        trial = QtWidgets.QHBoxLayout()
        trial.addWidget(self.label_combo, 1)
        trial.addWidget(self.trial_button)
        layout = QtWidgets.QVBoxLayout(self)
        layout.addLayout(files)
        layout.addWidget(self.file_label)
        layout.addLayout(trial)
        layout.addWidget(self.stats_label)
        layout.addWidget(self.disk_label)
        layout.addWidget(self.error_label)
        layout.addStretch(1)

        self.new_button.clicked.connect(self.choose_file)
        self.stop_button.clicked.connect(self.stop_recording)
        self.trial_button.clicked.connect(self.toggle_trial)
        self.review_button.clicked.connect(self.open_review)
        self._shown: tuple | None = None
        self._stats_due = 0.0  # monotonic s
        #: Redraws so far.
        self.redraws = 0
        self.refresh()

    # -- actions -------------------------------------------------------------------------------
    def choose_file(self) -> None:
        """Ask for a session file and record into it."""
        folder = Path(self.settings["recording.folder"].value)
        folder.mkdir(parents=True, exist_ok=True)
        path, _ = QtWidgets.QFileDialog.getSaveFileName(
            self,
            "Record to session",
            str(default_session_path(folder)),
            f"SpectroGUI sessions (*{SESSION_SUFFIX})",
            options=QtWidgets.QFileDialog.Option.DontConfirmOverwrite,
        )
        if path:
            self.start_recording(Path(path))

    def start_recording(self, path: Path) -> bool:
        """Record into ``path`` (appending if it exists). Returns False with a message shown."""
        if path.suffix != SESSION_SUFFIX:
            path = path.with_name(path.name + SESSION_SUFFIX)
        cal = self.calibration()
        try:
            self.control.start(path, calibration=cal.to_dict() if cal is not None else None)
        except SessionError as err:
            self.error_label.setText(str(err))
            return False
        self.settings["recording.folder"].set(str(path.parent))
        self.error_label.setText("")
        self.refresh()
        return True

    def stop_recording(self) -> None:
        """Stop recording (the file is flushed in the background)."""
        self.control.stop()
        self.refresh()

    def toggle_trial(self) -> None:
        """Start a trial with the chosen label, or stop the running one."""
        if not self.control.recording:
            self.error_label.setText("Choose a session file first (Record to…).")
            return
        if self.control.trial_open:
            self.control.stop_trial("completed")
        else:
            label = self._chosen_label()
            self.control.start_trial(label or None)
        self.refresh()

    def _chosen_label(self) -> str:
        text = self.label_combo.currentText().strip()
        idx = self.label_combo.findText(text)
        if idx >= 0:
            return self.label_combo.itemData(idx) or ""
        return text  # a label not in the taxonomy, typed by the operator

    def open_review(self) -> None:
        """Open the session being recorded (or the last one) in a review window."""
        if self.control.path is not None and self.review is not None:
            self.review(self.control.path)

    # -- display -------------------------------------------------------------------------------
    def refresh(self) -> None:
        """Redraw if the recording's state changed, its figures at most STATS_HZ times a
        second (cheap otherwise; called by the display timer)."""
        c = self.control
        key = (c.recording, c.stopping, c.path, c.trial_open, c.last_error, c.notice)
        now = time.monotonic()
        if key == self._shown and not (c.recording and now >= self._stats_due):
            return
        self._shown = key
        self._stats_due = now + 1.0 / self.STATS_HZ
        self.redraws += 1
        recording = c.recording
        self.stop_button.setEnabled(recording)
        self.new_button.setEnabled(not recording)
        self.review_button.setEnabled(c.path is not None and self.review is not None)
        self.trial_button.setEnabled(recording)
        text = "Stop trial" if c.trial_open else "Start trial"
        if self.trial_button.text() != text:
            self.trial_button.setText(text)
        st = c.stats()
        if st is None:
            info = f"Last session: {c.path}" if c.path else "Not recording"
            stats = "Writing the last batches…" if c.stopping else ""
        else:
            info = f"Recording to {c.path}"
            spectra = st.committed.get("spectrometer", 0)
            trial = f"trial {st.trial_id} running" if st.trial_id is not None else "between trials"
            stats = (
                f"{trial} · {spectra:,} spectra written · queue {st.queue_depth:,}"
                f" · {st.mb_per_s:.1f} MB/s"
            )
            if st.disk_full:  # the banner: recording into the file has stopped
                stats += f"<br><span style='color:#c62828'><b>{st.disk_full}</b></span>"
            elif st.failing:
                stats += f"<br><span style='color:#c62828'>Writes failing: {st.last_error}"
                stats += " (samples kept in memory)</span>"
            elif st.disk_warning:
                stats += f"<br><span style='color:#e65100'><b>{st.disk_warning}</b></span>"
        if c.notice:  # a network folder: recorded locally, moved there when stopped
            info += f"\n{c.notice}"
        if c.last_error and self.error_label.text() != c.last_error:
            self.error_label.setText(c.last_error)
        if self.file_label.text() != info:
            self.file_label.setText(info)
        if self.stats_label.text() != stats:
            self.stats_label.setText(stats)
        disk = disk_use_text(c.path) if c.path is not None else ""
        if self.disk_label.text() != disk:
            self.disk_label.setText(disk)
