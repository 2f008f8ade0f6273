"""Raw spectra: validation, saturation and smoothing (references: ``core.calibration``).

Everything here works on plain NumPy arrays of detector counts, one value per pixel:

* a *spectrum* is float64 of shape ``(n_pixels,)``; a batch of spectra is ``(n, n_pixels)``;
* counts are raw detector counts (16-bit ADC, 0..65535), averaged over the device's
  ``scans_to_average`` scans, integration time per scan in milliseconds;
* reflectance is dimensionless: 0 = as dark as the dark reference, 1 = as bright as the
  white reference.

Reflectance is ``R = (S - D) / (W - D)`` per pixel (S sample, D dark, W white). Where the white
reference barely rises above the dark one (detector edges) that ratio is noise divided by
noise, so :class:`Calibration` masks those pixels and returns NaN there instead of a huge
number. Masked pixels stay NaN through :func:`savgol_smooth`.

Bad input raises :class:`SpectrumError` (a ``ValueError``) whose message tells a lab
technician what is wrong and, where it helps, what to do.

This module is Qt-free and thread-agnostic, except :class:`ReferenceAccumulator`, which is
fed from an acquisition thread and read from the GUI thread.
"""

from __future__ import annotations

import operator
from typing import Any

import numpy as np

__all__ = [
    "SATURATION_COUNTS",
    "SpectrumError",
    "as_spectrum",
    "saturated_mask",
    "savgol_smooth",
]

#: Counts above which a pixel is treated as saturated (the vendor code flags > 65500 of the
#: 16-bit full scale 65535).
SATURATION_COUNTS = 65500.0


class SpectrumError(ValueError):
    """A spectrum, reference or calibration is unusable; ``str(err)`` says why in plain words."""


# --------------------------------------------------------------------------- helpers
def _fmt_num(x: float) -> str:
    """``10.0 -> "10"``, ``2.5 -> "2.5"``: numbers as a person writes them."""
    return f"{float(x):g}"


def _cap(text: str) -> str:
    return text[:1].upper() + text[1:]


def _check_finite(arr: np.ndarray, name: str) -> None:
    if arr.size and not np.isfinite(arr).all():
        bad = ~np.isfinite(arr)
        n_nan = int(np.isnan(arr).sum())
        n_inf = int(bad.sum()) - n_nan
        parts = []
        if n_nan:
            parts.append(f"{n_nan} not-a-number (NaN)")
        if n_inf:
            parts.append(f"{n_inf} infinite")
        first = np.argwhere(bad)[0]
        where = (
            f"pixel {int(first[-1])}"
            if arr.ndim == 1
            else (f"spectrum {int(first[0])}, pixel {int(first[-1])}")
        )
        raise SpectrumError(
            f"{_cap(name)} contains {' and '.join(parts)} values (first at {where}, "
            f"counting from 0): the reading is corrupt, record it again."
        )


def _to_float_array(values: Any, name: str) -> np.ndarray:
    """``np.asarray(values, float64)`` with a technician-readable error for junk."""
    if isinstance(values, np.ndarray) and values.dtype == np.bool_:
        raise SpectrumError(f"{_cap(name)} holds true/false values, not detector counts.")
    if isinstance(values, np.ndarray) and np.iscomplexobj(values):
        raise SpectrumError(f"{_cap(name)} holds complex numbers, not detector counts.")
    try:
        arr = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        why = (
            "its rows have different lengths"
            if "inhomogeneous" in str(exc) or "sequence" in str(exc)
            else str(exc)
        )
        raise SpectrumError(
            f"{_cap(name)} is not a list of numbers (one per pixel): {why}."
        ) from None
    return arr


# --------------------------------------------------------------------------- spectra
def as_spectrum(
    counts: Any, *, n_pixels: int | None = None, name: str = "spectrum", allow_2d: bool = False
) -> np.ndarray:
    """Validate and convert one spectrum (or a batch) to float64.

    Parameters
    ----------
    counts : array-like, shape (n_pixels,) or, with ``allow_2d``, (n_spectra, n_pixels)
        Detector counts (or any per-pixel quantity). Lists, integer and float arrays are
        accepted; a float64 array is returned as is, without a copy.
    n_pixels : int, optional
        Required number of pixels (length of the last axis).
    name : str
        What the data is, used in error messages ("dark reference", "spectrum").
    allow_2d : bool
        Also accept a 2-D batch, one spectrum per row.

    Returns
    -------
    ndarray of float64, shape (n_pixels,) or (n_spectra, n_pixels)

    Raises
    ------
    SpectrumError
        Not numbers, wrong number of dimensions, empty, wrong length, NaN or infinite.
    """
    arr = _to_float_array(counts, name)
    if arr.ndim == 0:
        raise SpectrumError(
            f"{_cap(name)} is a single number, not a spectrum with one value per pixel."
        )
    if arr.ndim == 2 and not allow_2d:
        raise SpectrumError(
            f"{_cap(name)} has shape {arr.shape}: expected one spectrum "
            f"(a single row of pixel values), not a table."
        )
    if arr.ndim > 2:
        raise SpectrumError(
            f"{_cap(name)} has {arr.ndim} dimensions (shape {arr.shape}): expected a spectrum "
            f"(pixels) or a table of spectra (rows x pixels)."
        )
    if arr.shape[-1] == 0 or (arr.ndim == 2 and arr.shape[0] == 0):
        raise SpectrumError(f"{_cap(name)} is empty: it contains no pixel values.")
    if n_pixels is not None:
        if arr.shape[-1] != int(n_pixels):
            raise SpectrumError(
                f"{_cap(name)} has {arr.shape[-1]} pixels but {int(n_pixels)} were expected"
            )
    _check_finite(arr, name)
    return arr


