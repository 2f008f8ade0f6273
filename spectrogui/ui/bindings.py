"""Bind typed settings to widgets both ways (the ScopeFoundry pattern).

A widget edit sets the setting (an invalid value is refused, the widget reverts and says why
in its tooltip); a setting changed elsewhere, on any thread, updates the widget through a
queued signal so widgets are only touched on the GUI thread.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from PySide6 import QtCore, QtWidgets

from spectrogui.core.settings import Setting, SettingError

__all__ = ["bind"]


class _Bridge(QtCore.QObject):
    """Carries setting changes to the GUI thread."""

    changed = QtCore.Signal(object)


def _attach(widget: QtWidgets.QWidget, setting: Setting, apply) -> None:
    bridge = _Bridge(widget)
    bridge.changed.connect(apply, QtCore.Qt.ConnectionType.QueuedConnection)
    remove = setting.add_listener(bridge.changed.emit)
    widget.destroyed.connect(lambda *_: remove())
    tip = setting.description
    if tip:
        widget.setToolTip(tip)
    widget.setProperty("setting", setting.name)


def _set_from_widget(widget: QtWidgets.QWidget, setting: Setting, value: Any, revert) -> None:
    try:
        setting.set(value)
        widget.setToolTip(setting.description)
    except SettingError as err:
        widget.setToolTip(str(err))
        revert(setting.value)


def _silently(widget: QtWidgets.QWidget, show: Callable[[Any], None]) -> Callable[[Any], None]:
    """``show(value)`` on ``widget`` without emitting its change signals (a value coming
    from the setting must not be written back to it)."""

    def apply(value: Any) -> None:
        blocked = widget.blockSignals(True)
        try:
            show(value)
        finally:
            widget.blockSignals(blocked)

    return apply


def bind(
    setting: Setting, widget: QtWidgets.QWidget, items: Sequence[tuple[Any, str]] | None = None
) -> QtWidgets.QWidget:
    """Bind ``setting`` to ``widget`` (spin box, check box, combo box or line edit) and
    return the widget. A line edit applies its text on Enter or when it loses focus.

    For a combo box, ``items`` are ``(value, label)`` pairs; by default the setting's choices.
    Numeric limits and the unit are copied onto spin boxes.
    """
    if isinstance(widget, (QtWidgets.QSpinBox, QtWidgets.QDoubleSpinBox)):
        if setting.minimum is not None:
            widget.setMinimum(setting.minimum)
        if setting.maximum is not None:
            widget.setMaximum(setting.maximum)
        if setting.unit:
            widget.setSuffix(f" {setting.unit}")
        widget.setKeyboardTracking(False)  # apply on Enter/focus-out, not per keystroke
        widget.setValue(setting.value)
        apply = _silently(widget, widget.setValue)
        widget.valueChanged.connect(lambda v: _set_from_widget(widget, setting, v, apply))
    elif isinstance(widget, QtWidgets.QCheckBox):
        widget.setChecked(bool(setting.value))
        apply = _silently(widget, lambda v: widget.setChecked(bool(v)))
        widget.toggled.connect(lambda v: _set_from_widget(widget, setting, v, apply))
    elif isinstance(widget, QtWidgets.QComboBox):
        pairs = list(items) if items is not None else [(c, c) for c in (setting.choices or ())]
        for value, label in pairs:
            widget.addItem(label, value)

        def select(v):
            idx = widget.findData(v)
            if idx >= 0:
                widget.setCurrentIndex(idx)

        apply = _silently(widget, select)
        apply(setting.value)
        widget.currentIndexChanged.connect(
            lambda i: _set_from_widget(widget, setting, widget.itemData(i), apply)
        )
    elif isinstance(widget, QtWidgets.QLineEdit):
        widget.setText(str(setting.value))
        apply = _silently(widget, lambda v: widget.setText(str(v)))
        widget.editingFinished.connect(
            lambda: _set_from_widget(widget, setting, widget.text().strip(), apply)
        )
    else:
        raise TypeError(f"cannot bind a setting to {type(widget).__name__}")
    _attach(widget, setting, apply)
    return widget
