"""Tests for spectrogui.core.spectra.spectrum: references, reflectance, masking, smoothing, files."""

from __future__ import annotations

import csv
import json
import os
import threading
import time
from dataclasses import FrozenInstanceError, dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from spectrogui.core.spectra.calibration import (
    Calibration,
    Reference,
    ReferenceAccumulator,
    dark_correct,
)
from spectrogui.core.spectra.spectrum import (
    SATURATION_COUNTS,
    SpectrumError,
    as_spectrum,
    saturated_mask,
    savgol_smooth,
)

SLURP = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "slurp"
T0 = 1_700_000_000.0  # a fixed wall-clock time for references
N = 128


@dataclass(frozen=True)
class Reading:
    """Stands in for devices.base.SpectrumReading (same attribute names)."""

    counts: np.ndarray
    integration_time_ms: float = 10.0
    scans_averaged: int = 1
    device_seq: int | None = None
    device_time_ns: int | None = None


def make_ref(kind, counts, *, it=10.0, avg=1, t=T0, serial="SN1", n_scans=20):
    counts = np.asarray(counts, float)
    return Reference(
        kind=kind,
        counts=counts,
        std=np.full(counts.shape, 2.0),
        n_scans=n_scans,
        integration_time_ms=it,
        scans_to_average=avg,
        acquired_at=t,
        device_serial=serial,
    )


def synthetic_pair(n=N, **kw):
    """Dark ~1000 counts; white a lamp-like bump whose edges barely clear the dark."""
    px = np.arange(n)
    dark = 1000.0 + 5.0 * np.sin(px)
    signal = 30000.0 * np.exp(-(((px - n / 2) / (n / 6)) ** 2))  # ~4 counts at the edges
    return make_ref("dark", dark, **kw), make_ref("white", dark + signal, **kw)


@pytest.fixture
def cal():
    return Calibration(*synthetic_pair())


# --------------------------------------------------------------------------- reflectance
def test_white_reads_one_and_dark_reads_zero(cal):
    r_white = cal.reflectance(cal.white.counts)
    r_dark = cal.reflectance(cal.dark.counts)
    m = cal.mask
    assert 0 < m.sum() < N  # the edges are masked, the middle is not
    np.testing.assert_allclose(r_white[m], 1.0, atol=1e-12)
    np.testing.assert_allclose(r_dark[m], 0.0, atol=1e-12)
    assert np.isnan(r_white[~m]).all() and np.isnan(r_dark[~m]).all()


def test_known_reflectance_is_recovered_for_one_spectrum_and_a_batch(cal):
    wl = np.linspace(400, 1000, N)
    R = 0.1 + 0.7 / (1 + np.exp(-(wl - 700) / 30))  # red-edge-like curve
    D, W = cal.dark.counts, cal.white.counts
    sample = D + R * (W - D)
    got = cal.reflectance(sample)
    np.testing.assert_allclose(got[cal.mask], R[cal.mask], rtol=1e-10)
    batch = np.stack([D + k * R * (W - D) for k in (0.5, 1.0, 1.5)])
    got2 = cal.reflectance(batch)
    assert got2.shape == (3, N)
    np.testing.assert_allclose(
        got2[:, cal.mask], np.outer([0.5, 1.0, 1.5], R)[:, cal.mask], rtol=1e-10
    )


def test_pixels_with_tiny_white_signal_are_nan_not_huge_numbers(cal):
    rng = np.random.default_rng(0)
    noisy = cal.dark.counts + rng.normal(0, 20, N)  # dark-ish sample with detector noise
    naive = (noisy - cal.dark.counts) / (cal.white.counts - cal.dark.counts)
    assert np.abs(naive).max() > 3  # what the edges would show without the mask
    got = cal.reflectance(noisy)
    edge = cal.signal < 50
    assert edge.any() and np.isnan(got[edge]).all()
    assert np.abs(got[cal.mask]).max() < 0.5
    # mask rule: W - D >= max(min_signal_counts, min_signal_fraction * max(W - D))
    np.testing.assert_array_equal(cal.mask, cal.signal >= max(50.0, 0.02 * cal.signal.max()))


def test_stricter_mask_settings_mask_more_pixels():
    dark, white = synthetic_pair()
    loose = Calibration(dark, white, min_signal_counts=1.0, min_signal_fraction=0.0)
    strict = Calibration(dark, white, min_signal_counts=50.0, min_signal_fraction=0.2)
    assert loose.n_usable > strict.n_usable
    assert not (strict.mask & ~loose.mask).any()


