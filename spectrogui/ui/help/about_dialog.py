"""Help > About: SpectroGUI's version, the libraries it runs on and the rig, with *Copy*."""

from __future__ import annotations

from pathlib import Path

from PySide6 import QtCore, QtGui, QtWidgets

from spectrogui.versions import component_versions, versions_text

__all__ = ["AboutDialog", "rig_description"]


def rig_description(rig) -> str:
    """One line naming ``rig`` (a :class:`~spectrogui.devices.rig.Rig`) and its rig file."""
    config = getattr(rig, "config", None)
    path = getattr(config, "path", None)
    return f"{rig.name} ({path})" if path else str(rig.name)


class AboutDialog(QtWidgets.QDialog):
    """Lists what a bug report needs; *Copy* puts the same text on the clipboard.

    ``log_path`` (the app's log file) is shown with a link that opens it.
    """

    def __init__(
        self,
        rig=None,
        log_path: Path | None = None,
        parent: QtWidgets.QWidget | None = None,
    ) -> None:
        super().__init__(parent)
        self.setWindowTitle("About SpectroGUI")
        self.setObjectName("aboutDialog")
        rows = component_versions(
            qt=QtCore.qVersion(), rig=rig_description(rig) if rig is not None else None
        )
        if log_path is not None:
            rows.append(("Log file", str(log_path)))
        self.text = versions_text(rows)

        title = QtWidgets.QLabel(
            "<b>SpectroGUI</b><br>Record, calibrate and classify pre-grasp spectra "
            "from a robot gripper."
        )
        self.table = QtWidgets.QTableWidget(len(rows), 2)
        self.table.setHorizontalHeaderLabels(["Component", "Version"])
        self.table.verticalHeader().setVisible(False)
        self.table.setEditTriggers(QtWidgets.QAbstractItemView.EditTrigger.NoEditTriggers)
        for i, (name, value) in enumerate(rows):
            self.table.setItem(i, 0, QtWidgets.QTableWidgetItem(name))
            self.table.setItem(i, 1, QtWidgets.QTableWidgetItem(value))
        self.table.resizeColumnsToContents()
        self.table.horizontalHeader().setStretchLastSection(True)
        self.table.setSelectionMode(QtWidgets.QAbstractItemView.SelectionMode.NoSelection)
        row = self.fontMetrics().height() + 6
        self.table.verticalHeader().setDefaultSectionSize(row)
        # Every row visible at once: nothing to scroll for in a bug report.
        self.table.setMinimumHeight(
            row * len(rows) + self.table.horizontalHeader().sizeHint().height() + 4
        )

        buttons = QtWidgets.QDialogButtonBox(QtWidgets.QDialogButtonBox.StandardButton.Close)
        buttons.rejected.connect(self.reject)
        self.copy_button = buttons.addButton(
            "&Copy", QtWidgets.QDialogButtonBox.ButtonRole.ActionRole
        )
        self.copy_button.setToolTip("Copy these versions for a bug report")
        self.copy_button.clicked.connect(self.copy)
        self.log_button = None
        if log_path is not None:
            self.log_button = buttons.addButton(
                "Open &log file", QtWidgets.QDialogButtonBox.ButtonRole.ActionRole
            )
            self.log_button.clicked.connect(
                lambda: QtGui.QDesktopServices.openUrl(QtCore.QUrl.fromLocalFile(str(log_path)))
            )
        self.copied = QtWidgets.QLabel("")

        layout = QtWidgets.QVBoxLayout(self)
        layout.addWidget(title)
        layout.addWidget(self.table)
        layout.addWidget(self.copied)
        layout.addWidget(buttons)
        self.resize(620, self.sizeHint().height())

    def copy(self) -> None:
        """Put the versions on the clipboard as plain text."""
        QtWidgets.QApplication.clipboard().setText(self.text)
        self.copied.setText("Copied: paste it into your bug report.")
