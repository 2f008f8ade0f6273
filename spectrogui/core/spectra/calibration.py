"""Dark and white references, and the calibration that turns raw counts into reflectance.

Reflectance is ``R = (S - D) / (W - D)`` per pixel (S sample, D dark, W white). Where the white
reference barely rises above the dark one (detector edges) that ratio is noise divided by
noise, so :class:`Calibration` masks those pixels and returns NaN there instead of a huge
number.

Shapes and units as in :mod:`spectrogui.core.spectra.spectrum`: spectra are float64 ``(n_pixels,)``
or ``(n, n_pixels)`` raw counts, integration times in milliseconds, times in Unix seconds.
Bad input raises :class:`~spectrogui.core.spectra.spectrum.SpectrumError` with a message for a
technician. :class:`ReferenceAccumulator` is fed from an acquisition thread and read from the
GUI thread; everything else is thread-agnostic.
"""

from __future__ import annotations

import json
import math
import operator
import os
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from spectrogui.atomic_file import atomic_write_text
from spectrogui.core.spectra.spectrum import (  # shared validation and wording helpers
    SpectrumError,
    _cap,
    _fmt_num,
    as_spectrum,
    saturated_mask,
)

__all__ = [
    "Reference",
    "ReferenceAccumulator",
    "dark_correct",
    "white_saturation",
    "Calibration",
    "CALIBRATION_FORMAT",
    "CALIBRATION_VERSION",
]

#: Format tag and version written into calibration files.
CALIBRATION_FORMAT = "spectrogui-calibration"
CALIBRATION_VERSION = 1

_KINDS = ("dark", "white")


def _same_time(a: float, b: float) -> bool:
    """Integration times equal up to float noise from device round trips."""
    return math.isclose(float(a), float(b), rel_tol=1e-6, abs_tol=1e-9)


def _fmt_duration(seconds: float) -> str:
    """Human duration: ``"45 s"``, ``"42 min"``, ``"3.5 h"``, ``"4 days"``."""
    s = abs(float(seconds))
    if s < 90:
        return f"{s:.0f} s"
    if s < 120 * 60:
        return f"{s / 60:.0f} min"
    if s < 48 * 3600:
        return f"{s / 3600:.1f} h"
    return f"{s / 86400:.0f} days"


def _counts_of(obj: Any) -> tuple[Any, float | None]:
    """Accept a SpectrumReading-like object or a plain array; return (counts, int. time)."""
    if not isinstance(obj, (np.ndarray, list, tuple)) and hasattr(obj, "counts"):
        it = getattr(obj, "integration_time_ms", None)
        return obj.counts, (None if it is None else float(it))
    return obj, None


def _check_pixels(arr: np.ndarray, n_pixels: int, name: str, against: str) -> None:
    n = arr.shape[-1]
    if n != n_pixels:
        raise SpectrumError(f"{_cap(name)} has {n} pixels but {against} {n_pixels}")


def _readonly(arr: np.ndarray) -> np.ndarray:
    out = np.array(arr, dtype=np.float64, copy=True)
    out.setflags(write=False)
    return out


def _positive_int(value: Any, what: str) -> int:
    if isinstance(value, bool):
        raise SpectrumError(f"{_cap(what)} must be a whole number, got {value!r}.")
    try:
        n = operator.index(value)
    except TypeError:
        if isinstance(value, float) and value.is_integer():
            n = int(value)
        else:
            raise SpectrumError(f"{_cap(what)} must be a whole number, got {value!r}.") from None
    if n < 1:
        raise SpectrumError(f"{_cap(what)} must be at least 1, got {n}.")
    return int(n)


