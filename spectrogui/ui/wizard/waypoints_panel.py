"""Teach the grasp waypoints: jog the arm, then *Set from robot*; values shown in mm/deg.

*Go to* is a move outside any plan: it asks first (is the workspace clear?), then says
when the arm arrived, or that it stopped short.
"""

from __future__ import annotations

from PySide6 import QtCore, QtWidgets

from spectrogui.core.grasp.sequence import phase_name
from spectrogui.core.grasp.waypoints import WAYPOINT_NAMES, WaypointBook, WaypointError
from spectrogui.ui.wizard.confirm_box import ConfirmBox

__all__ = ["WaypointsPanel", "GO_TO_SPEED_M_S"]

#: Speed of a *Go to* move (m/s): slow, the operator watches it.
GO_TO_SPEED_M_S = 0.05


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
        self.go_buttons: dict[str, QtWidgets.QPushButton] = {}
        for row, name in enumerate(WAYPOINT_NAMES):
            self.table.setItem(row, 0, QtWidgets.QTableWidgetItem())
            set_button = QtWidgets.QPushButton("Set from robot")
            set_button.setObjectName(f"setFromRobot_{name}")
            set_button.clicked.connect(lambda _c=False, n=name: self.set_from_robot(n))
            go_button = QtWidgets.QPushButton("Go to")
            go_button.setObjectName(f"goTo_{name}")
            go_button.clicked.connect(lambda _c=False, n=name: self.go_to(n))
            self.go_buttons[name] = go_button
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
        self.confirm_box = ConfirmBox("goToConfirm", "Move", "confirmGoTo")
        self.confirm_text = self.confirm_box.text
        self.confirm_yes = self.confirm_box.yes
        self.confirm_no = self.confirm_box.no
        self.confirm_yes.clicked.connect(self._move_confirmed)
        self.confirm_no.clicked.connect(self._move_cancelled)
        self._asked: str | None = None  # the waypoint the confirmation is about
        self.ticket = None  # the MoveTicket of the go-to in progress
        self._follow = QtCore.QTimer(self)
        self._follow.setInterval(100)
        self._follow.timeout.connect(self._show_move)
        layout = QtWidgets.QVBoxLayout(self)
        layout.addWidget(self.table)
        layout.addLayout(jog)
        layout.addWidget(self.confirm_box)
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
        """Ask whether the arm may move to waypoint ``name`` (it moves once confirmed)."""
        self._asked = name
        self.confirm_text.setText(
            f"Move the arm to {phase_name(name)} now, slowly ({GO_TO_SPEED_M_S * 1000:.0f} "
            "mm/s)? This move is not part of a plan. Is the workspace clear of people and "
            "obstacles? STOP (Esc) halts it."
        )
        self.confirm_yes.setText(f"Move to {phase_name(name)}")
        self.confirm_box.show()
        self.confirm_yes.setFocus()

    def _move_cancelled(self) -> None:
        self._asked = None
        self.confirm_box.hide()

    def _move_confirmed(self) -> None:
        name, self._asked = self._asked, None
        self.confirm_box.hide()
        if name is None:
            return
        self.ticket = self.manual.go_to(
            self.book.pose(name), name=phase_name(name), speed=GO_TO_SPEED_M_S
        )
        self._say(f"Moving to {phase_name(name)}…")
        self._follow.start()

    def _show_move(self) -> None:
        """Follow the go-to in progress: "Arrived at HOME." or why it stopped."""
        ticket = self.ticket
        if ticket is None:
            self._follow.stop()
            return
        if ticket.message:
            self._say(ticket.message, error=ticket.state in ("stopped", "failed"))
        if ticket.done:
            self._follow.stop()
            self.ticket = None

    def jog(self, axis: int, sign: int) -> None:
        """Move the arm by one step along ``axis`` (0 x, 1 y, 2 z)."""
        delta = [0.0, 0.0, 0.0]
        delta[axis] = sign * self.step.value() / 1000.0
        self.manual.jog_arm(*delta)
