"""What the live plot shows for a reading, and why it falls back to raw counts."""

from __future__ import annotations

import numpy as np

from spectrogui.core.spectra.calibration import Calibration, Reference
from spectrogui.core.spectra.display import DisplayMode, display_curve

PX = 64


def cal(integration=10.0):
    def ref(kind, level):
        counts = np.full(PX, level, dtype=float)
        counts[:4] = 1000.0  # dead edge pixels: white == dark
        return Reference(kind, counts, np.ones(PX), 10, integration, 1, 1.7e9)

    return Calibration(ref("dark", 1000.0), ref("white", 41000.0))


def test_reflectance_with_masked_edges_and_saturation_marks():
    counts = np.full(PX, 21000.0)
    counts[10] = 65535.0
    c = display_curve(counts, 10.0, DisplayMode.REFLECTANCE, cal())
    assert c.mode is DisplayMode.REFLECTANCE and c.note == ""
    assert np.isnan(c.y[:4]).all()
    assert np.allclose(c.y[11:], 0.5)
    assert c.saturated[10] and c.saturated.sum() == 1


def test_falls_back_to_raw_with_a_reason():
    counts = np.full(PX, 21000.0)
    c = display_curve(counts, 10.0, DisplayMode.REFLECTANCE, None)
    assert c.mode is DisplayMode.RAW and "Not calibrated" in c.note
    assert np.array_equal(c.y, counts)
    c = display_curve(counts, 20.0, DisplayMode.DARK_CORRECTED, cal(10.0))
    assert c.mode is DisplayMode.RAW and "record the references again" in c.note


def test_dark_corrected_and_smoothing():
    rng = np.random.default_rng(0)
    counts = 1000.0 + 500.0 + rng.normal(0, 50, PX)
    c = display_curve(counts, 10.0, DisplayMode.DARK_CORRECTED, cal())
    assert np.allclose(c.y, counts - 1000.0)
    s = display_curve(counts, 10.0, DisplayMode.DARK_CORRECTED, cal(), smooth_window=21)
    assert np.std(s.y) < np.std(c.y) / 1.5