def _positive_float(value: Any, what: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise SpectrumError(f"{_cap(what)} must be a number, got {value!r}.") from None
    if not math.isfinite(x) or x <= 0:
        raise SpectrumError(f"{_cap(what)} must be a positive number, got {value!r}.")
    return x


@dataclass(frozen=True, eq=False)
class Reference:
    """A dark or white reference: the mean of several raw readings, per pixel.

    Attributes
    ----------
    kind : str
        ``"dark"`` (lamp off or probe covered) or ``"white"`` (white tile under the lamp).
    counts : ndarray of float64, shape (n_pixels,)
        Mean raw counts over the ``n_scans`` readings (read-only).
    std : ndarray of float64, shape (n_pixels,)
        Reading-to-reading standard deviation in counts (ddof=1; zeros for one reading).
    n_scans : int
        How many readings were averaged here.
    integration_time_ms : float
        Integration time per scan, milliseconds.
    scans_to_average : int
        Scans the device itself averaged into each reading.
    acquired_at : float
        When the reference was recorded, wall clock, Unix seconds.
    device_serial : str
        Serial number of the spectrometer, ``""`` if unknown.

    Construction validates everything and raises :class:`SpectrumError` on bad content.
    Two references are equal when all fields are equal (arrays element-wise).
    """

    kind: str
    counts: np.ndarray
    std: np.ndarray
    n_scans: int
    integration_time_ms: float
    scans_to_average: int
    acquired_at: float
    device_serial: str = ""

    def __post_init__(self) -> None:
        if self.kind not in _KINDS:
            raise SpectrumError(f"A reference must be 'dark' or 'white', not {self.kind!r}.")
        name = f"{self.kind} reference"
        counts = as_spectrum(self.counts, name=f"{name} counts")
        std = as_spectrum(self.std, n_pixels=counts.shape[0], name=f"{name} noise (std)")
        if (std < 0).any():
            raise SpectrumError(
                f"{_cap(name)} noise (std) has negative values: the record is corrupt."
            )
        set_ = object.__setattr__
        set_(self, "counts", _readonly(counts))
        set_(self, "std", _readonly(std))
        set_(self, "n_scans", _positive_int(self.n_scans, f"{name} number of scans"))
        set_(
            self,
            "integration_time_ms",
            _positive_float(self.integration_time_ms, f"{name} integration time (ms)"),
        )
        set_(
            self,
            "scans_to_average",
            _positive_int(self.scans_to_average, f"{name} scans to average"),
        )
        try:
            acquired = float(self.acquired_at)
        except (TypeError, ValueError):
            acquired = math.nan
        if not math.isfinite(acquired):
            raise SpectrumError(
                f"{_cap(name)} has no valid recording time (got {self.acquired_at!r})."
            )
        set_(self, "acquired_at", acquired)
        if not isinstance(self.device_serial, str):
            raise SpectrumError(
                f"{_cap(name)} device serial must be text, got {self.device_serial!r}."
            )

    # ---------------------------------------------------------------- constructors
    @classmethod
    def from_scans(
        cls,
        kind: str,
        scans: Any,
        *,
        integration_time_ms: float,
        scans_to_average: int = 1,
        acquired_at: float | None = None,
        device_serial: str = "",
    ) -> Reference:
        """Build a reference from a table of readings.

        ``scans``: array-like (n_scans, n_pixels) of raw counts (or (n_pixels,) for one
        reading). ``acquired_at`` defaults to now (Unix seconds).
        """
        arr = as_spectrum(scans, name=f"{kind} reference readings", allow_2d=True)
        arr = np.atleast_2d(arr)
        n = arr.shape[0]
        std = arr.std(axis=0, ddof=1) if n > 1 else np.zeros(arr.shape[1])
        return cls(
            kind=kind,
            counts=arr.mean(axis=0),
            std=std,
            n_scans=n,
            integration_time_ms=integration_time_ms,
            scans_to_average=scans_to_average,
            acquired_at=time.time() if acquired_at is None else acquired_at,
            device_serial=device_serial,
        )

    # ---------------------------------------------------------------- properties
    @property
    def n_pixels(self) -> int:
        """Number of pixels."""
        return int(self.counts.shape[0])

    @property
    def saturated(self) -> np.ndarray:
        """bool (n_pixels,): True where the mean counts exceed :data:`SATURATION_COUNTS`."""
        return saturated_mask(self.counts)

    def age_s(self, now: float | None = None) -> float:
        """Seconds since the reference was recorded (``now`` in Unix seconds, default now)."""
        return (time.time() if now is None else float(now)) - self.acquired_at

    # ---------------------------------------------------------------- equality
    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Reference):
            return NotImplemented
        return (
            self.kind == other.kind
            and np.array_equal(self.counts, other.counts)
            and np.array_equal(self.std, other.std)
            and self.n_scans == other.n_scans
            and self.integration_time_ms == other.integration_time_ms
            and self.scans_to_average == other.scans_to_average
            and self.acquired_at == other.acquired_at
            and self.device_serial == other.device_serial
        )

    __hash__ = None  # type: ignore[assignment]  # holds arrays: not hashable

    # ---------------------------------------------------------------- serialisation
    def to_dict(self) -> dict:
        """JSON-serialisable dict (arrays as lists of floats); inverse of :meth:`from_dict`."""
        return {
            "kind": self.kind,
            "counts": [float(x) for x in self.counts],
            "std": [float(x) for x in self.std],
            "n_scans": self.n_scans,
            "integration_time_ms": self.integration_time_ms,
            "scans_to_average": self.scans_to_average,
            "acquired_at": self.acquired_at,
            "device_serial": self.device_serial,
        }

    @classmethod
    def from_dict(cls, d: Any) -> Reference:
        """Rebuild a reference from :meth:`to_dict` output, validating it.

        Raises :class:`SpectrumError` naming the missing or bad entry.
        """
        if not isinstance(d, dict):
            raise SpectrumError(
                f"Reference record is not a set of named fields (got {type(d).__name__})."
            )
        kind = d.get("kind", "reference")
        label = f"{kind} reference" if kind in _KINDS else "reference"
        required = (
            "kind",
            "counts",
            "std",
            "n_scans",
            "integration_time_ms",
            "scans_to_average",
            "acquired_at",
        )
        missing = [k for k in required if k not in d]
        if missing:
            raise SpectrumError(f"{_cap(label)} record is missing {', '.join(missing)}.")
        for key in ("counts", "std"):
            if not isinstance(d[key], (list, tuple)):
                raise SpectrumError(f"{_cap(label)} record: {key!r} is not a list of numbers.")
        return cls(
            kind=d["kind"],
            counts=d["counts"],
            std=d["std"],
            n_scans=d["n_scans"],
            integration_time_ms=d["integration_time_ms"],
            scans_to_average=d["scans_to_average"],
            acquired_at=d["acquired_at"],
            device_serial=d.get("device_serial", "") or "",
        )


