"""What the live spectrum plot shows for one reading: raw, dark-corrected or reflectance.

Qt-free so the choice of curve, its fallbacks and its messages are tested without a display.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

from spectrogui.core.spectra.calibration import Calibration, dark_correct
from spectrogui.core.spectra.spectrum import SpectrumError, saturated_mask, savgol_smooth

__all__ = ["DisplayMode", "DisplayCurve", "display_curve"]


class DisplayMode(str, enum.Enum):
    """The three views of a spectrum."""

    RAW = "raw"
    DARK_CORRECTED = "dark_corrected"
    REFLECTANCE = "reflectance"

    @property
    def label(self) -> str:
        """Name in the mode selector."""
        return {
            "raw": "Raw counts",
            "dark_corrected": "Dark-corrected",
            "reflectance": "Reflectance",
        }[self.value]

    @property
    def y_label(self) -> str:
        """Axis label of the y axis."""
        return {"raw": "Counts", "dark_corrected": "Counts - dark", "reflectance": "Reflectance"}[
            self.value
        ]


@dataclass(frozen=True)
class DisplayCurve:
    """A curve ready to plot.

    ``y``: (n_pixels,) float, NaN where masked. ``saturated``: (n_pixels,) bool, pixels of the
    raw reading at or above the saturation level. ``mode`` is the mode actually shown, which
    falls back to raw when the requested one lacks references; ``note`` says why.
    """

    y: np.ndarray
    saturated: np.ndarray
    mode: DisplayMode
    note: str = ""


def display_curve(
    counts: np.ndarray,
    integration_time_ms: float,
    mode: DisplayMode,
    calibration: Calibration | None,
    *,
    smooth_window: int = 0,
) -> DisplayCurve:
    """Turn one raw reading into the curve for ``mode``.

    ``counts``: (n_pixels,) raw counts. ``smooth_window`` > 0 applies Savitzky-Golay
    smoothing (polynomial order 5, the paper's) of that odd window length.
    """
    mode = DisplayMode(mode)
    saturated = saturated_mask(counts)
    note = ""
    y = counts
    shown = DisplayMode.RAW
    if mode is not DisplayMode.RAW:
        if calibration is None:
            note = "Not calibrated: showing raw counts. Record dark and white references."
        else:
            try:
                if mode is DisplayMode.DARK_CORRECTED:
                    y = dark_correct(
                        counts, calibration.dark, integration_time_ms=integration_time_ms
                    )
                else:
                    y = calibration.reflectance(counts, integration_time_ms=integration_time_ms)
                shown = mode
            except SpectrumError as err:
                note = f"{err} Showing raw counts."
    if smooth_window and smooth_window > 5:
        window = smooth_window if smooth_window % 2 else smooth_window + 1
        y = savgol_smooth(y, window=window, polyorder=5)
    return DisplayCurve(np.asarray(y, dtype=float), saturated, shown, note)
