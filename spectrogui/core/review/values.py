"""What the review plots show for stored spectra: raw counts or reflectance.

Reflectance needs the session's calibration (``Session.calibration()``); spectra taken at
another integration time than the references, or with another pixel count, cannot use it
and are left out (NaN) with a note saying how many.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from spectrogui.core.spectra.calibration import Calibration
from spectrogui.core.spectra.spectrum import SpectrumError

__all__ = [
    "RAW",
    "REFLECTANCE",
    "DisplayValues",
    "session_calibration",
    "display_values",
    "value_label",
]

RAW = "raw"
REFLECTANCE = "reflectance"


def value_label(kind: str) -> str:
    """Axis label for values of ``kind``."""
    return "Reflectance" if kind == REFLECTANCE else "Counts"


def session_calibration(data: dict[str, Any] | None) -> tuple[Calibration | None, str]:
    """A :class:`Calibration` from ``Session.calibration()``'s dict, or None and why not."""
    if data is None:
        return None, "no calibration in this session: raw counts"
    try:
        return Calibration.from_dict(data), ""
    except (SpectrumError, KeyError, TypeError, ValueError) as err:
        return None, f"the session's calibration cannot be used ({err}): raw counts"


@dataclass(frozen=True)
class DisplayValues:
    """``values`` ``(n, n_pixels)`` of ``kind`` (``"raw"`` or ``"reflectance"``); ``note``
    explains a fallback or spectra left out (empty when all is as asked)."""

    values: np.ndarray
    kind: str
    note: str = ""


def display_values(
    counts: np.ndarray,
    integration_ms: np.ndarray,
    kind: str,
    calibration: Calibration | None,
    calibration_note: str = "",
) -> DisplayValues:
    """Turn raw ``counts`` ``(n, n_pixels)`` into what to plot.

    ``kind`` ``"reflectance"`` with a calibration gives reflectance (NaN on masked pixels and
    for spectra whose integration time differs from the references'); without one, raw
    counts and ``calibration_note``.
    """
    counts = np.asarray(counts, dtype=float)
    if kind != REFLECTANCE:
        return DisplayValues(counts, RAW)
    if calibration is None:
        return DisplayValues(counts, RAW, calibration_note or "no calibration: raw counts")
    if counts.ndim != 2 or (counts.size and counts.shape[1] != calibration.n_pixels):
        npx = counts.shape[-1] if counts.ndim else 0
        return DisplayValues(
            counts,
            RAW,
            f"spectra have {npx} pixels, the calibration {calibration.n_pixels}: raw counts",
        )
    out = np.full(counts.shape, np.nan)
    it = np.asarray(integration_ms, dtype=float).reshape(-1)
    ok = np.isclose(it, calibration.integration_time_ms, rtol=1e-6, atol=1e-9)
    if ok.any():
        out[ok] = calibration.reflectance(counts[ok])
    note = ""
    n_bad = int((~ok).sum())
    if n_bad:
        note = (
            f"{n_bad} of {ok.size} spectra were taken at another integration time than "
            f"the references ({calibration.integration_time_ms:g} ms) and are not shown "
            "in reflectance"
        )
    return DisplayValues(out, REFLECTANCE, note)
