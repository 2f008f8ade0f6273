"""Grasp profiles per class in the taxonomy: real 20-235 N force scale, the gentlest
default for unknown and undecided, edits saved to and read back from taxonomy.toml, and a
profile above a plan's cap refused."""

from __future__ import annotations

import pytest

from spectrogui.core.taxonomy.classes import TaxonomyError, load_taxonomy
from spectrogui.core.taxonomy.editing import TaxonomyStore
from spectrogui.core.taxonomy.grasp_profiles import (
    GENTLEST,
    GraspProfile,
    GraspProfileError,
    GraspProfiles,
)

KIWI = GraspProfile(grip_force_n=25.0, finger_speed=0.2, lift_speed_m_s=0.05, hold_s=1.0)
FAKE = GraspProfile(grip_force_n=80.0, finger_speed=0.6, lift_speed_m_s=0.2, hold_s=0.5)


def test_unknown_undecided_and_classes_without_a_profile_get_the_gentlest():
    profiles = GraspProfiles({"kiwi/real": KIWI, "kiwi/fake": FAKE})
    assert profiles.for_class("kiwi/fake") is FAKE
    for cid in (None, "unknown", "banana/real"):
        assert profiles.for_class(cid) == GENTLEST
    assert GENTLEST.grip_force_n == 20.0  # the gripper's lowest force


@pytest.mark.parametrize(
    "field, value, words",
    [
        ("grip_force_n", 5.9, "20 to 235 N"),
        ("grip_force_n", 300.0, "20 to 235 N"),
        ("finger_speed", 0.0, "finger_speed"),
        ("lift_speed_m_s", float("nan"), "lift_speed_m_s"),
        ("hold_s", -1.0, "hold_s"),
    ],
)
def test_a_profile_outside_the_gripper_range_is_refused_naming_the_field(field, value, words):
    table = {**KIWI.to_dict(), field: value}
    with pytest.raises(GraspProfileError, match=words):
        GraspProfile.from_dict(table, "profiles.'kiwi/real'")


def test_a_default_firmer_than_a_class_is_refused():
    with pytest.raises(GraspProfileError, match="must be the gentlest"):
        GraspProfiles({"kiwi/real": KIWI}, default=FAKE)


def test_a_profile_above_the_plans_cap_is_refused_and_one_below_passes():
    profiles = GraspProfiles({"kiwi/real": KIWI, "kiwi/fake": FAKE})
    assert profiles.within(KIWI, 60.0) is KIWI
    with pytest.raises(GraspProfileError, match="above the plan's cap of 60 N"):
        profiles.within(FAKE, 60.0)


def test_profiles_edited_in_the_store_are_saved_and_read_back(tmp_path):
    path = tmp_path / "taxonomy.toml"
    store = TaxonomyStore(path)
    store.set_profile("kiwi/real", KIWI)
    store.set_profile("kiwi/fake", FAKE)
    again = load_taxonomy(path)
    assert again.profiles.for_class("kiwi/real") == KIWI
    assert again.profiles.for_class("kiwi/fake") == FAKE
    assert again.profiles.for_class(None) == GENTLEST
    store.set_profile("kiwi/fake", None)  # back to the default
    assert load_taxonomy(path).profiles.for_class("kiwi/fake") == GENTLEST
    with pytest.raises(TaxonomyError, match="20 to 235 N"):
        store.set_profile("kiwi/real", GraspProfile(300.0, 0.5, 0.1, 1.0))
    assert load_taxonomy(path).profiles.for_class("kiwi/real") == KIWI  # unchanged


def test_a_taxonomy_file_with_a_profile_for_no_class_is_refused(tmp_path):
    store = TaxonomyStore(tmp_path / "taxonomy.toml")
    with pytest.raises(TaxonomyError, match="there is no class 'durian/real'"):
        store.set_profile("durian/real", KIWI)
