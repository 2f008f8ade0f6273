"""Spectrometer settings applied live: integration time and scans to average."""

from __future__ import annotations

from PySide6 import QtWidgets

from spectrogui.core.settings import SettingsStore
from spectrogui.ui.bindings import bind

__all__ = ["DeviceSettingsPanel"]


class DeviceSettingsPanel(QtWidgets.QWidget):
    """Spin boxes bound to the spectrometer settings; shows what the device runs with."""

    def __init__(self, settings: SettingsStore, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.integration = bind(
            settings["spectrometer.integration_time_ms"], QtWidgets.QDoubleSpinBox()
        )
        self.integration.setObjectName("integrationTime")
        self.integration.setDecimals(1)
        self.integration.setStepType(QtWidgets.QAbstractSpinBox.StepType.AdaptiveDecimalStepType)
        self.scans = bind(settings["spectrometer.scans_to_average"], QtWidgets.QSpinBox())
        self.scans.setObjectName("scansToAverage")
        self.applied = QtWidgets.QLabel("")
        self.applied.setObjectName("appliedSettings")
        self.applied.setStyleSheet("color: #555;")
        form = QtWidgets.QFormLayout(self)
        form.addRow("Integration time", self.integration)
        form.addRow("Scans to average", self.scans)
        form.addRow("Device", self.applied)

    def show_applied(self, integration_time_ms: float, scans: int) -> None:
        """Show the settings the device actually runs with."""
        text = f"{integration_time_ms:g} ms x {scans}"
        if self.applied.text() != text:
            self.applied.setText(text)
