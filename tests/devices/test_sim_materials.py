"""The simulated spectral library: 32 distinct materials whose fakes betray themselves in
the NIR, plus the calibration targets."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from spectrogui.devices.sim.materials import (
    DARK_CAP,
    MATERIALS,
    VARIETIES,
    WHITE_TILE,
    get_target,
    material_ids,
)

WL = np.linspace(350.0, 1150.0, 801)
VIS = (WL >= 400) & (WL <= 700)
NIR = (WL >= 750) & (WL <= 1100)
VARIETY_NAMES = [v.name for v in VARIETIES]


def at(curve: np.ndarray, nm: float) -> float:
    return float(np.interp(nm, WL, curve))


def test_sixteen_varieties_real_and_fake_make_32_materials():
    assert len(VARIETY_NAMES) == 16
    for name in (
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
    ):
        assert name in VARIETY_NAMES
    ids = material_ids()
    assert len(ids) == 32 == len(set(ids))
    assert "kiwi/real" in ids and "kiwi/fake" in ids
    kiwi = get_target("kiwi/real")
    assert kiwi.display_name == "Kiwi (real)" and kiwi.is_real and kiwi.variety == "kiwi"
    assert get_target("kiwi/fake").display_name == "Kiwi (fake)"


def test_unknown_material_names_the_choices():
    with pytest.raises(KeyError, match="kiwi/real"):
        get_target("durian/real")


def test_widths_are_realistic_and_fit_the_gripper():
    w = {m.variety: m.width_mm for m in MATERIALS}
    for grape in ("green grape", "red grape", "black grape"):
        assert 15 <= w[grape] <= 25
    for apple in ("red apple", "green apple"):
        assert 65 <= w[apple] <= 85
    assert all(0 < m.width_mm < 85 for m in MATERIALS)


def test_reflectance_is_deterministic_bounded_and_keeps_shape():
    for m in MATERIALS:
        r = m.reflectance(WL)
        assert r.shape == WL.shape
        assert np.all((r >= 0) & (r <= 1))
        np.testing.assert_array_equal(r, m.reflectance(WL.copy()))
    grid = WL.reshape(801, 1)
    assert MATERIALS[0].reflectance(grid).shape == (801, 1)


@pytest.mark.parametrize("variety", VARIETY_NAMES)
def test_fake_matches_the_colour_but_not_the_nir(variety):
    real = get_target(f"{variety}/real").reflectance(WL)
    fake = get_target(f"{variety}/fake").reflectance(WL)
    d = np.abs(real - fake)
    assert d[NIR].mean() > 4 * d[VIS].mean(), (d[NIR].mean(), d[VIS].mean())
    assert d[NIR].mean() > 0.08
    # same visible curve within a few %
    vis = (WL >= 420) & (WL <= 700)
    assert np.max(d[vis] / np.maximum(real[vis], 0.02)) < 0.06


@pytest.mark.parametrize("variety", VARIETY_NAMES)
def test_real_fruit_has_water_bands_and_a_high_nir_plateau_fakes_do_not(variety):
    real = get_target(f"{variety}/real").reflectance(WL)
    fake = get_target(f"{variety}/fake").reflectance(WL)

    def dip_970(r):  # depth of the 970 nm band relative to its shoulders
        return 1 - at(r, 972) / (0.5 * (at(r, 900) + at(r, 1045)))

    assert dip_970(real) > 0.04
    assert dip_970(fake) < 0.015
    assert 0.4 < at(real, 850) < 0.9
    assert at(real, 1150) < 0.9 * at(real, 1080)  # falling beyond ~1100 nm (water at 1200)
    # the NIR plateau is about as bright as the brightest visible colour, or brighter
    assert at(real, 850) > 0.9 * real[VIS].max()


@pytest.mark.parametrize("variety", VARIETY_NAMES)
def test_fakes_show_weak_ch_overtone_dips(variety):
    fake = get_target(f"{variety}/fake").reflectance(WL)
    for centre in (912, 1020):
        shoulders = 0.5 * (at(fake, centre - 35) + at(fake, centre + 35))
        depth = 1 - at(fake, centre) / shoulders
        assert 0.01 < depth < 0.08, (centre, depth)


def test_pigments_show_where_they_should():
    for green in ("green apple", "lime", "avocado", "green grape"):
        r = get_target(f"{green}/real").reflectance(WL)
        assert at(r, 675) < 0.6 * at(r, 550) and at(r, 675) < 0.6 * at(r, 760)  # chlorophyll
    for red in ("red apple", "strawberry", "plum", "black grape"):
        r = get_target(f"{red}/real").reflectance(WL)
        assert at(r, 545) < 0.5 * at(r, 660)  # anthocyanins
    for yellow in ("banana", "lemon", "orange", "mango"):
        r = get_target(f"{yellow}/real").reflectance(WL)
        assert at(r, 470) < 0.5 * at(r, 600)  # carotenoids


def test_no_two_materials_are_near_identical():
    rng = (WL >= 400) & (WL <= 1100)
    curves = {m.id: m.reflectance(WL)[rng] for m in MATERIALS}
    closest = min(
        (float(np.sqrt(np.mean((curves[a] - curves[b]) ** 2))), a, b)
        for a, b in itertools.combinations(curves, 2)
    )
    assert closest[0] > 0.025, closest


def test_calibration_targets():
    white = WHITE_TILE.reflectance(WL)
    assert np.all(np.abs(white[(WL >= 450) & (WL <= 1050)] - 0.99) < 0.01)
    assert at(white, 350) < at(white, 500)  # slight fall-off at the edges
    assert np.all(DARK_CAP.reflectance(WL) == 0)
    assert get_target("white_tile") is WHITE_TILE and get_target("dark_cap") is DARK_CAP
    assert WHITE_TILE.held_at_probe and DARK_CAP.blocks_ambient
    assert not MATERIALS[0].held_at_probe