class ReferenceAccumulator:
    """Collects ``n_scans`` readings into a :class:`Reference`.

    Feed it readings with :meth:`add` (from the acquisition thread); watch :attr:`progress`
    (from the GUI thread); take :meth:`result` once :attr:`done`. All settings must stay the
    same while recording: a change of integration time, device averaging or pixel count is
    refused with a :class:`SpectrumError` (the offending reading is not kept; call
    :meth:`reset` to start over). Readings offered after ``n_scans`` were collected are
    ignored. Thread-safe.

    Parameters
    ----------
    kind : ``"dark"`` or ``"white"``
    n_scans : int
        Readings to average (>= 1).
    device_serial : str
        Recorded into the resulting reference.
    """

    def __init__(self, kind: str, n_scans: int = 20, *, device_serial: str = "") -> None:
        if kind not in _KINDS:
            raise SpectrumError(f"A reference must be 'dark' or 'white', not {kind!r}.")
        self.kind = kind
        self.n_scans = _positive_int(n_scans, "number of reference readings")
        self.device_serial = str(device_serial)
        self._lock = threading.Lock()
        self._readings: list[np.ndarray] = []
        self._integration_time_ms: float | None = None
        self._scans_averaged: int | None = None
        self._last_wall: float | None = None

    def reset(self) -> None:
        """Forget every reading collected so far."""
        with self._lock:
            self._readings.clear()
            self._integration_time_ms = None
            self._scans_averaged = None
            self._last_wall = None

    def add(self, reading: Any) -> bool:
        """Add one reading; return True once ``n_scans`` readings are collected.

        ``reading`` has ``.counts`` (n_pixels,) raw counts, ``.integration_time_ms`` and
        ``.scans_averaged`` (a :class:`~spectrogui.devices.base.SpectrumReading`).
        Raises :class:`SpectrumError` for NaN/infinite counts or settings that differ from
        the first reading.
        """
        name = f"{self.kind} reference reading"
        try:
            raw_counts = reading.counts
            raw_it = reading.integration_time_ms
            raw_avg = reading.scans_averaged
        except AttributeError:
            raise SpectrumError(
                f"{_cap(name)} is not a spectrometer reading (needs counts, integration "
                f"time and scans averaged)."
            ) from None
        counts = as_spectrum(raw_counts, name=name)
        it = _positive_float(raw_it, f"{name} integration time (ms)")
        avg = _positive_int(raw_avg, f"{name} scans averaged")
        with self._lock:
            if len(self._readings) >= self.n_scans:
                return True
            if self._readings:
                n0 = self._readings[0].shape[0]
                if counts.shape[0] != n0:
                    raise SpectrumError(
                        f"{_cap(name)} has {counts.shape[0]} pixels but the earlier ones "
                        f"have {n0}: was the spectrometer changed? Record the "
                        f"{self.kind} reference again."
                    )
                if not _same_time(it, self._integration_time_ms):
                    raise SpectrumError(
                        f"Integration time changed from {_fmt_num(self._integration_time_ms)}"
                        f" ms to {_fmt_num(it)} ms while recording the {self.kind} "
                        f"reference: record the {self.kind} reference again."
                    )
                if avg != self._scans_averaged:
                    raise SpectrumError(
                        f"Scans to average changed from {self._scans_averaged} to {avg} "
                        f"while recording the {self.kind} reference: record the "
                        f"{self.kind} reference again."
                    )
            else:
                self._integration_time_ms = it
                self._scans_averaged = avg
            # copy: the caller may reuse its buffer
            self._readings.append(np.array(counts, dtype=np.float64, copy=True))
            self._last_wall = time.time()
            return len(self._readings) >= self.n_scans

    @property
    def n_collected(self) -> int:
        """Readings collected so far (0..n_scans)."""
        with self._lock:
            return len(self._readings)

    @property
    def progress(self) -> float:
        """Fraction collected, 0.0 .. 1.0."""
        with self._lock:
            return min(1.0, len(self._readings) / self.n_scans)

    @property
    def done(self) -> bool:
        """True once ``n_scans`` readings are collected."""
        with self._lock:
            return len(self._readings) >= self.n_scans

    def result(self, *, acquired_at: float | None = None) -> Reference:
        """The averaged :class:`Reference`.

        ``acquired_at`` (Unix seconds) defaults to the wall-clock time of the last reading.
        Raises :class:`SpectrumError` if fewer than ``n_scans`` readings were collected.
        """
        with self._lock:
            n = len(self._readings)
            if n < self.n_scans:
                raise SpectrumError(
                    f"The {self.kind} reference is not complete: {n} of {self.n_scans} "
                    f"readings collected."
                )
            scans = np.stack(self._readings)
            it, avg, wall = self._integration_time_ms, self._scans_averaged, self._last_wall
        std = scans.std(axis=0, ddof=1) if n > 1 else np.zeros(scans.shape[1])
        return Reference(
            kind=self.kind,
            counts=scans.mean(axis=0),
            std=std,
            n_scans=n,
            integration_time_ms=it,
            scans_to_average=avg,
            acquired_at=wall if acquired_at is None else acquired_at,
            device_serial=self.device_serial,
        )


