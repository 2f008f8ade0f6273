"""Waypoints: checked against the workspace, saved on every change, set from the robot."""

from __future__ import annotations

import numpy as np
import pytest

from spectrogui.core.grasp.waypoints import WaypointBook, WaypointError, json_saver, load_json
from spectrogui.devices.base import ArmState
from spectrogui.devices.workspace import WorkspaceBox

DEFAULTS = {
    "HOME": [0.1, -0.2, 0.3, 3.14, 0, 0],
    "PRE_GRASP": [0.3, 0, 0.13, 3.14, 0, 0],
    "GRASP": [0.3, 0, 0.03, 3.14, 0, 0],
}
BOX = WorkspaceBox((0.0, -0.4, 0.0), (0.5, 0.4, 0.4))


def state(pose, **kw):
    return ArmState(tcp_pose=np.array(pose, float), joints=np.zeros(6), moving=False, **kw)


def test_set_from_robot_is_saved_and_read_back(tmp_path):
    path = tmp_path / "wp.json"
    book = WaypointBook(DEFAULTS, check=BOX.check, save=json_saver(path))
    book.set_from_robot("GRASP", state([0.31, 0.01, 0.04, 3.14, 0, 0]))
    again = WaypointBook(DEFAULTS, stored=load_json(path), check=BOX.check)
    assert np.allclose(again.pose("GRASP"), [0.31, 0.01, 0.04, 3.14, 0, 0])
    assert np.allclose(again.pose("HOME"), DEFAULTS["HOME"])


def test_outside_the_box_moving_or_stopped_is_refused_and_nothing_changes(tmp_path):
    saved = []
    book = WaypointBook(DEFAULTS, check=BOX.check, save=saved.append)
    with pytest.raises(WaypointError, match="GRASP is refused: .*z = 0.5000 m is above"):
        book.set("GRASP", [0.3, 0, 0.5, 3.14, 0, 0])
    with pytest.raises(WaypointError, match="still moving"):
        book.set_from_robot("HOME", ArmState(np.zeros(6), np.zeros(6), moving=True))
    with pytest.raises(WaypointError, match="stopped for safety"):
        book.set_from_robot("HOME", state([0.1, 0, 0.1, 0, 0, 0], protective_stop=True))
    with pytest.raises(WaypointError, match="no arm pose"):
        book.set_from_robot("HOME", None)
    with pytest.raises(WaypointError, match="6 finite numbers"):
        book.set("HOME", [0, 0, float("nan"), 0, 0, 0])
    assert saved == [] and np.allclose(book.pose("GRASP"), DEFAULTS["GRASP"])


def test_a_stored_pose_now_outside_the_box_falls_back_to_the_default_with_a_message():
    book = WaypointBook(
        DEFAULTS, stored={"HOME": [0.9, 0, 0.3, 0, 0, 0], "NOPE": [0] * 6}, check=BOX.check
    )
    assert np.allclose(book.pose("HOME"), DEFAULTS["HOME"])
    assert any("HOME is refused" in p for p in book.load_problems)
    assert any("'NOPE'" in p for p in book.load_problems)


def test_a_failed_save_keeps_the_old_pose():
    def broken(_poses):
        raise OSError(28, "No space left on device")

    book = WaypointBook(DEFAULTS, save=broken)
    with pytest.raises(WaypointError, match="could not be saved"):
        book.set("HOME", [0.2, 0, 0.2, 0, 0, 0])
    assert np.allclose(book.pose("HOME"), DEFAULTS["HOME"])