def test_reflectance_takes_a_reading_and_checks_its_integration_time(cal):
    r = cal.reflectance(Reading(counts=np.array(cal.white.counts)))
    np.testing.assert_allclose(r[cal.mask], 1.0)
    with pytest.raises(SpectrumError, match=r"10 ms integration, this spectrum at 30 ms"):
        cal.reflectance(Reading(counts=np.array(cal.white.counts), integration_time_ms=30.0))


def test_dark_correct_subtracts_and_checks(cal):
    d = cal.dark
    np.testing.assert_allclose(dark_correct(d.counts + 7.0, d), 7.0)
    assert dark_correct(np.tile(d.counts, (4, 1)), d).shape == (4, N)
    with pytest.raises(SpectrumError, match="64 pixels but the dark reference has 128"):
        dark_correct(np.ones(64), d)
    with pytest.raises(SpectrumError, match="swapped"):
        dark_correct(d.counts, cal.white)
    with pytest.raises(
        SpectrumError,
        match="Dark reference was taken at 10 ms integration, this spectrum "
        "at 30 ms: record the references again",
    ):
        dark_correct(d.counts, d, integration_time_ms=30)


def test_saturation_is_flagged_above_65500_and_warned_for_the_white():
    assert SATURATION_COUNTS == 65500.0
    np.testing.assert_array_equal(
        saturated_mask([0, 65500, 65501, 65535, np.nan]), [False, False, True, True, False]
    )
    assert saturated_mask(np.zeros((2, 3))).shape == (2, 3)
    dark, white = synthetic_pair()
    hot = np.array(white.counts)
    hot[60:64] = 65535.0
    white = make_ref("white", hot)
    assert white.saturated.sum() == 4
    c = Calibration(dark, white)
    assert any("saturated in 4 of 128 pixels" in w for w in c.warnings)
    assert Calibration(*synthetic_pair()).warnings == []


def test_mostly_masked_white_is_warned():
    px = np.arange(N)
    dark = np.full(N, 1000.0)
    white = dark + np.where(np.abs(px - 64) < 10, 5000.0, 1.0)
    c = Calibration(make_ref("dark", dark), make_ref("white", white))
    assert c.n_usable == 19
    assert any("Only 19 of 128 pixels" in w for w in c.warnings)


# --------------------------------------------------------------------------- real data
def _read_pixel_table(path: Path) -> tuple[list[str], np.ndarray, dict[str, list[str]]]:
    """Pixel columns of a SLURP csv: (column names, counts (rows, pixels), other columns)."""
    with open(path, newline="") as fh:
        reader = csv.reader(fh)
        header = next(reader)
        rows = list(reader)
    pix = [i for i, h in enumerate(header) if h.startswith("Pixel ")]
    table = np.array([[float(row[i]) for i in pix] for row in rows])
    others = {h: [row[i] for row in rows] for i, h in enumerate(header) if i not in pix}
    return [header[i] for i in pix], table, others


@lru_cache(maxsize=1)
def _slurp():
    if not (SLURP / "calibration" / "hamamatsu_white_ref.csv").is_file():
        pytest.skip(f"SLURP data not found at {SLURP} (shared data folder absent)")
    data_files = sorted((SLURP / "data" / "container_content").glob("*.csv"))
    names, first, others = _read_pixel_table(data_files[0])
    it = {float(x) for x in others["Integration_Time"]}
    assert len(it) == 1
    it_ms = it.pop()
    refs = {}
    for kind, fname in (("dark", "hamamatsu_black_ref.csv"), ("white", "hamamatsu_white_ref.csv")):
        ref_names, table, _ = _read_pixel_table(SLURP / "calibration" / fname)
        col = {n: i for i, n in enumerate(ref_names)}
        aligned = table[:, [col[n] for n in names]]  # refs start at Pixel 1, data at Pixel 2
        refs[kind] = Reference.from_scans(
            kind, aligned, integration_time_ms=it_ms, acquired_at=T0, device_serial="C12880MA"
        )
    spectra = [first] + [_read_pixel_table(p)[1] for p in data_files[1:]]
    return refs["dark"], refs["white"], np.vstack(spectra), it_ms