def _check_reference(ref: Any, kind: str, slot: str) -> None:
    if not isinstance(ref, Reference):
        raise SpectrumError(
            f"The {slot} must be a recorded {kind} reference, got {type(ref).__name__}."
        )
    if ref.kind != kind:
        raise SpectrumError(
            f"The {slot} is a {ref.kind} reference, not a {kind} one: were the dark and "
            f"white references swapped?"
        )


def dark_correct(
    counts: Any, dark: Reference, *, integration_time_ms: float | None = None
) -> np.ndarray:
    """Subtract the dark reference: ``counts - dark.counts``.

    Parameters
    ----------
    counts : array-like (n_pixels,) or (n_spectra, n_pixels), raw counts; or a
        SpectrumReading-like object (its integration time is then checked).
    dark : Reference of kind ``"dark"``
    integration_time_ms : float, optional
        Integration time of ``counts``; checked against the dark reference when given.

    Returns
    -------
    ndarray of float64, same shape as ``counts``, in counts above dark.
    """
    _check_reference(dark, "dark", "dark reference")
    counts, reading_it = _counts_of(counts)
    if integration_time_ms is None:
        integration_time_ms = reading_it
    arr = as_spectrum(counts, allow_2d=True)
    _check_pixels(arr, dark.n_pixels, "spectrum", "the dark reference has")
    if integration_time_ms is not None and not _same_time(
        integration_time_ms, dark.integration_time_ms
    ):
        raise SpectrumError(
            f"Dark reference was taken at {_fmt_num(dark.integration_time_ms)} ms "
            f"integration, this spectrum at {_fmt_num(integration_time_ms)} ms: record the "
            f"references again."
        )
    return arr - dark.counts


