"""Typed settings that validate, notify listeners, and persist crash-safely.

A :class:`Setting` is one typed value with limits and a unit; widgets bind to it both ways
(``spectrogui.ui.bindings``) and device code listens to it. A :class:`SettingsStore` owns a
group of settings and writes them to a JSON file atomically on every change, so a crash never
loses a setting the operator already changed and never leaves a half-written file.
"""

from __future__ import annotations

import json
import logging
import threading
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from spectrogui.atomic_file import atomic_write_text, set_aside

log = logging.getLogger(__name__)

__all__ = ["SettingError", "Setting", "SettingsStore"]


class SettingError(ValueError):
    """A value that a setting does not accept; the message names the setting and the range."""


class Setting:
    """One typed, validated value.

    ``dtype`` is ``float``, ``int``, ``bool`` or ``str``. ``minimum``/``maximum`` bound numbers;
    ``choices`` restricts strings. ``unit`` and ``label`` are for display.
    Listeners are called as ``listener(value)`` on the thread that changed the value.
    """

    def __init__(
        self,
        name: str,
        default: Any,
        *,
        dtype: type | None = None,
        minimum: float | None = None,
        maximum: float | None = None,
        choices: Sequence[str] | None = None,
        unit: str = "",
        label: str = "",
        description: str = "",
    ) -> None:
        self.name = name
        self.dtype = dtype or type(default)
        if self.dtype not in (float, int, bool, str):
            raise TypeError(f"setting {name}: unsupported type {self.dtype!r}")
        self.minimum = minimum
        self.maximum = maximum
        self.choices = tuple(choices) if choices is not None else None
        self.unit = unit
        self.label = label or name.rsplit(".", 1)[-1].replace("_", " ").capitalize()
        self.description = description
        self._listeners: list[Callable[[Any], None]] = []
        self._lock = threading.Lock()
        self.default = self.validate(default)
        self._value = self.default

    def validate(self, value: Any) -> Any:
        """Return ``value`` coerced to the setting's type, or raise :class:`SettingError`."""
        try:
            if self.dtype is bool:
                if isinstance(value, str):
                    if value.lower() not in ("true", "false", "1", "0"):
                        raise ValueError(value)
                    value = value.lower() in ("true", "1")
                value = bool(value)
            elif self.dtype is int:
                if isinstance(value, float) and not value.is_integer():
                    raise ValueError(value)
                value = int(value)
            elif self.dtype is float:
                value = float(value)
                if value != value or value in (float("inf"), float("-inf")):
                    raise ValueError(value)
            else:
                value = str(value)
        except (TypeError, ValueError):
            raise SettingError(
                f"{self.label}: {value!r} is not a valid {self.dtype.__name__}."
            ) from None
        if self.dtype in (int, float):
            if self.minimum is not None and value < self.minimum:
                raise SettingError(
                    f"{self.label}: {value:g} {self.unit} is below the minimum "
                    f"{self.minimum:g} {self.unit}.".replace("  ", " ")
                )
            if self.maximum is not None and value > self.maximum:
                raise SettingError(
                    f"{self.label}: {value:g} {self.unit} is above the maximum "
                    f"{self.maximum:g} {self.unit}.".replace("  ", " ")
                )
        if self.choices is not None and value not in self.choices:
            raise SettingError(f"{self.label}: {value!r} is not one of {', '.join(self.choices)}.")
        return value

    @property
    def value(self) -> Any:
        """The current value."""
        return self._value

    @value.setter
    def value(self, new: Any) -> None:
        self.set(new)

    def set(self, new: Any) -> bool:
        """Validate and store ``new``; notify listeners if it changed. Returns True if changed."""
        new = self.validate(new)
        with self._lock:
            if new == self._value:
                return False
            self._value = new
            listeners = list(self._listeners)
        for listener in listeners:
            listener(new)
        return True

    def add_listener(self, listener: Callable[[Any], None]) -> Callable[[], None]:
        """Call ``listener(value)`` on every change; returns a function that removes it."""
        with self._lock:
            self._listeners.append(listener)

        def remove() -> None:
            with self._lock:
                if listener in self._listeners:
                    self._listeners.remove(listener)

        return remove

    def reset(self) -> None:
        """Go back to the default value."""
        self.set(self.default)

    def __repr__(self) -> str:
        return f"Setting({self.name}={self._value!r})"


class SettingsStore:
    """A named group of settings persisted to ``path`` (JSON) on every change.

    Unknown keys in the file are kept (a newer app's settings survive an older app); values
    that fail validation fall back to the default with a warning in :attr:`load_warnings`.
    ``path`` None keeps everything in memory (tests, headless tools).
    """

    def __init__(self, path: Path | str | None = None, settings: Sequence[Setting] = ()) -> None:
        self.path = Path(path) if path is not None else None
        self._settings: dict[str, Setting] = {}
        self._extra: dict[str, Any] = {}
        self.load_warnings: list[str] = []
        self._loading = False
        for s in settings:
            self.add(s)

    def add(self, setting: Setting) -> Setting:
        """Register ``setting``; its changes are saved from now on. Returns it."""
        if setting.name in self._settings:
            raise KeyError(f"setting {setting.name} already registered")
        self._settings[setting.name] = setting
        if setting.name in self._extra:
            self._apply_loaded(setting, self._extra.pop(setting.name))
        setting.add_listener(lambda _v: self._changed())
        return setting

    def __getitem__(self, name: str) -> Setting:
        return self._settings[name]

    def __contains__(self, name: str) -> bool:
        return name in self._settings

    def __iter__(self):
        return iter(self._settings.values())

    def values(self) -> dict[str, Any]:
        """``{name: value}`` of every registered setting."""
        return {name: s.value for name, s in self._settings.items()}

    def _apply_loaded(self, setting: Setting, raw: Any) -> None:
        try:
            setting.set(raw)
        except SettingError as err:
            self.load_warnings.append(f"{err} Using the default {setting.default!r}.")

    def load(self) -> None:
        """Read the file (if any) into the settings. A damaged file is renamed aside
        (``settings.json.broken-DATE``) and the defaults are used."""
        if self.path is None or not self.path.exists():
            return
        try:
            data = json.loads(self.path.read_text(encoding="utf-8"))
            if not isinstance(data, dict):
                raise ValueError("not a JSON object")
        except (OSError, ValueError, RecursionError) as err:
            why = "nested too deeply" if isinstance(err, RecursionError) else str(err)
            aside = set_aside(self.path)
            where = f"it was moved to {aside}" if aside else "it could not be moved aside"
            self.load_warnings.append(
                f"Settings file {self.path} could not be read ({why}); {where} and defaults "
                "are used."
            )
            return
        self._loading = True
        try:
            for name, raw in data.items():
                if name in self._settings:
                    self._apply_loaded(self._settings[name], raw)
                else:
                    self._extra[name] = raw
        finally:
            self._loading = False

    def _changed(self) -> None:
        if not self._loading:
            self.save()

    def save(self) -> None:
        """Write every setting (and unknown keys kept from the file) atomically."""
        if self.path is None:
            return
        data = dict(self._extra)
        data.update(self.values())
        try:
            atomic_write_text(self.path, json.dumps(data, indent=2, sort_keys=True) + "\n")
        except OSError as err:
            log.error("could not save settings to %s: %s", self.path, err)
