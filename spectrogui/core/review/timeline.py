"""One trial's timeline: times relative to the trial start, the cursor, phase bands,
excluded spans and the resampled waterfall image of its spectra.

Times on the timeline are float seconds from the trial's start; the session stores int ns
on the recording machine's monotonic clock.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from spectrogui.core.session.models import Exclusion

__all__ = [
    "to_seconds",
    "nearest_index",
    "nearest_indices",
    "step_index",
    "Band",
    "phase_bands",
    "excluded_intervals",
    "count_in_range",
    "Waterfall",
    "waterfall",
]


def to_seconds(t_ns, origin_ns: int) -> np.ndarray:
    """``(t_ns - origin_ns) / 1e9`` as float64 seconds (exact for int64 ns input)."""
    return (np.asarray(t_ns, dtype=np.int64) - np.int64(origin_ns)).astype(np.float64) / 1e9


def nearest_indices(times: np.ndarray, query) -> np.ndarray:
    """Index into sorted ``times`` of the nearest element to each ``query`` (ties: earlier).

    ``times`` must be non-empty and ascending.
    """
    times = np.asarray(times, dtype=float)
    q = np.asarray(query, dtype=float)
    right = np.clip(np.searchsorted(times, q), 0, times.size - 1)
    left = np.clip(right - 1, 0, times.size - 1)
    take_left = np.abs(q - times[left]) <= np.abs(times[right] - q)
    return np.where(take_left, left, right)


def nearest_index(times: np.ndarray, t: float) -> int | None:
    """Index of the element of sorted ``times`` nearest ``t``; None when ``times`` is empty."""
    if len(times) == 0:
        return None
    return int(nearest_indices(times, t))


def step_index(index: int | None, delta: int, n: int) -> int | None:
    """``index + delta`` kept inside ``0 .. n-1`` (None when there is nothing to step)."""
    if n <= 0:
        return None
    if index is None:
        return 0 if delta >= 0 else n - 1
    return int(min(max(index + delta, 0), n - 1))


@dataclass(frozen=True)
class Band:
    """A phase of a trial, ``[start_s, end_s]`` seconds from the trial start."""

    name: str
    start_s: float
    end_s: float


def phase_bands(phases: Sequence[tuple[str, int]], origin_ns: int, end_ns: int) -> list[Band]:
    """Phase events ``[(name, t_ns), ...]`` (time order) as bands: each phase lasts until the
    next one starts, the last until ``end_ns``."""
    bands = []
    for i, (name, t_ns) in enumerate(phases):
        stop = phases[i + 1][1] if i + 1 < len(phases) else max(end_ns, t_ns)
        bands.append(
            Band(name, float(to_seconds(t_ns, origin_ns)), float(to_seconds(stop, origin_ns)))
        )
    return bands


def excluded_intervals(
    exclusions: Iterable[Exclusion], start_ns: int, end_ns: int
) -> list[tuple[int, int]]:
    """Time spans (ns) excluded in a trial, for shading: the exclusions in force (active,
    not themselves reverts) applied oldest first, each excluding or including again its
    range (the whole trial ``[start_ns, end_ns]`` when it has none). Merged and sorted."""
    spans: list[tuple[int, int]] = []
    for e in sorted(exclusions, key=lambda e: e.id):
        if not e.active or e.reverts is not None:
            continue
        a, b = (start_ns, end_ns) if e.start_ns is None else (e.start_ns, e.end_ns)
        a, b = min(a, b), max(a, b)
        # cut [a, b] out of every span, then add it back when this event excludes
        cut: list[tuple[int, int]] = []
        for s, t in spans:
            if t < a or s > b:
                cut.append((s, t))
                continue
            if s < a:
                cut.append((s, a))
            if t > b:
                cut.append((b, t))
        if e.excluded:
            cut.append((a, b))
        spans = _merge(cut)
    return spans


def _merge(spans: list[tuple[int, int]]) -> list[tuple[int, int]]:
    out: list[tuple[int, int]] = []
    for s, t in sorted(spans):
        if out and s <= out[-1][1]:
            out[-1] = (out[-1][0], max(out[-1][1], t))
        else:
            out.append((s, t))
    return out


def count_in_range(times: np.ndarray, start: float, end: float) -> int:
    """How many of ``times`` lie in ``[start, end]`` (either order)."""
    lo, hi = min(start, end), max(start, end)
    t = np.asarray(times)
    return int(np.count_nonzero((t >= lo) & (t <= hi)))


@dataclass(frozen=True)
class Waterfall:
    """Spectra of a trial on a uniform time x wavelength grid, ready to paint as an image.

    ``image``: float32 ``(n_rows, n_cols)``, row ``i`` is time ``t0_s + (i + 0.5) * dt_s``
    (left edge ``t0_s``), column ``j`` wavelength ``wl0 + (j + 0.5) * dwl``; NaN where no
    spectrum is near (gaps in the recording) or a pixel is masked. ``levels``: a robust
    colour range (1st and 99th percentiles).
    """

    image: np.ndarray
    t0_s: float
    t1_s: float
    wl0: float
    wl1: float
    levels: tuple[float, float]

    @property
    def dt_s(self) -> float:
        """Duration of one row."""
        return (self.t1_s - self.t0_s) / self.image.shape[0]


def waterfall(
    t_s: np.ndarray,
    wavelengths: np.ndarray,
    values: np.ndarray,
    *,
    max_rows: int = 1500,
    max_cols: int = 512,
    min_gap_s: float = 0.5,
) -> Waterfall | None:
    """Resample spectra ``values`` ``(n, n_pixels)`` taken at ``t_s`` (ascending, s) onto a
    uniform grid of at most ``max_rows`` x ``max_cols``: each time bin shows the spectrum
    nearest its centre, or nothing when none is within 1.5 sampling intervals and
    ``min_gap_s`` (a real gap in the recording, not arrival jitter: a host that stalls for a
    moment delivers a burst of buffered scans late), each column the linear
    interpolation at its wavelength. None when there are no spectra."""
    t_s = np.asarray(t_s, dtype=float)
    values = np.asarray(values, dtype=float)
    wl = np.asarray(wavelengths, dtype=float)
    n = t_s.size
    if n == 0 or values.size == 0:
        return None
    steps = np.diff(t_s)
    steps = steps[steps > 0]
    dt = float(np.median(steps)) if steps.size else 0.01
    span = float(t_s[-1] - t_s[0])
    rows = int(min(max_rows, max(1, round(span / dt) + 1)))
    width = (span + dt) / rows
    t0 = float(t_s[0]) - dt / 2
    centres = t0 + (np.arange(rows) + 0.5) * width
    idx = nearest_indices(t_s, centres)
    near = np.abs(t_s[idx] - centres) <= max(1.5 * max(dt, width), min_gap_s) + 1e-12
    # wavelength: linear interpolation onto a uniform grid
    cols = int(min(max_cols, wl.size))
    grid = np.linspace(wl[0], wl[-1], cols) if cols > 1 else wl[:1].copy()
    pos = np.interp(grid, wl, np.arange(wl.size, dtype=float))
    i0 = np.clip(np.floor(pos).astype(int), 0, max(wl.size - 2, 0))
    frac = pos - i0
    i1 = np.minimum(i0 + 1, wl.size - 1)
    chosen = values[idx]
    image = (chosen[:, i0] * (1 - frac) + chosen[:, i1] * frac).astype(np.float32)
    image[~near] = np.nan
    dwl = (grid[-1] - grid[0]) / (cols - 1) if cols > 1 else 1.0
    finite = image[np.isfinite(image)]
    if finite.size:
        lo, hi = (float(v) for v in np.percentile(finite, [1, 99]))
        if hi <= lo:
            hi = lo + 1.0
    else:
        lo, hi = 0.0, 1.0
    return Waterfall(
        image, t0, t0 + rows * width, float(grid[0] - dwl / 2), float(grid[-1] + dwl / 2), (lo, hi)
    )