def saturated_mask(counts: Any, threshold: float = SATURATION_COUNTS) -> np.ndarray:
    """Which pixels are saturated.

    Parameters
    ----------
    counts : array-like of raw detector counts, any shape
    threshold : float
        Counts above this are saturated (default :data:`SATURATION_COUNTS`, 65500).

    Returns
    -------
    ndarray of bool, same shape as ``counts``; True where ``counts > threshold``. NaN is
    never reported as saturated.
    """
    arr = _to_float_array(counts, "spectrum")
    return arr > float(threshold)


# --------------------------------------------------------------------------- references


# --------------------------------------------------------------------------- smoothing
def _finite_runs(finite: np.ndarray) -> list[tuple[int, int]]:
    """``[(start, stop), ...]`` of the contiguous True runs of a 1-D bool array."""
    padded = np.concatenate(([False], finite, [False])).astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist()))


def savgol_smooth(spectrum: Any, window: int = 11, polyorder: int = 5) -> np.ndarray:
    """Savitzky-Golay smoothing along the pixel axis that respects masked (NaN) pixels.

    Each contiguous run of finite pixels is smoothed on its own (``scipy.signal.
    savgol_filter``, ``mode="interp"`` at the run's ends), so NaN never spreads into its
    neighbours; runs shorter than ``window`` are returned unchanged.

    Parameters
    ----------
    spectrum : array-like (n_pixels,) or (n_spectra, n_pixels)
        Any per-pixel quantity (counts, reflectance); NaN marks masked pixels.
    window : int
        Window length in pixels, odd and greater than ``polyorder``.
    polyorder : int
        Degree of the local polynomial (>= 0). Polynomials up to this degree pass unchanged.

    Returns
    -------
    ndarray of float64, same shape as ``spectrum`` (a new array), NaN exactly where the
    input is NaN.
    """
    try:
        window = operator.index(window)
        polyorder = operator.index(polyorder)
    except TypeError:
        raise SpectrumError(
            f"Smoothing window and polynomial order must be whole numbers, got {window!r} "
            f"and {polyorder!r}."
        ) from None
    if window < 1 or window % 2 == 0:
        raise SpectrumError(
            f"Smoothing window must be an odd number of pixels (e.g. 11), got {window}."
        )
    if polyorder < 0:
        raise SpectrumError(f"Smoothing polynomial order must be 0 or more, got {polyorder}.")
    if polyorder >= window:
        raise SpectrumError(
            f"Smoothing polynomial order ({polyorder}) must be smaller than the window "
            f"({window} pixels)."
        )
    arr = _to_float_array(spectrum, "spectrum to smooth")
    if arr.ndim not in (1, 2) or arr.shape[-1] == 0 or arr.size == 0:
        raise SpectrumError(
            f"Spectrum to smooth has shape {arr.shape}: expected a spectrum (pixels) or a "
            f"table of spectra (rows x pixels)."
        )
    if np.isinf(arr).any():
        raise SpectrumError("Spectrum to smooth contains infinite values: the data is corrupt.")
    # Imported on first use: the headless commands (and each of their restarts) never smooth.
    from scipy.signal import savgol_filter

    out = np.array(arr, dtype=np.float64, copy=True)
    finite = np.isfinite(arr)
    block = out.reshape(-1, out.shape[-1])
    fin2 = finite.reshape(block.shape)
    if (fin2 == fin2[0]).all():
        # Same mask on every row (the usual case): filter whole column blocks at once.
        for a, b in _finite_runs(fin2[0]):
            if b - a >= window:
                block[:, a:b] = savgol_filter(block[:, a:b], window, polyorder, axis=-1)
    else:
        for i in range(block.shape[0]):
            for a, b in _finite_runs(fin2[i]):
                if b - a >= window:
                    block[i, a:b] = savgol_filter(block[i, a:b], window, polyorder)
    return out
