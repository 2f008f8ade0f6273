"""Typed settings: validation, listeners, crash-safe persistence."""

from __future__ import annotations

import json
import os

import pytest

from spectrogui.core.settings import Setting, SettingError, SettingsStore


def make_store(path):
    store = SettingsStore(
        path,
        [
            Setting(
                "spec.integration_time_ms",
                10.0,
                minimum=0.1,
                maximum=100.0,
                unit="ms",
                label="Integration time",
            ),
            Setting("spec.scans", 1, minimum=1, maximum=50),
            Setting("display.mode", "raw", choices=["raw", "reflectance"]),
            Setting("display.refs", True),
        ],
    )
    store.load()
    return store


def test_values_are_validated_with_a_message_naming_the_setting():
    s = Setting(
        "spec.integration_time_ms",
        10.0,
        minimum=0.1,
        maximum=100.0,
        unit="ms",
        label="Integration time",
    )
    with pytest.raises(SettingError, match="Integration time: 200 ms is above the maximum 100"):
        s.set(200)
    with pytest.raises(SettingError, match="not a valid float"):
        s.set("fast")
    with pytest.raises(SettingError):
        s.set(float("nan"))
    assert s.value == 10.0
    n = Setting("scans", 1, minimum=1)
    with pytest.raises(SettingError):
        n.set(2.5)
    n.set("3")
    assert n.value == 3


def test_listeners_hear_changes_only(tmp_path):
    s = Setting("x", 1)
    heard = []
    remove = s.add_listener(heard.append)
    s.set(1)
    s.set(2)
    remove()
    s.set(3)
    assert heard == [2]


def test_settings_survive_a_restart_and_each_change_is_on_disk_at_once(tmp_path):
    path = tmp_path / "settings.json"
    store = make_store(path)
    store["spec.integration_time_ms"].set(42.5)
    # No explicit save: a crash right now must not lose the change.
    assert json.loads(path.read_text())["spec.integration_time_ms"] == 42.5
    store["display.mode"].set("reflectance")
    again = make_store(path)
    assert again["spec.integration_time_ms"].value == 42.5
    assert again["display.mode"].value == "reflectance"
    assert again["spec.scans"].value == 1


def test_corrupt_file_is_moved_aside_and_defaults_used(tmp_path):
    path = tmp_path / "settings.json"
    path.write_text('{"spec.scans": 4,')  # truncated by a crash of some other tool
    store = make_store(path)
    assert store["spec.scans"].value == 1
    assert "could not be read" in store.load_warnings[0]
    (aside,) = tmp_path.glob("settings.json.broken-*")
    assert aside.read_text() == '{"spec.scans": 4,'


def test_out_of_range_value_in_file_falls_back_with_warning_and_unknown_keys_are_kept(tmp_path):
    path = tmp_path / "settings.json"
    path.write_text(json.dumps({"spec.scans": 9999, "future.feature": "on"}))
    store = make_store(path)
    assert store["spec.scans"].value == 1
    assert "above the maximum" in store.load_warnings[0]
    store["spec.scans"].set(5)
    data = json.loads(path.read_text())
    assert data["future.feature"] == "on" and data["spec.scans"] == 5


def test_failed_write_keeps_previous_file(tmp_path, monkeypatch):
    path = tmp_path / "settings.json"
    store = make_store(path)
    store["spec.scans"].set(7)

    def boom(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", boom)
    store["spec.scans"].set(8)  # logged, not raised: the operator keeps working
    monkeypatch.undo()
    assert json.loads(path.read_text())["spec.scans"] == 7
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]