def test_slurp_calibrated_reflectance_is_sane_where_naive_blows_up():
    dark, white, spectra, it_ms = _slurp()
    assert dark.n_pixels == white.n_pixels == spectra.shape[1] == 287
    assert spectra.shape[0] == 8280
    cal = Calibration(dark, white)
    naive = (spectra - dark.counts) / (white.counts - dark.counts)
    assert naive.min() < -10 and naive.max() > 5  # data README: about -23 and +6
    r = cal.reflectance(spectra, integration_time_ms=it_ms)
    used = r[:, cal.mask]
    assert np.isfinite(used).all()
    # -2, not -0.5: at about 465-500 nm this dark reference is brighter than most samples, so
    # the first unmasked pixels read about -1.6 (see the "darker" warning test below).
    assert used.min() > -2.0 and used.max() < 3.0
    assert np.isnan(r[:, ~cal.mask]).all()


def test_slurp_mask_covers_the_dim_blue_end_and_warns_about_the_dark():
    dark, white, _, _ = _slurp()
    cal = Calibration(dark, white)
    # The first 69 pixels (Pixel 2..70, about 342-462 nm) have less than 50 counts of white signal.
    assert cal.n_usable == 287 - 69
    assert not cal.mask[:69].any() and cal.mask[69:].all()
    # In that region this SLURP dark reference is brighter than its white one.
    assert any("darker than the dark reference" in w for w in cal.warnings)
    assert not any("saturated" in w for w in cal.warnings)


# --------------------------------------------------------------------------- bad input
def test_as_spectrum_is_copy_free_for_float64_and_converts_integers():
    a = np.arange(5, dtype=np.float64)
    assert as_spectrum(a) is a
    b = as_spectrum(np.arange(5, dtype=np.uint16))
    assert b.dtype == np.float64 and b.tolist() == [0, 1, 2, 3, 4]
    assert as_spectrum(np.ones((2, 5)), allow_2d=True, n_pixels=5).shape == (2, 5)


@pytest.mark.parametrize(
    "junk, kw, words",
    [
        (np.ones(1024), {"n_pixels": 2048}, "Spectrum has 1024 pixels but 2048 were expected"),
        ([1.0, np.nan, 3.0], {}, "not-a-number"),
        ([1.0, np.inf, 3.0], {}, "infinite"),
        (np.ones((3, 4)), {}, "not a table"),
        (np.ones((2, 3, 4)), {"allow_2d": True}, "3 dimensions"),
        (np.ones((0, 4)), {"allow_2d": True}, "empty"),
        ([], {}, "empty"),
        (5.0, {}, "single number"),
        (["a", "b"], {}, "not a list of numbers"),
        ([[1, 2], [3]], {"allow_2d": True}, "different lengths"),
        (np.array([True, False]), {}, "true/false"),
    ],
)
def test_as_spectrum_rejects_junk_with_a_clear_message(junk, kw, words):
    with pytest.raises(SpectrumError, match=words):
        as_spectrum(junk, **kw)


def test_spectrum_error_is_a_value_error():
    assert issubclass(SpectrumError, ValueError)


def test_reflectance_rejects_wrong_length_and_nan(cal):
    with pytest.raises(SpectrumError, match="Spectrum has 1024 pixels but the references have 128"):
        cal.reflectance(np.ones(1024))
    bad = np.array(cal.white.counts)
    bad[3] = np.nan
    with pytest.raises(SpectrumError, match="not-a-number.*pixel 3"):
        cal.reflectance(bad)
    bad[3] = np.inf
    with pytest.raises(SpectrumError, match="infinite"):
        cal.reflectance(np.stack([cal.white.counts, bad]))
    with pytest.raises(SpectrumError, match="3 dimensions"):
        cal.reflectance(np.ones((2, 2, N)))


def test_sample_at_another_integration_time_is_refused(cal):
    with pytest.raises(
        SpectrumError,
        match=r"taken at 10 ms integration, this spectrum at "
        r"30 ms: record the references again",
    ):
        cal.reflectance(cal.white.counts, integration_time_ms=30)
    cal.reflectance(cal.white.counts, integration_time_ms=10.0000000001)  # float noise is fine


