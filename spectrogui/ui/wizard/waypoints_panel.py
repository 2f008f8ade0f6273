"""Teach the grasp waypoints: jog the arm, then *Set from robot*; values shown in mm/deg."""

from __future__ import annotations

from PySide6 import QtCore, QtWidgets

from spectrogui.core.grasp.waypoints import WAYPOINT_NAMES, WaypointBook, WaypointError

__all__ = ["WaypointsPanel"]


class WaypointsPanel(QtWidgets.QWidget):
    """One row per waypoint (its pose, *Set from robot*, *Go to*) and jog buttons.

    ``arm_state()`` returns the arm's newest reported state (from the hub, never a device
    call); ``manual`` is the :class:`~spectrogui.core.grasp.manual_control.ManualControl` that
    carries jog and go-to moves off the GUI thread.
    """

    def __init__(self, book: WaypointBook, arm_state, manual, parent=None) -> None:
        super().__init__(parent)
        self.book = book
        self.arm_state = arm_state
        self.manual = manual
        self.table = QtWidgets.QTableWidget(len(WAYPOINT_NAMES), 3)
        self.table.setObjectName("waypointTable")
        self.table.setHorizontalHeaderLabels(["Pose", "", ""])
        self.table.setVerticalHeaderLabels([n.replace("_", "-") for n in WAYPOINT_NAMES])
        self.table.setEditTriggers(QtWidgets.QAbstractItemView.EditTrigger.NoEditTriggers)
        self.table.horizontalHeader().setSectionResizeMode(
            0, QtWidgets.QHeaderView.ResizeMode.Stretch
        )
        self.set_buttons: dict[str, QtWidgets.QPushButton] = {}
        for row, name in enumerate(WAYPOINT_NAMES):
            self.table.setItem(row, 0, QtWidgets.QTableWidgetItem())
            set_button = QtWidgets.QPushButton("Set from robot")
            set_button.setObjectName(f"setFromRobot_{name}")
            set_button.clicked.connect(lambda _c=False, n=name: self.set_from_robot(n))
            go_button = QtWidgets.QPushButton("Go to")
            go_button.clicked.connect(lambda _c=False, n=name: self.go_to(n))
            self.table.setCellWidget(row, 1, set_button)
            self.table.setCellWidget(row, 2, go_button)
            self.set_buttons[name] = set_button
        self.step = QtWidgets.QDoubleSpinBox()
        self.step.setRange(0.1, 100.0)
        self.step.setValue(5.0)
        self.step.setSuffix(" mm")
        jog = QtWidgets.QGridLayout()
        jog.addWidget(QtWidgets.QLabel("Jog"), 0, 0)
        for col, (axis, index) in enumerate((("X", 0), ("Y", 1), ("Z", 2)), start=1):
            for r, sign in ((0, +1), (1, -1)):
                b = QtWidgets.QPushButton(f"{axis}{'+' if sign > 0 else '−'}")
                b.setObjectName(f"jog_{axis}{'p' if sign > 0 else 'm'}")
                b.clicked.connect(lambda _c=False, i=index, s=sign: self.jog(i, s))
                jog.addWidget(b, r, col)
        jog.addWidget(self.step, 1, 0)
        self.message = QtWidgets.QLabel("")
        self.message.setObjectName("waypointMessage")
        self.message.setWordWrap(True)
        layout = QtWidgets.QVBoxLayout(self)
        layout.addWidget(self.table)
        layout.addLayout(jog)
        layout.addWidget(self.message)
        layout.addStretch(1)
        for problem in book.load_problems:
            self._say(problem, error=True)
        self._unlisten = book.add_listener(
            lambda *_: QtCore.QMetaObject.invokeMethod(
                self, "show_values", QtCore.Qt.ConnectionType.QueuedConnection
            )
        )
        self.destroyed.connect(lambda *_: self._unlisten())
        self.show_values()

    @QtCore.Slot()
    def show_values(self) -> None:
        """Show every waypoint's pose."""
        for row, name in enumerate(WAYPOINT_NAMES):
            self.table.item(row, 0).setText(WaypointBook.describe(self.book.pose(name)))

    def value_text(self, name: str) -> str:
        """The shown pose of ``name``."""
        return self.table.item(WAYPOINT_NAMES.index(name), 0).text()

    def _say(self, text: str, *, error: bool = False) -> None:
        self.message.setStyleSheet("color: #c62828;" if error else "")
        self.message.setText(text)

    def set_from_robot(self, name: str) -> None:
        """Store the arm's current pose as waypoint ``name``."""
        try:
            pose = self.book.set_from_robot(name, self.arm_state())
        except WaypointError as err:
            self._say(str(err), error=True)
            return
        self.show_values()
        self._say(f"{name.replace('_', '-')} set to {WaypointBook.describe(pose)}.")

    def go_to(self, name: str) -> None:
        """Move the arm to waypoint ``name`` (slowly)."""
        self.manual.move_arm(self.book.pose(name))
        self._say(f"Moving to {name.replace('_', '-')}…")

    def jog(self, axis: int, sign: int) -> None:
        """Move the arm by one step along ``axis`` (0 x, 1 y, 2 z)."""
        delta = [0.0, 0.0, 0.0]
        delta[axis] = sign * self.step.value() / 1000.0
        self.manual.jog_arm(*delta)
