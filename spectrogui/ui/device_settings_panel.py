"""Spectrometer settings applied live: integration time and scans to average."""

from __future__ import annotations

from PySide6 import QtCore, QtWidgets

from spectrogui.core.settings import SettingsStore
from spectrogui.ui.bindings import bind

__all__ = ["DeviceSettingsPanel"]


class DeviceSettingsPanel(QtWidgets.QWidget):
    """Spin boxes bound to the spectrometer settings; shows which device it is and what it
    runs with (:meth:`show_applied`, on the window's status tick)."""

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
        self.device = QtWidgets.QLabel("not open yet")
        self.device.setObjectName("spectrometerDevice")
        self.device.setWordWrap(True)
        self.device.setTextInteractionFlags(QtCore.Qt.TextInteractionFlag.TextSelectableByMouse)
        self.applied = QtWidgets.QLabel("waiting for the first spectrum")
        self.applied.setObjectName("appliedSettings")
        self.applied.setStyleSheet("color: #555;")
        form = QtWidgets.QFormLayout(self)
        form.addRow("Integration time", self.integration)
        form.addRow("Scans to average", self.scans)
        form.addRow("Device", self.device)
        form.addRow("Running with", self.applied)

    def show_applied(self, integration_time_ms: float, scans: int, identity=None) -> None:
        """Show the settings the device actually runs with (integration time in ms, scans
        averaged) and, given its ``identity`` (a DeviceIdentity), which device it is."""
        text = f"{integration_time_ms:g} ms x {scans}"
        if self.applied.text() != text:
            self.applied.setText(text)
        if identity is not None:
            name = identity.describe()
            if self.device.text() != name:
                self.device.setText(name)