def test_white_not_brighter_than_dark_anywhere_is_refused():
    dark = np.full(N, 1000.0)
    with pytest.raises(
        SpectrumError,
        match="White reference is not brighter than the dark reference in any pixel.*white tile",
    ):
        Calibration(make_ref("dark", dark), make_ref("white", dark - 3.0))
    with pytest.raises(SpectrumError, match="not brighter"):
        Calibration(make_ref("dark", dark), make_ref("white", dark))
    # brighter, but nowhere by enough to compute anything
    with pytest.raises(SpectrumError, match="at most 20 counts brighter.*lamp"):
        Calibration(make_ref("dark", dark), make_ref("white", dark + 20.0))


def test_references_with_different_settings_are_refused():
    d, w = synthetic_pair()
    with pytest.raises(
        SpectrumError,
        match="Dark reference was taken at 10 ms integration, the white reference at 30 ms",
    ):
        Calibration(d, make_ref("white", w.counts, it=30.0))
    with pytest.raises(SpectrumError, match="averaging 1 scans, the white reference averaging 4"):
        Calibration(d, make_ref("white", w.counts, avg=4))
    with pytest.raises(
        SpectrumError, match="Dark reference has 128 pixels but the white reference has 64"
    ):
        Calibration(d, make_ref("white", w.counts[:64]))


def test_wrong_kinds_are_refused():
    d, w = synthetic_pair()
    with pytest.raises(SpectrumError, match="swapped"):
        Calibration(w, d)
    with pytest.raises(SpectrumError, match="swapped"):
        Calibration(d, d)
    with pytest.raises(SpectrumError, match="recorded dark reference"):
        Calibration(np.ones(N), w)
    with pytest.raises(SpectrumError, match="'dark' or 'white', not 'grey'"):
        make_ref("grey", np.ones(N))
    with pytest.raises(SpectrumError, match="'dark' or 'white'"):
        ReferenceAccumulator("black")


def test_reference_validates_and_is_immutable():
    with pytest.raises(SpectrumError, match="Dark reference counts contains 1 not-a-number"):
        make_ref("dark", [1.0, np.nan, 2.0])
    with pytest.raises(SpectrumError, match="integration time"):
        make_ref("dark", np.ones(4), it=0)
    with pytest.raises(SpectrumError, match="noise.*4 pixels but 3"):
        Reference("dark", np.ones(3), np.ones(4), 1, 10.0, 1, T0)
    source = np.ones(4)
    ref = make_ref("dark", source)
    source[0] = 99.0  # the caller reusing its buffer must not change the reference
    assert ref.counts[0] == 1.0
    with pytest.raises(ValueError):
        ref.counts[0] = 5.0
    with pytest.raises(FrozenInstanceError):
        ref.kind = "white"
    assert ref.n_pixels == 4
    assert ref.age_s(now=T0 + 90) == pytest.approx(90)


def test_reference_dict_round_trip_and_validation():
    d, _ = synthetic_pair()
    dd = d.to_dict()
    json.dumps(dd, allow_nan=False)  # JSON-serialisable
    assert all(type(x) is float for x in dd["counts"])
    assert Reference.from_dict(dd) == d
    broken = dict(dd)
    del broken["std"]
    with pytest.raises(SpectrumError, match="missing std"):
        Reference.from_dict(broken)
    with pytest.raises(SpectrumError, match="not a list"):
        Reference.from_dict({**dd, "counts": "lots"})
    with pytest.raises(SpectrumError, match="not a list of numbers"):
        Reference.from_dict({**dd, "counts": ["x"] * N})
    with pytest.raises(SpectrumError, match="scans to average must be at least 1"):
        Reference.from_dict({**dd, "scans_to_average": 0})


def test_accumulator_refuses_changes_midway_and_nan():
    acc = ReferenceAccumulator("dark", 3)
    acc.add(Reading(np.ones(8)))
    with pytest.raises(
        SpectrumError,
        match="Integration time changed from 10 ms to 30 ms while recording the dark reference",
    ):
        acc.add(Reading(np.ones(8), integration_time_ms=30.0))
    with pytest.raises(SpectrumError, match="Scans to average changed from 1 to 5"):
        acc.add(Reading(np.ones(8), scans_averaged=5))
    with pytest.raises(SpectrumError, match="9 pixels but the earlier ones have 8"):
        acc.add(Reading(np.ones(9)))
    with pytest.raises(SpectrumError, match="not-a-number"):
        acc.add(Reading(np.full(8, np.nan)))
    with pytest.raises(SpectrumError, match="not a spectrometer reading"):
        acc.add(np.ones(8))
    assert acc.n_collected == 1  # rejected readings were not kept
    with pytest.raises(SpectrumError, match="not complete: 1 of 3"):
        acc.result()
    assert acc.add(Reading(np.ones(8))) is False
    assert acc.add(Reading(np.ones(8))) is True
    assert acc.add(Reading(np.full(8, 100.0))) is True  # extra readings ignored
    ref = acc.result(acquired_at=T0)
    np.testing.assert_array_equal(ref.counts, 1.0)
    assert (ref.kind, ref.n_scans, ref.integration_time_ms, ref.acquired_at) == (
        "dark",
        3,
        10.0,
        T0,
    )
    acc.reset()
    assert acc.n_collected == 0 and not acc.done


