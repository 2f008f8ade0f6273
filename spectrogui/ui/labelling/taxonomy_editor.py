"""Edit the taxonomy in the app: add a variety, rename one, change its colour, and set the
grasp profile of a class (or the default for unknown and undecided)."""

from __future__ import annotations

from PySide6 import QtGui, QtWidgets

from spectrogui.core.taxonomy.classes import TaxonomyError
from spectrogui.core.taxonomy.editing import TaxonomyStore
from spectrogui.core.taxonomy.grasp_profiles import (
    DEFAULT_KEY,
    MAX_GRIP_FORCE_N,
    MIN_GRIP_FORCE_N,
    GraspProfile,
    GraspProfileError,
)

__all__ = ["TaxonomyEditor"]


class TaxonomyEditor(QtWidgets.QWidget):
    """Buttons acting on a :class:`TaxonomyStore`; ``selected()`` gives the variety to act on.

    The name field serves both *Add* (a new variety with that name) and *Rename* (the
    selected variety gets that name). Problems are shown in :attr:`message`.
    """

    def __init__(self, store: TaxonomyStore, selected, parent=None) -> None:
        super().__init__(parent)
        self.store = store
        self.selected = selected
        self.name = QtWidgets.QLineEdit()
        self.name.setObjectName("varietyName")
        self.name.setPlaceholderText("Variety name")
        self.add_button = QtWidgets.QPushButton("Add")
        self.add_button.setToolTip("Add a variety with this name (one class per kind)")
        self.rename_button = QtWidgets.QPushButton("Rename")
        self.rename_button.setToolTip("Give the highlighted variety this name (ids stay)")
        self.colour_button = QtWidgets.QPushButton("Colour…")
        self.colour_button.setToolTip("Choose the highlighted variety's colour")
        self.message = QtWidgets.QLabel("")
        self.message.setObjectName("taxonomyMessage")
        self.message.setWordWrap(True)
        row = QtWidgets.QHBoxLayout()
        row.addWidget(self.name, 1)
        row.addWidget(self.add_button)
        row.addWidget(self.rename_button)
        row.addWidget(self.colour_button)
        layout = QtWidgets.QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.addLayout(row)
        layout.addWidget(self._profile_box())
        layout.addWidget(self.message)
        self.add_button.clicked.connect(self.add)
        self.rename_button.clicked.connect(self.rename)
        self.colour_button.clicked.connect(self.choose_colour)
        if store.load_error:
            self._say(store.load_error, error=True)

    # -- grasp profiles ---------------------------------------------------------------------
    def _profile_box(self) -> QtWidgets.QGroupBox:
        box = QtWidgets.QGroupBox("Grasp profile")
        self.profile_class = QtWidgets.QComboBox()
        self.profile_class.setObjectName("profileClass")

        def spin(lo, hi, step, decimals, suffix, name, tip):
            w = QtWidgets.QDoubleSpinBox()
            w.setRange(lo, hi)
            w.setSingleStep(step)
            w.setDecimals(decimals)
            w.setSuffix(suffix)
            w.setObjectName(name)
            w.setToolTip(tip)
            return w

        self.force = spin(
            MIN_GRIP_FORCE_N,
            MAX_GRIP_FORCE_N,
            5.0,
            1,
            " N",
            "profileForce",
            "Grip force on the gripper's 20-235 N scale",
        )
        self.finger_speed = spin(
            0.01,
            1.0,
            0.05,
            2,
            "",
            "profileFingerSpeed",
            "Finger speed, 0-1 of the gripper's maximum",
        )
        self.lift_speed = spin(0.005, 1.0, 0.01, 3, " m/s", "profileLiftSpeed", "Lift speed")
        self.hold = spin(0.0, 600.0, 0.5, 1, " s", "profileHold", "How long the object is held")
        self.apply_profile = QtWidgets.QPushButton("Apply")
        self.apply_profile.setToolTip("Save this profile for the chosen class")
        self.reset_profile = QtWidgets.QPushButton("Use default")
        self.reset_profile.setToolTip("The class grasps with the default (gentlest) profile")
        form = QtWidgets.QFormLayout(box)
        form.addRow("Class", self.profile_class)
        form.addRow("Grip force", self.force)
        form.addRow("Finger speed", self.finger_speed)
        form.addRow("Lift speed", self.lift_speed)
        form.addRow("Hold", self.hold)
        buttons = QtWidgets.QHBoxLayout()
        buttons.addWidget(self.apply_profile)
        buttons.addWidget(self.reset_profile)
        form.addRow(buttons)
        self._fill_classes()
        self.profile_class.currentIndexChanged.connect(self._show_profile)
        self.apply_profile.clicked.connect(self.save_profile)
        self.reset_profile.clicked.connect(self.use_default_profile)
        self.store.add_listener(lambda _t: self._fill_classes())
        return box

    def _fill_classes(self) -> None:
        current = self.profile_class.currentData()
        self.profile_class.blockSignals(True)
        self.profile_class.clear()
        self.profile_class.addItem("Default (unknown, undecided)", DEFAULT_KEY)
        for c in self.store.taxonomy.classes:
            self.profile_class.addItem(c.display_name, c.id)
        i = self.profile_class.findData(current) if current is not None else 0
        self.profile_class.setCurrentIndex(max(0, i))
        self.profile_class.blockSignals(False)
        self._show_profile()

    def _show_profile(self) -> None:
        cid = self.profile_class.currentData()
        profiles = self.store.taxonomy.profiles
        p = profiles.default if cid == DEFAULT_KEY else profiles.for_class(cid)
        self.force.setValue(p.grip_force_n)
        self.finger_speed.setValue(p.finger_speed)
        self.lift_speed.setValue(p.lift_speed_m_s)
        self.hold.setValue(p.hold_s)
        self.reset_profile.setEnabled(cid != DEFAULT_KEY and cid in profiles.classes)

    def save_profile(self) -> None:
        """Save the fields as the chosen class's profile."""
        cid = self.profile_class.currentData()
        try:
            profile = GraspProfile(
                self.force.value(),
                self.finger_speed.value(),
                self.lift_speed.value(),
                self.hold.value(),
            ).checked(str(cid))
            self.store.set_profile(cid, profile)
        except (GraspProfileError, TaxonomyError) as err:
            self._say(getattr(err, "problem", str(err)), error=True)
            return
        self._say(
            f"{self.profile_class.currentText()}: grips with {profile.grip_force_n:g} N, "
            f"fingers at {profile.finger_speed:g}, lifts at {profile.lift_speed_m_s:g} m/s, "
            f"holds {profile.hold_s:g} s."
        )

    def use_default_profile(self) -> None:
        """The chosen class grasps with the default profile again."""
        cid = self.profile_class.currentData()
        try:
            self.store.set_profile(cid, None)
        except TaxonomyError as err:
            self._say(err.problem, error=True)
            return
        self._say(f"{self.profile_class.currentText()} uses the default profile.")

    def _say(self, text: str, *, error: bool = False) -> None:
        self.message.setStyleSheet("color: #c62828;" if error else "")
        self.message.setText(text)

    def add(self) -> None:
        """Add a variety named by the field."""
        try:
            vid = self.store.add_variety(self.name.text())
        except TaxonomyError as err:
            self._say(err.problem if hasattr(err, "problem") else str(err), error=True)
            return
        self._say(
            f"Added {self.store.taxonomy.variety(vid).name}: classes "
            + ", ".join(c.id for c in self.store.taxonomy.variety(vid).classes)
            + "."
        )
        self.name.clear()

    def rename(self) -> None:
        """Rename the selected variety to the field's text."""
        vid = self.selected()
        if vid is None:
            self._say("Highlight a variety to rename first.", error=True)
            return
        try:
            self.store.rename(vid, self.name.text())
        except TaxonomyError as err:
            self._say(err.problem, error=True)
            return
        self._say(f"Renamed {vid!r} to {self.name.text().strip()}.")
        self.name.clear()

    def choose_colour(self) -> None:
        """Ask for the selected variety's new colour."""
        vid = self.selected()
        if vid is None:
            self._say("Highlight a variety to colour first.", error=True)
            return
        current = QtGui.QColor(self.store.taxonomy.variety(vid).colour)
        colour = QtWidgets.QColorDialog.getColor(current, self, "Variety colour")
        if not colour.isValid():
            return
        try:
            self.store.recolour(vid, colour.name())
        except TaxonomyError as err:
            self._say(err.problem, error=True)
            return
        self._say(f"{self.store.taxonomy.variety(vid).name} is now {colour.name()}.")
