"""The simulated table: place an object and move the fingers, as a technician would."""

from __future__ import annotations

from PySide6 import QtCore, QtWidgets

from spectrogui.core.grasp.manual_control import ManualControl

__all__ = ["SimTablePanel"]


class SimTablePanel(QtWidgets.QWidget):
    """Only on the simulated rig. ``world`` is the sim world (``place``, ``target``,
    ``materials``, ``changed``); finger moves go through ``manual`` like any jog command.
    A refresh redraws only when the world changed (its ``changed`` counter moved) or the
    probe distance shown would read differently; ``redraws`` counts the redraws."""

    def __init__(
        self, world, manual: ManualControl, max_opening_mm: float = 85.0, parent=None
    ) -> None:
        super().__init__(parent)
        self.world = world
        self.manual = manual
        self.object_combo = QtWidgets.QComboBox()
        self.object_combo.setObjectName("simObject")
        self.object_combo.addItem("(empty table)", "")
        for m in world.materials:
            self.object_combo.addItem(m.display_name, m.id)
        self.object_combo.addItem("White reference tile", "white_tile")
        self.object_combo.addItem("Probe covered (cap)", "dark_cap")
        self.object_combo.currentIndexChanged.connect(self._place)
        self.opening = QtWidgets.QSlider(QtCore.Qt.Orientation.Horizontal)
        self.opening.setObjectName("simFingerOpening")
        self.opening.setRange(0, int(max_opening_mm))
        self.opening.setValue(int(max_opening_mm))
        self.opening_label = QtWidgets.QLabel(f"{max_opening_mm:.0f} mm")
        self.opening.valueChanged.connect(lambda v: self.opening_label.setText(f"{v} mm"))
        self.opening.sliderReleased.connect(self._move)
        self.opening.valueChanged.connect(
            lambda _v: None if self.opening.isSliderDown() else self._move()
        )
        self.distance_label = QtWidgets.QLabel("")
        self.distance_label.setObjectName("simDistance")
        row = QtWidgets.QHBoxLayout()
        row.addWidget(self.opening, 1)
        row.addWidget(self.opening_label)
        form = QtWidgets.QFormLayout(self)
        form.addRow("On the table", self.object_combo)
        form.addRow("Finger opening", row)
        form.addRow("Probe distance", self.distance_label)
        self._shown: tuple | None = None
        #: Redraws so far.
        self.redraws = 0
        self.refresh()

    def _place(self, index: int) -> None:
        self.world.place(self.object_combo.itemData(index) or None)

    def _move(self) -> None:
        self.manual.move_gripper(float(self.opening.value()))

    def refresh(self) -> None:
        """Follow the world (calibration may have placed the tile or the cap)."""
        d = self.world.probe_distance_mm()  # moves during a motion, between changes
        text = "-" if d != d or d == float("inf") else f"{d:.0f} mm"
        key = (self.world.changed, text)
        if key == self._shown:
            return
        self._shown = key
        self.redraws += 1
        idx = self.object_combo.findData(self.world.target or "")
        if idx >= 0 and idx != self.object_combo.currentIndex():
            blocked = self.object_combo.blockSignals(True)
            self.object_combo.setCurrentIndex(idx)
            self.object_combo.blockSignals(blocked)
        if self.distance_label.text() != text:
            self.distance_label.setText(text)