def test_savgol_settings_are_validated():
    x = np.ones(50)
    with pytest.raises(SpectrumError, match="odd number of pixels.*got 10"):
        savgol_smooth(x, window=10)
    with pytest.raises(
        SpectrumError,
        match=r"order \(5\) must be smaller than the window "
        r"\(5 pixels\)",
    ):
        savgol_smooth(x, window=5, polyorder=5)
    with pytest.raises(SpectrumError, match="whole numbers"):
        savgol_smooth(x, window=11.0)
    with pytest.raises(SpectrumError, match="infinite"):
        savgol_smooth(np.r_[x, np.inf])
    with pytest.raises(SpectrumError, match="shape"):
        savgol_smooth(np.ones((2, 2, 20)))


# --------------------------------------------------------------------------- files
def test_save_load_round_trip_is_identical(tmp_path, cal):
    p = tmp_path / "calibration.json"
    cal.save(p)
    back = Calibration.load(p)
    assert back.dark == cal.dark and back.white == cal.white
    assert back.to_dict() == cal.to_dict()
    np.testing.assert_array_equal(back.mask, cal.mask)
    s = cal.dark.counts + 0.37 * cal.signal
    np.testing.assert_array_equal(back.reflectance(s), cal.reflectance(s))
    first = p.read_bytes()
    back.save(p)
    assert p.read_bytes() == first
    assert sorted(x.name for x in tmp_path.iterdir()) == ["calibration.json"]  # no temp files


def test_interrupted_save_leaves_the_previous_file_intact(tmp_path, monkeypatch):
    p = tmp_path / "calibration.json"
    old = Calibration(*synthetic_pair())
    old.save(p)
    before = p.read_bytes()
    newer = Calibration(*synthetic_pair(t=T0 + 3600))

    def crash(*_a, **_k):
        raise OSError("simulated power cut")

    monkeypatch.setattr(os, "replace", crash)
    with pytest.raises(OSError, match="simulated power cut"):
        newer.save(p)
    monkeypatch.undo()
    assert p.read_bytes() == before
    assert Calibration.load(p).dark.acquired_at == T0
    assert sorted(x.name for x in tmp_path.iterdir()) == ["calibration.json"]


def _valid_text(cal) -> str:
    return json.dumps(cal.to_dict(), indent=1)


