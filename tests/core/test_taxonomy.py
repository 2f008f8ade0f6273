"""The class taxonomy: the shipped file, lookups, search, and clear errors for bad files."""

from __future__ import annotations

import pytest

from spectrogui.core.taxonomy.classes import (
    TaxonomyError,
    default_taxonomy,
    load_taxonomy,
    parse_taxonomy,
)
from spectrogui.devices.sim.materials import MATERIALS, material_ids
from spectrogui.resources import resource_path

VARIETIES = [
    "kiwi",
    "banana",
    "green grape",
    "lemon",
    "mango",
    "avocado",
    "plum",
    "orange",
    "red apple",
    "pear",
    "strawberry",
    "red grape",
    "black grape",
    "green apple",
    "peach",
    "lime",
]


def test_shipped_taxonomy_has_16_varieties_real_and_fake_matching_the_sim_rig():
    tax = default_taxonomy()
    assert [v.id for v in tax.varieties] == VARIETIES
    assert len(tax) == 32
    assert tax.ids == material_ids()  # same ids, same order as the simulated materials
    assert [c.display_name for c in tax] == [m.display_name for m in MATERIALS]
    assert tax["kiwi/real"].display_name == "Kiwi (real)"
    assert tax["green apple/fake"].display_name == "Green apple (fake)"
    colours = [v.colour for v in tax.varieties]
    assert len(set(colours)) == 16 and all(c.startswith("#") and len(c) == 7 for c in colours)
    assert tax["kiwi/real"].colour == tax["kiwi/fake"].colour
    assert resource_path("taxonomy.toml").is_file()


def test_lookups_answer_for_labels_outside_the_taxonomy():
    tax = default_taxonomy()
    assert "lime/fake" in tax and "coconut/real" not in tax
    assert tax.display_name(None) == "unlabelled"
    assert tax.display_name("plastic bottle") == "plastic bottle"
    assert tax.colour("plastic bottle") == "#808080"
    assert tax.colour("kiwi/rotten") == tax.variety("kiwi").colour  # variety still known
    assert tax.variety_of("pear/fake") == "pear" and tax.variety_of("bottle") is None
    labels = ["zzz", None, "lime/real", "kiwi/fake", "aaa"]
    assert sorted(labels, key=tax.order_key) == ["kiwi/fake", "lime/real", "aaa", "zzz", None]
    assert tax.variety("plum").class_of("fake").id == "plum/fake"
    with pytest.raises(KeyError, match="coconut"):
        tax["coconut/real"]


def test_search_matches_every_word_and_puts_prefix_matches_first():
    tax = default_taxonomy()
    assert [c.id for c in tax.search("kiwi")] == ["kiwi/real", "kiwi/fake"]
    assert [c.id for c in tax.search("grape fake")] == [
        "green grape/fake",
        "red grape/fake",
        "black grape/fake",
    ]
    assert [c.id for c in tax.search("APPLE")][:2] == ["red apple/real", "red apple/fake"]
    hits = [c.id for c in tax.search("gr")]
    assert hits[:2] == ["green grape/real", "green grape/fake"]  # "Green..." starts with gr
    assert "red grape/real" in hits
    assert len(tax.search("")) == 32 and tax.search("coconut") == []


def good():
    return {
        "format": "spectrogui-taxonomy",
        "version": 1,
        "kinds": ["real", "fake"],
        "varieties": [
            {"id": "kiwi", "name": "Kiwi", "colour": "#8c6d31"},
            {"id": "lime", "name": "Lime", "colour": "#32a852"},
        ],
    }


def test_a_small_valid_taxonomy():
    tax = parse_taxonomy(good(), "mine.toml")
    assert tax.ids == ["kiwi/real", "kiwi/fake", "lime/real", "lime/fake"]
    assert [c.index for c in tax] == [0, 1, 2, 3]


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda d: d.update(format="other"), "not a SpectroGUI taxonomy"),
        (lambda d: d.update(version=2), "newer than this app"),
        (lambda d: d.update(version="1"), "integer 'version'"),
        (lambda d: d.update(kinds=[]), "needs 'kinds'"),
        (lambda d: d.update(kinds=["real", "real"]), "kind twice"),
        (lambda d: d.update(varieties=[]), "no [[varieties]]"),
        (lambda d: d["varieties"][1].update(id="kiwi"), "variety 2 ('kiwi') repeats the id"),
        (lambda d: d["varieties"][1].update(colour="#8C6D31"), "repeats the colour of variety 1"),
        (lambda d: d["varieties"][1].update(name="KIWI"), "repeats the name"),
        (lambda d: d["varieties"][0].update(colour="brown"), "variety 1 ('kiwi') needs a 'colour'"),
        (lambda d: d["varieties"][0].update(id="Kiwi/Real"), "variety 1 needs an 'id'"),
        (lambda d: d["varieties"][0].pop("name"), "needs a 'name'"),
        (lambda d: d["varieties"][0].update(color="#000000"), "unknown keys ['color']"),
        (lambda d: d["varieties"].append("lemon"), "variety 3 is not a table"),
    ],
)
def test_bad_taxonomies_name_the_entry_and_the_problem(change, message):
    data = good()
    change(data)
    with pytest.raises(TaxonomyError) as err:
        parse_taxonomy(data, "mine.toml")
    assert str(err.value).startswith("mine.toml: ")
    assert message in str(err.value)


def test_bad_files_give_one_clear_message(tmp_path):
    with pytest.raises(TaxonomyError, match="does not exist"):
        load_taxonomy(tmp_path / "missing.toml")
    with pytest.raises(TaxonomyError, match="is a folder"):
        load_taxonomy(tmp_path)
    broken = tmp_path / "broken.toml"
    broken.write_text('format = "spectrogui-taxonomy"\nversion = \n')
    with pytest.raises(TaxonomyError, match=r"broken\.toml: is not valid TOML"):
        load_taxonomy(broken)
    binary = tmp_path / "binary.toml"
    binary.write_bytes(b"\xff\xfe\x00\x81")
    with pytest.raises(TaxonomyError, match="not a text"):
        load_taxonomy(binary)
    ok = tmp_path / "ok.toml"
    ok.write_text(resource_path("taxonomy.toml").read_text())
    assert load_taxonomy(ok).ids == default_taxonomy().ids
