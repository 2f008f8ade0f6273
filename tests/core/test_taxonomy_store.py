"""Editing the taxonomy: add, rename, recolour; validated, saved, reloaded."""

from __future__ import annotations

import pytest

from spectrogui.core.taxonomy.classes import TaxonomyError, load_taxonomy
from spectrogui.core.taxonomy.editing import TaxonomyStore


def test_edits_are_saved_and_ids_survive_a_rename(tmp_path):
    path = tmp_path / "taxonomy.toml"
    store = TaxonomyStore(path)
    seen = []
    store.add_listener(seen.append)
    vid = store.add_variety("Dragon fruit")
    assert vid == "dragon fruit" and "dragon fruit/fake" in store.taxonomy
    store.rename("kiwi", "Kiwifruit")
    store.recolour("kiwi", "#ABCDEF")
    again = load_taxonomy(path)
    assert again.display_name("kiwi/real") == "Kiwifruit (real)"
    assert again.colour("kiwi/real") == "#abcdef"
    assert len(again) == 34 and len(seen) == 3
    assert TaxonomyStore(path).taxonomy.ids == again.ids


def test_bad_edits_are_refused_and_change_nothing(tmp_path):
    store = TaxonomyStore(tmp_path / "t.toml")
    before = store.taxonomy.ids
    with pytest.raises(TaxonomyError, match="repeats the id"):
        store.add_variety("Kiwi")
    with pytest.raises(TaxonomyError, match="colour"):
        store.recolour("kiwi", "red")
    with pytest.raises(TaxonomyError, match="no variety 'durian'"):
        store.rename("durian", "Durian")
    with pytest.raises(TaxonomyError, match="not a usable variety name"):
        store.add_variety("!!!")
    assert store.taxonomy.ids == before and not (tmp_path / "t.toml").exists()


def test_a_damaged_user_file_falls_back_to_the_shipped_taxonomy_with_a_message(tmp_path):
    path = tmp_path / "taxonomy.toml"
    path.write_text("format = 'nope'")
    store = TaxonomyStore(path)
    assert len(store.taxonomy) == 32
    assert "shipped taxonomy is used instead" in store.load_error