@pytest.mark.parametrize(
    "content, words",
    [
        (None, "does not exist"),
        (b"", "is empty"),
        (b"\x89PNG\r\n\x1a\n\x00\x00garbage", "damaged or not a calibration file"),
        (b"{ this is not json }", "damaged or not a calibration file"),
        ("TRUNCATE", "incomplete"),
        (b'{"hello": 1}', "not a SpectroGUI calibration"),
        ("NEWER", "newer SpectroGUI"),
        ("NO_WHITE", "no white reference"),
        ("BAD_COUNTS", "White reference counts contains 1 not-a-number"),
        ("SWAPPED", "swapped"),
    ],
)
def test_bad_calibration_files_are_refused_naming_the_file(tmp_path, cal, content, words):
    p = tmp_path / "cal.json"
    d = cal.to_dict()
    if content == "TRUNCATE":
        text = _valid_text(cal)
        content = text[: len(text) // 2].encode()
    elif content == "NEWER":
        content = json.dumps({**d, "version": 99}).encode()
    elif content == "NO_WHITE":
        del d["white"]
        content = json.dumps(d).encode()
    elif content == "BAD_COUNTS":
        d["white"]["counts"][5] = float("nan")
        content = json.dumps(d).encode()  # Python writes NaN; make sure we refuse it
    elif content == "SWAPPED":
        d["dark"], d["white"] = d["white"], d["dark"]
        content = json.dumps(d).encode()
    if content is not None:
        p.write_bytes(content)
        stat = p.stat()
    with pytest.raises(SpectrumError, match=words) as err:
        Calibration.load(p)
    assert "cal.json" in str(err.value)
    if content is not None:  # load never touches the file
        assert p.read_bytes() == content
        assert p.stat().st_mtime_ns == stat.st_mtime_ns
        assert sorted(x.name for x in tmp_path.iterdir()) == ["cal.json"]


def test_loading_a_folder_is_refused(tmp_path):
    with pytest.raises(SpectrumError, match="is a folder"):
        Calibration.load(tmp_path)


# --------------------------------------------------------------------------- staleness
def test_fresh_references_give_no_reasons(cal):
    assert cal.staleness(now=T0 + 60, integration_time_ms=10.0, scans_to_average=1) == []


def test_staleness_reasons_for_age_integration_and_averaging(cal):
    assert cal.staleness(now=T0 + 42 * 60) == ["references are 42 min old (limit 30 min)"]
    assert cal.staleness(now=T0 + 10, integration_time_ms=30) == [
        "integration time is now 30 ms but the references were taken at 10 ms"
    ]
    assert cal.staleness(now=T0 + 10, scans_to_average=4) == [
        "scans to average is now 4 but the references were taken averaging 1"
    ]
    all_three = cal.staleness(now=T0 + 5 * 3600, integration_time_ms=20, scans_to_average=2)
    assert len(all_three) == 3 and all_three[0] == "references are 5.0 h old (limit 30 min)"
    assert cal.staleness(now=T0 + 42 * 60, max_age_s=3600) == []
    assert "future" in cal.staleness(now=T0 - 3600)[0]


def test_staleness_counts_from_the_older_reference():
    d, w = synthetic_pair()
    w_late = make_ref("white", w.counts, t=T0 + 40 * 60)
    c = Calibration(d, w_late)
    assert c.staleness(now=T0 + 41 * 60) == ["references are 41 min old (limit 30 min)"]


# --------------------------------------------------------------------------- smoothing
def test_savgol_reduces_noise_and_keeps_nan_in_place():
    rng = np.random.default_rng(1)
    x = np.linspace(0, 1, 300)
    clean = np.sin(2 * np.pi * x)
    noisy = clean + rng.normal(0, 0.1, x.size)
    noisy[:20] = np.nan  # masked edge
    noisy[150:153] = np.nan
    out = savgol_smooth(noisy)
    np.testing.assert_array_equal(np.isnan(out), np.isnan(noisy))
    ok = ~np.isnan(noisy)
    assert np.std(out[ok] - clean[ok]) < 0.6 * np.std(noisy[ok] - clean[ok])
    assert np.isnan(noisy[:20]).all()  # input untouched


def test_savgol_leaves_short_runs_and_handles_batches():
    rng = np.random.default_rng(2)
    a = rng.normal(size=(3, 60))
    a[:, 30] = np.nan
    a[1, 5] = np.nan  # rows with different masks
    a[:, 50:55] = np.nan  # leaves a 5-pixel run 55..59, shorter than the window
    out = savgol_smooth(a, window=11, polyorder=3)
    for i in range(3):
        np.testing.assert_array_equal(out[i], savgol_smooth(a[i], 11, 3))
    np.testing.assert_array_equal(out[:, 55:], a[:, 55:])
    a[1, 5] = 0.0  # now every row has the same mask: the block path
    out2 = savgol_smooth(a, 11, 3)
    for i in range(3):
        np.testing.assert_allclose(out2[i], savgol_smooth(a[i], 11, 3), rtol=1e-12, equal_nan=True)


# --------------------------------------------------------------------------- properties
PROPS = settings(
    deadline=None, suppress_health_check=[HealthCheck.too_slow]
)  # examples: conftest FUZZ_EXAMPLES


@PROPS
@given(data=st.data(), n=st.integers(1, 64))
def test_property_reflectance_recovers_R(data, n):
    floats = lambda lo, hi: hnp.arrays(np.float64, n, elements=st.floats(lo, hi))  # noqa: E731
    D = data.draw(floats(0.0, 2000.0))
    signal = data.draw(floats(1e-3, 60000.0))
    signal[data.draw(st.integers(0, n - 1))] = data.draw(st.floats(100.0, 60000.0))
    R = data.draw(floats(0.0, 1.0))
    W = D + signal
    cal = Calibration(make_ref("dark", D), make_ref("white", W))
    got = cal.reflectance(D + R * (W - D))
    m = cal.mask
    assert m.any()
    np.testing.assert_allclose(got[m], R[m], atol=1e-9)
    assert np.isnan(got[~m]).all()
    s = W - D
    np.testing.assert_array_equal(m, s >= max(50.0, 0.02 * s.max()))


@PROPS
@given(
    x=hnp.arrays(np.float64, st.integers(1, 120), elements=st.floats(-1e6, 1e6) | st.just(np.nan)),
    win_half=st.integers(1, 7),
    poly=st.integers(0, 6),
)
def test_property_savgol_never_spreads_nan(x, win_half, poly):
    window = 2 * win_half + 1
    poly = min(poly, window - 1)
    out = savgol_smooth(x, window, poly)
    np.testing.assert_array_equal(np.isnan(out), np.isnan(x))


@PROPS
@given(n=st.integers(20, 150), data=st.data())
def test_property_savgol_preserves_low_degree_polynomials(n, data):
    poly = data.draw(st.integers(0, 5))
    window = data.draw(st.sampled_from([w for w in (7, 9, 11, 13, 15) if w > poly]))
    deg = data.draw(st.integers(0, poly))
    coef = data.draw(hnp.arrays(np.float64, deg + 1, elements=st.floats(-10, 10)))
    t = np.linspace(-1, 1, n)
    y = np.polynomial.polynomial.polyval(t, coef)
    holes = data.draw(st.lists(st.integers(0, n - 1), max_size=4))
    y[holes] = np.nan
    out = savgol_smooth(y, window, poly)
    scale = 1 + np.abs(coef).sum()
    np.testing.assert_allclose(out, y, atol=1e-8 * scale, equal_nan=True)


@PROPS
@given(
    scans=hnp.arrays(
        np.float64, st.tuples(st.integers(1, 12), st.integers(1, 40)), elements=st.floats(0, 65535)
    )
)
def test_property_accumulator_mean_and_std_equal_numpy(scans):
    acc = ReferenceAccumulator("white", n_scans=scans.shape[0])
    for row in scans:
        acc.add(Reading(row, integration_time_ms=5.0, scans_averaged=3))
    ref = acc.result(acquired_at=T0)
    np.testing.assert_allclose(ref.counts, scans.mean(axis=0), rtol=1e-12, atol=1e-9)
    expected_std = scans.std(axis=0, ddof=1) if scans.shape[0] > 1 else np.zeros(scans.shape[1])
    np.testing.assert_allclose(ref.std, expected_std, rtol=1e-9, atol=1e-6)
    assert (ref.n_scans, ref.scans_to_average, ref.integration_time_ms) == (scans.shape[0], 3, 5.0)


# --------------------------------------------------------------------------- threads
def test_accumulator_fed_from_one_thread_and_watched_from_another():
    n = 300
    acc = ReferenceAccumulator("white", n_scans=n, device_serial="SN9")
    rng = np.random.default_rng(3)
    scans = rng.uniform(1000, 2000, size=(n + 50, 256))
    seen: list[float] = []
    errors: list[BaseException] = []
    stop = threading.Event()

    def feed():
        try:
            for row in scans:  # more than needed: the extra ones must be ignored
                acc.add(Reading(row))
                time.sleep(0)
        except BaseException as exc:  # pragma: no cover - reported below
            errors.append(exc)
        finally:
            stop.set()

    def watch():
        while not stop.is_set():
            seen.append(acc.progress)
            assert acc.n_collected <= n
        seen.append(acc.progress)

    threads = [threading.Thread(target=feed), threading.Thread(target=watch)]
    for th in threads:
        th.start()
    for th in threads:
        th.join(timeout=10)
    assert not errors
    assert all(0.0 <= p <= 1.0 for p in seen)
    assert seen == sorted(seen)  # progress never goes backwards
    assert seen[-1] == 1.0 and acc.done and acc.n_collected == n
    ref = acc.result()
    np.testing.assert_allclose(ref.counts, scans[:n].mean(axis=0), rtol=1e-12)
    assert ref.device_serial == "SN9"
    assert abs(ref.age_s()) < 60
