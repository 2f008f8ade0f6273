"""The labelling panel: class of the object (variety + real/fake), instance id, rotation.

The wizard shows the planned trial here; whatever the technician changes is emitted as
:attr:`LabellingPanel.changed` ``(field, value)``, and the wizard applies it to the trial in
progress (a label event) or to the next trial.
"""

from __future__ import annotations

from PySide6 import QtCore, QtGui, QtWidgets

from spectrogui.core.taxonomy.classes import Taxonomy
from spectrogui.core.taxonomy.editing import TaxonomyStore
from spectrogui.ui.labelling.class_picker import ClassPicker
from spectrogui.ui.labelling.taxonomy_editor import TaxonomyEditor

__all__ = ["LabellingPanel"]

# Alt+F and Alt+R belong to the File and Recording menus.
_KEYS = {"real": "Alt+L", "fake": "Alt+K"}


class LabellingPanel(QtWidgets.QWidget):
    """Picker, kind toggle, object id and rotation over a :class:`TaxonomyStore`.

    Keyboard: type to search and Enter to pick a variety; Alt+L / Alt+K real or fake;
    Alt+O the object id; Alt+N the rotation.
    """

    #: ``(field, value)``: "label" (class id), "object_id" (str or None), "rotation_deg".
    changed = QtCore.Signal(str, object)

    def __init__(self, store: TaxonomyStore, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.store = store
        self._label: str | None = None
        self._quiet = False
        self.current = QtWidgets.QLabel("No object")
        self.current.setObjectName("currentLabel")
        font = self.current.font()
        font.setPointSizeF(font.pointSizeF() * 1.6)
        font.setBold(True)
        self.current.setFont(font)
        self.picker = ClassPicker(store.taxonomy)
        self.kinds = QtWidgets.QButtonGroup(self)
        kind_row = QtWidgets.QHBoxLayout()
        self.kind_buttons: dict[str, QtWidgets.QRadioButton] = {}
        for i, kind in enumerate(store.taxonomy.kinds):
            key = _KEYS.get(kind)
            button = QtWidgets.QRadioButton(kind.capitalize() + (f"  ({key})" if key else ""))
            button.setObjectName(f"kind_{kind}")
            if key:
                shortcut = QtGui.QShortcut(QtGui.QKeySequence(key), self)
                shortcut.setContext(QtCore.Qt.ShortcutContext.WindowShortcut)
                shortcut.activated.connect(button.click)
            self.kinds.addButton(button, i)
            self.kind_buttons[kind] = button
            kind_row.addWidget(button)
        kind_row.addStretch(1)
        if self.kind_buttons:
            next(iter(self.kind_buttons.values())).setChecked(True)
        self.object_id = QtWidgets.QLineEdit()
        self.object_id.setObjectName("objectId")
        self.object_id.setPlaceholderText("e.g. kiwi-1 (which physical object)")
        self.rotation = QtWidgets.QDoubleSpinBox()
        self.rotation.setObjectName("rotation")
        self.rotation.setRange(-360.0, 360.0)
        self.rotation.setDecimals(0)
        self.rotation.setSuffix(" °")
        self.rotation.setKeyboardTracking(False)
        self.editor = TaxonomyEditor(store, self.picker.highlighted)

        form = QtWidgets.QFormLayout()
        form.addRow("Kind", kind_row)
        object_label = QtWidgets.QLabel("&Object id")
        object_label.setBuddy(self.object_id)
        form.addRow(object_label, self.object_id)
        rotation_label = QtWidgets.QLabel("Rotatio&n")
        rotation_label.setBuddy(self.rotation)
        form.addRow(rotation_label, self.rotation)
        layout = QtWidgets.QVBoxLayout(self)
        layout.addWidget(self.current)
        layout.addWidget(self.picker, 1)
        layout.addLayout(form)
        box = QtWidgets.QGroupBox("Taxonomy")
        QtWidgets.QVBoxLayout(box).addWidget(self.editor)
        layout.addWidget(box)

        self.picker.varietyPicked.connect(self._variety_picked)
        self.kinds.idToggled.connect(self._kind_toggled)
        self.object_id.editingFinished.connect(self._object_edited)
        self.rotation.valueChanged.connect(self._rotation_edited)
        self._unlisten = store.add_listener(
            lambda _t: QtCore.QMetaObject.invokeMethod(
                self, "_taxonomy_changed", QtCore.Qt.ConnectionType.QueuedConnection
            )
        )
        self.destroyed.connect(lambda *_: self._unlisten())
        self._show()

    # -- what is shown -------------------------------------------------------------------------
    @property
    def taxonomy(self) -> Taxonomy:
        """The taxonomy in use."""
        return self.store.taxonomy

    @property
    def label(self) -> str | None:
        """The class id shown, or None."""
        return self._label

    def kind(self) -> str:
        """The checked kind ("real" / "fake")."""
        for kind, button in self.kind_buttons.items():
            if button.isChecked():
                return kind
        return self.taxonomy.kinds[0]

    def set_current(
        self, label: str | None, object_id: str | None = None, rotation_deg: float | None = None
    ) -> None:
        """Show a trial's label fields without emitting :attr:`changed`."""
        self._quiet = True
        try:
            self._label = label
            cls = self.taxonomy.get(label)
            if cls is not None:
                self.kind_buttons[cls.kind].setChecked(True)
                self.picker.highlight(cls.variety)
            self.object_id.setText(object_id or "")
            self.rotation.setValue(float(rotation_deg or 0.0))
        finally:
            self._quiet = False
        self._show()

    def _show(self) -> None:
        name = self.taxonomy.display_name(self._label) if self._label else "No object"
        self.current.setText(name)
        colour = self.taxonomy.colour(self._label) if self._label else "#808080"
        self.current.setStyleSheet(f"color: {QtGui.QColor(colour).darker(110).name()};")

    @QtCore.Slot()
    def _taxonomy_changed(self) -> None:
        self.picker.set_taxonomy(self.taxonomy)
        self._show()

    # -- edits -----------------------------------------------------------------------------------
    def _emit(self, field: str, value) -> None:
        if not self._quiet:
            self.changed.emit(field, value)

    def _variety_picked(self, variety_id: str) -> None:
        self._label = self.taxonomy.variety(variety_id).class_of(self.kind()).id
        self._show()
        self._emit("label", self._label)

    def _kind_toggled(self, _id: int, checked: bool) -> None:
        if not checked or self._quiet or self._label is None:
            return
        variety = self.taxonomy.variety_of(self._label)
        try:
            new = self.taxonomy.variety(variety).class_of(self.kind()).id
        except KeyError:
            return
        if new != self._label:
            self._label = new
            self._show()
            self._emit("label", new)

    def _object_edited(self) -> None:
        text = self.object_id.text().strip()
        self._emit("object_id", text or None)

    def _rotation_edited(self, value: float) -> None:
        self._emit("rotation_deg", float(value))
