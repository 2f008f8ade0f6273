"""Make a dataset plan in the app (classes x repeats, rotation step, order) or load one."""

from __future__ import annotations

from pathlib import Path

from PySide6 import QtCore, QtWidgets

from spectrogui.atomic_file import atomic_write_text
from spectrogui.core.grasp.plan import ORDERS, Plan, PlanError, load_plan
from spectrogui.core.taxonomy.classes import Taxonomy

__all__ = ["PlanEditor", "plan_to_toml"]


def plan_to_toml(plan: Plan) -> str:
    """``plan`` as the text of a plan file (``resources/example_plan.toml`` format)."""

    def q(text: str) -> str:
        return '"' + str(text).replace("\\", "\\\\").replace('"', '\\"') + '"'

    data = plan.to_dict()
    lines = [
        "# SpectroGUI dataset plan, saved from the grasp wizard.",
        f"format = {q(data['format'])}",
        f"version = {data['version']}",
        f"name = {q(data['name'])}",
        f"repeats = {data['repeats']}",
        f"rotation_step_deg = {data['rotation_step_deg']:g}",
        f"order = {q(data['order'])}",
    ]
    for c in data["classes"]:
        lines += ["", "[[classes]]", f"id = {q(c['id'])}"]
        if "object_id" in c:
            lines.append(f"object_id = {q(c['object_id'])}")
    return "\n".join(lines) + "\n"


