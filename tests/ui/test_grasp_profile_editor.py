"""The taxonomy editor's grasp-profile fields: pick a class, type the force, Apply; the
profile is saved to taxonomy.toml; a default firmer than a class is refused on screen."""

from __future__ import annotations

from PySide6 import QtCore

from spectrogui.core.taxonomy.classes import load_taxonomy
from spectrogui.core.taxonomy.editing import TaxonomyStore
from spectrogui.ui.labelling.taxonomy_editor import TaxonomyEditor

LEFT = QtCore.Qt.MouseButton.LeftButton


def _type(qtbot, spin, text: str) -> None:
    spin.selectAll()
    qtbot.keyClicks(spin, text)
    spin.interpretText()


def test_a_class_profile_typed_and_applied_is_saved_and_the_default_stays_gentlest(qtbot, tmp_path):
    path = tmp_path / "taxonomy.toml"
    editor = TaxonomyEditor(TaxonomyStore(path), lambda: None)
    qtbot.addWidget(editor)
    editor.show()
    assert editor.profile_class.currentData() == "default"
    assert editor.force.value() == 20.0  # the gentlest: the gripper's lowest force
    editor.profile_class.setCurrentIndex(editor.profile_class.findData("kiwi/fake"))
    _type(qtbot, editor.force, "80")
    _type(qtbot, editor.finger_speed, "0.6")
    qtbot.mouseClick(editor.apply_profile, LEFT)
    assert "grips with 80 N" in editor.message.text()
    saved = load_taxonomy(path).profiles
    assert saved.for_class("kiwi/fake").grip_force_n == 80.0
    assert saved.for_class("kiwi/fake").finger_speed == 0.6
    assert saved.for_class("kiwi/real").grip_force_n == 20.0  # no profile: the default
    # a default firmer than kiwi/fake's would not be the gentlest: refused, nothing saved
    editor.profile_class.setCurrentIndex(0)
    _type(qtbot, editor.force, "100")
    qtbot.mouseClick(editor.apply_profile, LEFT)
    assert "must be the gentlest" in editor.message.text()
    assert load_taxonomy(path).profiles.default.grip_force_n == 20.0
    # back to the default for kiwi/fake
    editor.profile_class.setCurrentIndex(editor.profile_class.findData("kiwi/fake"))
    assert editor.force.value() == 80.0
    qtbot.mouseClick(editor.reset_profile, LEFT)
    assert load_taxonomy(path).profiles.for_class("kiwi/fake").grip_force_n == 20.0
