"""The grasp wizard's control reads its settings through typed sources, afresh each run."""

from __future__ import annotations

import pytest

from spectrogui.app import SettingsMotion
from spectrogui.composition import make_settings
from spectrogui.core.grasp.collection_control import CollectionControl, FixedMotion
from spectrogui.core.grasp.waypoints import WaypointBook
from spectrogui.devices.sim.world import SimWorld

POSES = {"HOME": SimWorld.HOME, "PRE_GRASP": SimWorld.PRE_GRASP, "GRASP": SimWorld.GRASP}


def control(motion) -> CollectionControl:
    return CollectionControl(None, None, None, WaypointBook(POSES), motion=motion)


def test_the_next_run_uses_the_settings_changed_since_the_last_one(tmp_path):
    settings = make_settings(tmp_path / "settings.json")
    ctl = control(SettingsMotion(settings, {"max_speed_m_s": 0.4}))
    settings["sequence.hold_s"].set(0.7)
    settings["sequence.speed_m_s"].set(0.2)
    first = ctl.sequence_config()
    assert (first.hold_s, first.speed_m_s, first.max_speed_m_s) == (0.7, 0.2, 0.4)
    settings["sequence.speed_m_s"].set(0.9)  # above the rig file's limit: capped
    settings["sequence.hold_s"].set(2.0)
    second = ctl.sequence_config()
    assert (second.hold_s, second.speed_m_s) == (2.0, 0.4)


def test_fixed_settings_apply_and_bad_ones_are_refused_with_their_name():
    assert control(FixedMotion.of(speed_m_s=0.5, hold_s=0.2)).sequence_config().hold_s == 0.2
    assert control(None).sequence_config().hold_s == 1.0  # the defaults
    with pytest.raises(ValueError, match="hold_s"):
        control(FixedMotion.of(hold_s=-1.0)).sequence_config()