class PlanEditor(QtWidgets.QWidget):
    """Tick classes (in the order they are ticked), set repeats, step and order.

    :attr:`planChanged` fires whenever the plan on screen changes; :meth:`plan` returns it
    (or raises :class:`PlanError` with the reason).
    """

    planChanged = QtCore.Signal()

    def __init__(self, taxonomy: Taxonomy, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.taxonomy = taxonomy
        self._order: list[str] = []
        self._object_ids: dict[str, str] = {}
        self.name = QtWidgets.QLineEdit()
        self.name.setObjectName("planName")
        self.name.setPlaceholderText("Plan name (optional)")
        self.filter = QtWidgets.QLineEdit()
        self.filter.setObjectName("planFilter")
        self.filter.setPlaceholderText("Filter classes")
        self.filter.setClearButtonEnabled(True)
        self.classes = QtWidgets.QListWidget()
        self.classes.setObjectName("planClasses")
        for cls in taxonomy.classes:
            item = QtWidgets.QListWidgetItem(cls.display_name)
            item.setData(QtCore.Qt.ItemDataRole.UserRole, cls.id)
            item.setFlags(item.flags() | QtCore.Qt.ItemFlag.ItemIsUserCheckable)
            item.setCheckState(QtCore.Qt.CheckState.Unchecked)
            self.classes.addItem(item)
        self.repeats = QtWidgets.QSpinBox()
        self.repeats.setObjectName("planRepeats")
        self.repeats.setRange(1, 1000)
        self.repeats.setValue(5)
        self.step = QtWidgets.QDoubleSpinBox()
        self.step.setObjectName("planStep")
        self.step.setRange(-360, 360)
        self.step.setDecimals(0)
        self.step.setValue(20)
        self.step.setSuffix(" °")
        self.order = QtWidgets.QComboBox()
        self.order.setObjectName("planOrder")
        for o in ORDERS:
            self.order.addItem(
                {
                    "by_class": "All repeats of a class, then the next",
                    "interleaved": "One of each class, then again",
                }.get(o, o),
                o,
            )
        self.load_button = QtWidgets.QPushButton("Load plan…")
        self.save_button = QtWidgets.QPushButton("Save plan…")
        self.summary = QtWidgets.QLabel("")
        self.summary.setObjectName("planSummary")
        self.summary.setWordWrap(True)

        form = QtWidgets.QFormLayout()
        form.addRow("Repeats per class", self.repeats)
        form.addRow("Rotate between repeats", self.step)
        form.addRow("Order", self.order)
        buttons = QtWidgets.QHBoxLayout()
        buttons.addWidget(self.load_button)
        buttons.addWidget(self.save_button)
        layout = QtWidgets.QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.addWidget(self.name)
        layout.addWidget(self.filter)
        layout.addWidget(self.classes, 1)
        layout.addLayout(form)
        layout.addWidget(self.summary)
        layout.addLayout(buttons)

        self.filter.textChanged.connect(self._filter)
        self.classes.itemChanged.connect(self._item_changed)
        for sig in (
            self.repeats.valueChanged,
            self.step.valueChanged,
            self.order.currentIndexChanged,
            self.name.textChanged,
        ):
            sig.connect(self._changed)
        self.load_button.clicked.connect(self.choose_and_load)
        self.save_button.clicked.connect(self.choose_and_save)
        self._changed()

    # -- the plan ------------------------------------------------------------------------------
    def checked_classes(self) -> list[str]:
        """Ticked class ids, in the order they were ticked."""
        return list(self._order)

    def set_checked(self, class_id: str, checked: bool = True) -> None:
        """Tick (or untick) ``class_id``."""
        for i in range(self.classes.count()):
            item = self.classes.item(i)
            if item.data(QtCore.Qt.ItemDataRole.UserRole) == class_id:
                item.setCheckState(
                    QtCore.Qt.CheckState.Checked if checked else QtCore.Qt.CheckState.Unchecked
                )
                return
        raise KeyError(class_id)

    def plan(self) -> Plan:
        """The plan on screen; :class:`PlanError` if it has no class."""
        data = {
            "name": self.name.text().strip(),
            "repeats": self.repeats.value(),
            "rotation_step_deg": float(self.step.value()),
            "order": self.order.currentData(),
            "classes": [
                {"id": c, "object_id": self._object_ids[c]} if c in self._object_ids else c
                for c in self._order
            ],
        }
        return Plan.from_dict(data, "the plan", self.taxonomy)

    def set_plan(self, plan: Plan) -> None:
        """Show ``plan`` (after loading a file or resuming a session)."""
        self.classes.blockSignals(True)
        self._order = []
        for i in range(self.classes.count()):
            self.classes.item(i).setCheckState(QtCore.Qt.CheckState.Unchecked)
        for cid in plan.classes:
            self.set_checked(cid)
            self._order.append(cid)
        self.classes.blockSignals(False)
        self.name.setText(plan.name)
        self.repeats.setValue(plan.repeats)
        self.step.setValue(plan.rotation_step_deg)
        self.order.setCurrentIndex(max(self.order.findData(plan.order), 0))
        self._object_ids = dict(plan.object_ids)
        self._changed()

    def _item_changed(self, item: QtWidgets.QListWidgetItem) -> None:
        cid = item.data(QtCore.Qt.ItemDataRole.UserRole)
        if item.checkState() == QtCore.Qt.CheckState.Checked:
            if cid not in self._order:
                self._order.append(cid)
        elif cid in self._order:
            self._order.remove(cid)
        self._changed()

    def _filter(self, text: str) -> None:
        shown = {c.id for c in self.taxonomy.search(text)}
        for i in range(self.classes.count()):
            item = self.classes.item(i)
            item.setHidden(item.data(QtCore.Qt.ItemDataRole.UserRole) not in shown)

    def _changed(self, *_args) -> None:
        n = len(self._order)
        if n:
            r = self.repeats.value()
            self.summary.setText(
                f"{n} class{'es' if n != 1 else ''} x {r} repeat{'s' if r != 1 else ''} "
                f"= {n * r} trial{'s' if n * r != 1 else ''}"
            )
        else:
            self.summary.setText("Tick the classes to collect.")
        self.planChanged.emit()

    # -- files -----------------------------------------------------------------------------------
    def choose_and_load(self) -> None:
        """Ask for a plan file and show it."""
        path, _ = QtWidgets.QFileDialog.getOpenFileName(
            self, "Load plan", "", "Plans (*.toml);;All files (*)"
        )
        if path:
            self.load(Path(path))

    def load(self, path: Path) -> bool:
        """Show the plan in ``path``; False (with the reason shown) if it cannot be used."""
        try:
            self.set_plan(load_plan(path, self.taxonomy))
        except PlanError as err:
            self.summary.setText(f"<span style='color:#c62828'>{err}</span>")
            return False
        return True

    def choose_and_save(self) -> None:
        """Ask for a file name and save the plan on screen."""
        path, _ = QtWidgets.QFileDialog.getSaveFileName(
            self, "Save plan", "plan.toml", "Plans (*.toml)"
        )
        if path:
            self.save(Path(path))

    def save(self, path: Path) -> bool:
        """Write the plan on screen to ``path``."""
        try:
            atomic_write_text(path, plan_to_toml(self.plan()))
        except (PlanError, OSError) as err:
            self.summary.setText(f"<span style='color:#c62828'>{err}</span>")
            return False
        self.summary.setText(f"Saved to {path}.")
        return True