def white_saturation(white: Reference) -> str:
    """Why a white reference is unusable because pixels saturated (``""`` when none did):
    the message the calibration procedure refuses the white reference with."""
    sat = white.saturated
    if not sat.any():
        return ""
    return (
        f"White reference is saturated in {int(sat.sum())} of {white.n_pixels} pixels: "
        f"reflectance there reads too high. Lower the integration time and record "
        f"the references again."
    )


# --------------------------------------------------------------------------- calibration
class Calibration:
    """A dark/white reference pair that turns raw counts into reflectance.

    Parameters
    ----------
    dark, white : Reference
        Of kinds ``"dark"`` and ``"white"``, same pixel count, integration time and device
        averaging.
    min_signal_counts : float
        A pixel is usable only if the white reference exceeds the dark one by at least this
        many counts...
    min_signal_fraction : float
        ...and by at least this fraction of the largest white-minus-dark signal.

    Attributes
    ----------
    dark, white : Reference
    mask : ndarray of bool, shape (n_pixels,)
        True = usable pixel: ``W - D >= max(min_signal_counts, min_signal_fraction *
        max(W - D))`` (and ``W - D > 0``). Reflectance is NaN where False.
    signal : ndarray of float64, shape (n_pixels,)
        ``W - D`` in counts.
    integration_time_ms : float
    scans_to_average : int
    n_pixels : int
    warnings : list of str
        Problems worth showing the technician that do not stop the calibration: saturated
        white pixels, mostly masked spectrum, white darker than dark, two spectrometers.

    Raises
    ------
    SpectrumError
        Wrong kinds, different pixel counts / integration times / averaging, or no pixel
        where the white reference is usefully brighter than the dark one.
    """

    def __init__(
        self,
        dark: Reference,
        white: Reference,
        *,
        min_signal_counts: float = 50.0,
        min_signal_fraction: float = 0.02,
    ) -> None:
        _check_reference(dark, "dark", "dark reference")
        _check_reference(white, "white", "white reference")
        if dark.n_pixels != white.n_pixels:
            raise SpectrumError(
                f"Dark reference has {dark.n_pixels} pixels but the white reference has "
                f"{white.n_pixels}: were they recorded with different spectrometers?"
            )
        if not _same_time(dark.integration_time_ms, white.integration_time_ms):
            raise SpectrumError(
                f"Dark reference was taken at {_fmt_num(dark.integration_time_ms)} ms "
                f"integration, the white reference at {_fmt_num(white.integration_time_ms)}"
                f" ms: record both references again at the same integration time."
            )
        if dark.scans_to_average != white.scans_to_average:
            raise SpectrumError(
                f"Dark reference was taken averaging {dark.scans_to_average} scans, the "
                f"white reference averaging {white.scans_to_average}: record both "
                f"references again with the same setting."
            )
        try:
            min_signal_counts = float(min_signal_counts)
            min_signal_fraction = float(min_signal_fraction)
        except (TypeError, ValueError):
            raise SpectrumError("Minimum signal settings must be numbers.") from None
        if not (math.isfinite(min_signal_counts) and min_signal_counts >= 0):
            raise SpectrumError(
                f"Minimum white signal must be zero or more counts, got {min_signal_counts}."
            )
        if not (math.isfinite(min_signal_fraction) and 0 <= min_signal_fraction < 1):
            raise SpectrumError(
                f"Minimum white signal fraction must be between 0 and 1, got {min_signal_fraction}."
            )

        signal = white.counts - dark.counts
        peak = float(signal.max())
        if peak <= 0:
            raise SpectrumError(
                "White reference is not brighter than the dark reference in any pixel: was "
                "the white tile in front of the probe and the lamp on?"
            )
        threshold = max(min_signal_counts, min_signal_fraction * peak)
        mask = (signal >= threshold) & (signal > 0)
        if not mask.any():
            raise SpectrumError(
                f"White reference is at most {peak:.0f} counts brighter than the dark "
                f"reference, below the {threshold:.0f} counts needed: is the lamp on and "
                f"the white tile in place? A longer integration time also helps."
            )

        self.dark = dark
        self.white = white
        self.min_signal_counts = min_signal_counts
        self.min_signal_fraction = min_signal_fraction
        signal.setflags(write=False)
        mask.setflags(write=False)
        self.signal: np.ndarray = signal
        self.mask: np.ndarray = mask
        self.integration_time_ms: float = dark.integration_time_ms
        self.scans_to_average: int = dark.scans_to_average
        self.n_pixels: int = dark.n_pixels
        self._signal_used = signal[mask]
        self._dark_used = dark.counts[mask]
        self.warnings: list[str] = self._find_warnings()

    def _find_warnings(self) -> list[str]:
        out = []
        n = self.n_pixels
        saturated = white_saturation(self.white)
        if saturated:
            out.append(saturated)
        if self.dark.saturated.any():
            out.append(
                f"Dark reference is saturated in {int(self.dark.saturated.sum())} pixels: "
                f"was the lamp on or the probe uncovered? Record it again."
            )
        # White darker than dark by clearly more than the noise: light reached the probe
        # while the dark was taken, or the lamp dimmed.
        noise = np.sqrt(self.dark.std**2 + self.white.std**2)
        darker = self.signal < -(3.0 * noise + 1.0)
        if darker.any():
            out.append(
                f"White reference is darker than the dark reference in {int(darker.sum())} "
                f"pixels (by up to {float(-self.signal[darker].min()):.0f} counts): was "
                f"light reaching the probe while the dark reference was recorded? Those "
                f"pixels are masked."
            )
        usable = int(self.mask.sum())
        if usable < 0.5 * n:
            out.append(
                f"Only {usable} of {n} pixels ({100 * usable / n:.0f}%) have enough white "
                f"signal for reflectance: is the lamp on and the white tile in place?"
            )
        if (
            self.dark.device_serial
            and self.white.device_serial
            and self.dark.device_serial != self.white.device_serial
        ):
            out.append(
                f"Dark and white references come from different spectrometers "
                f"({self.dark.device_serial} and {self.white.device_serial})."
            )
        return out

    @property
    def n_usable(self) -> int:
        """Number of unmasked pixels."""
        return int(self.mask.sum())

    # ---------------------------------------------------------------- reflectance
    def reflectance(self, counts: Any, *, integration_time_ms: float | None = None) -> np.ndarray:
        """Reflectance ``(S - D) / (W - D)``, NaN on masked pixels.

        Parameters
        ----------
        counts : array-like (n_pixels,) or (n_spectra, n_pixels) of raw counts, or a
            SpectrumReading-like object (its integration time is then checked).
        integration_time_ms : float, optional
            Integration time of ``counts``; must match the references' when given.

        Returns
        -------
        ndarray of float64, same shape as ``counts``; dimensionless (1 = white reference),
        NaN where :attr:`mask` is False.
        """
        counts, reading_it = _counts_of(counts)
        if integration_time_ms is None:
            integration_time_ms = reading_it
        arr = as_spectrum(counts, allow_2d=True)
        _check_pixels(arr, self.n_pixels, "spectrum", "the references have")
        self._check_integration(integration_time_ms)
        out = np.full(arr.shape, np.nan)
        out[..., self.mask] = (arr[..., self.mask] - self._dark_used) / self._signal_used
        return out

    def _check_integration(self, integration_time_ms: float | None) -> None:
        if integration_time_ms is None:
            return
        if not _same_time(integration_time_ms, self.integration_time_ms):
            raise SpectrumError(
                f"References were taken at {_fmt_num(self.integration_time_ms)} ms "
                f"integration, this spectrum at {_fmt_num(integration_time_ms)} ms: record "
                f"the references again (or set the integration time back to "
                f"{_fmt_num(self.integration_time_ms)} ms)."
            )

    def staleness(
        self,
        *,
        now: float | None = None,
        integration_time_ms: float | None = None,
        scans_to_average: int | None = None,
        max_age_s: float = 1800.0,
    ) -> list[str]:
        """Reasons the references should be recorded again; ``[]`` when they are fine.

        Parameters
        ----------
        now : float, optional
            Wall clock, Unix seconds (default: now). Age counts from the older reference.
        integration_time_ms, scans_to_average : optional
            The spectrometer's current settings, compared with the references'.
        max_age_s : float
            Oldest acceptable reference, seconds (default 30 min).

        Returns
        -------
        list of str, e.g. ``["references are 42 min old (limit 30 min)"]``.
        """
        now = time.time() if now is None else float(now)
        reasons = []
        age = now - min(self.dark.acquired_at, self.white.acquired_at)
        if age > max_age_s:
            reasons.append(
                f"references are {_fmt_duration(age)} old (limit {_fmt_duration(max_age_s)})"
            )
        elif age < -60.0:
            reasons.append(
                f"references are dated {_fmt_duration(age)} in the future: "
                f"was the computer clock changed?"
            )
        if integration_time_ms is not None and not _same_time(
            integration_time_ms, self.integration_time_ms
        ):
            reasons.append(
                f"integration time is now {_fmt_num(integration_time_ms)} ms but the "
                f"references were taken at {_fmt_num(self.integration_time_ms)} ms"
            )
        if scans_to_average is not None and int(scans_to_average) != self.scans_to_average:
            reasons.append(
                f"scans to average is now {int(scans_to_average)} but the references were "
                f"taken averaging {self.scans_to_average}"
            )
        return reasons

    # ---------------------------------------------------------------- persistence
    def to_dict(self) -> dict:
        """JSON-serialisable dict holding both references and the mask settings."""
        return {
            "format": CALIBRATION_FORMAT,
            "version": CALIBRATION_VERSION,
            "min_signal_counts": self.min_signal_counts,
            "min_signal_fraction": self.min_signal_fraction,
            "dark": self.dark.to_dict(),
            "white": self.white.to_dict(),
        }

    @classmethod
    def from_dict(cls, d: Any) -> Calibration:
        """Rebuild from :meth:`to_dict` output, validating everything (:class:`SpectrumError`)."""
        if not isinstance(d, dict) or d.get("format") != CALIBRATION_FORMAT:
            raise SpectrumError("This is not a SpectroGUI calibration record.")
        version = d.get("version")
        if not isinstance(version, int) or isinstance(version, bool):
            raise SpectrumError("Calibration record has no valid format version.")
        if version > CALIBRATION_VERSION:
            raise SpectrumError(
                f"Calibration was written by a newer SpectroGUI (format version {version}, "
                f"this app reads up to {CALIBRATION_VERSION}): update the app."
            )
        for key in ("dark", "white"):
            if key not in d:
                raise SpectrumError(f"Calibration record has no {key} reference.")
        return cls(
            Reference.from_dict(d["dark"]),
            Reference.from_dict(d["white"]),
            min_signal_counts=d.get("min_signal_counts", 50.0),
            min_signal_fraction=d.get("min_signal_fraction", 0.02),
        )

    def save(self, path: str | os.PathLike) -> None:
        """Write the calibration as JSON to ``path``, atomically.

        The text goes to a temporary file in the same folder, is flushed to disk, then
        renamed over ``path``: a crash leaves either the old file or the new one, never half
        a file. OSError (disk full, no permission) propagates; the temporary file is removed.
        """
        atomic_write_text(path, json.dumps(self.to_dict(), indent=1, allow_nan=False) + "\n")

    @classmethod
    def load(cls, path: str | os.PathLike) -> Calibration:
        """Read a calibration written by :meth:`save` (the file is only read).

        Raises :class:`SpectrumError` naming the file when it is missing, unreadable,
        incomplete, corrupt or not a valid calibration.
        """
        path = Path(path)
        where = f"Calibration file {str(path)!r}"
        try:
            raw = path.read_bytes()
        except FileNotFoundError:
            raise SpectrumError(
                f"{where} does not exist: record the references or pick another file."
            ) from None
        except IsADirectoryError:
            raise SpectrumError(f"{where} is a folder, not a file.") from None
        except OSError as exc:
            raise SpectrumError(f"{where} cannot be read: {exc.strerror or exc}.") from None
        if not raw.strip():
            raise SpectrumError(f"{where} is empty: record the references again.")
        try:
            data = json.loads(raw.decode("utf-8"))
        except UnicodeDecodeError:
            raise SpectrumError(
                f"{where} is damaged or not a calibration file (not text)."
            ) from None
        except RecursionError:
            raise SpectrumError(
                f"{where} is damaged or not a calibration file (nested too deeply)."
            ) from None
        except json.JSONDecodeError as exc:
            if exc.pos >= len(exc.doc.rstrip()):
                raise SpectrumError(
                    f"{where} is incomplete (it ends too early): record the references again."
                ) from None
            raise SpectrumError(
                f"{where} is damaged or not a calibration file (line {exc.lineno}: {exc.msg})."
            ) from None
        try:
            return cls.from_dict(data)
        except SpectrumError as exc:
            raise SpectrumError(f"{where} is not a valid calibration: {exc}") from None

    def __repr__(self) -> str:
        return (
            f"Calibration(n_pixels={self.n_pixels}, usable={self.n_usable}, "
            f"integration_time_ms={_fmt_num(self.integration_time_ms)}, "
            f"scans_to_average={self.scans_to_average})"
        )
