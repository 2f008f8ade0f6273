"""All spectra of a class at once: mean and spread per wavelength, real vs fake of a variety.

Only included spectra count (exclusions are honoured), each spectrum with its own label
(a sample-range label overrides its trial's). Values are reflectance when the session has a
usable calibration, else raw counts (:mod:`.values`).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from spectrogui.core.review.values import RAW, REFLECTANCE, display_values
from spectrogui.core.session.store import Session
from spectrogui.core.spectra.calibration import Calibration

__all__ = ["ClassSpectrum", "ClassOverview", "mean_and_spread", "class_overview"]


@dataclass(frozen=True)
class ClassSpectrum:
    """Mean and standard deviation per pixel of ``n_spectra`` spectra from ``n_trials``."""

    class_id: str
    n_spectra: int
    n_trials: int
    mean: np.ndarray
    std: np.ndarray


@dataclass(frozen=True)
class ClassOverview:
    """Per-class statistics on the ``wavelengths`` axis, values of ``kind``."""

    wavelengths: np.ndarray
    kind: str
    classes: dict[str, ClassSpectrum] = field(default_factory=dict)
    note: str = ""


def mean_and_spread(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-column mean and (population) standard deviation of ``values`` ``(n, n_pixels)``,
    ignoring NaN; NaN where a column has no finite value."""
    values = np.asarray(values, dtype=float)
    if values.ndim != 2 or values.shape[0] == 0:
        n = values.shape[-1] if values.ndim else 0
        return np.full(n, np.nan), np.full(n, np.nan)
    finite = np.isfinite(values)
    n = finite.sum(axis=0)
    safe = np.where(finite, values, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = safe.sum(axis=0) / n
        var = np.where(finite, (values - mean) ** 2, 0.0).sum(axis=0) / n
    mean[n == 0] = np.nan
    var[n == 0] = np.nan
    return mean, np.sqrt(var)


def class_overview(
    session: Session,
    class_ids: Iterable[str],
    *,
    calibration: Calibration | None = None,
    calibration_note: str = "",
    phases: Iterable[str] | None = None,
    stream: str = "spectrometer",
) -> ClassOverview:
    """Mean and spread of every included spectrum labelled one of ``class_ids``.

    ``phases``: only spectra recorded in these phases (None: all). Reflectance when
    ``calibration`` is given, else raw counts (with ``calibration_note`` as the reason).
    """
    wanted = list(dict.fromkeys(class_ids))
    phase_set = None if phases is None else set(phases)
    kind = REFLECTANCE if calibration is not None else RAW
    per_class: dict[str, list[np.ndarray]] = {c: [] for c in wanted}
    trials_of: dict[str, set[int]] = {c: set() for c in wanted}
    notes: list[str] = [] if calibration is not None else [calibration_note]
    for trial in session.trials():
        ranges = session.range_labels(trial.id)
        if trial.label not in per_class and not any(r.label in per_class for r in ranges):
            continue
        table = session.spectra(trial.id, stream=stream, include_excluded=False)
        if not len(table):
            continue
        labels = session.sample_labels(table)
        keep = np.array(
            [
                lab in per_class and (phase_set is None or ph in phase_set)
                for lab, ph in zip(labels, table.phase)
            ],
            dtype=bool,
        )
        if not keep.any():
            continue
        shown = display_values(
            table.counts[keep], table.integration_ms[keep], kind, calibration, calibration_note
        )
        if shown.note:
            notes.append(f"trial {trial.id}: {shown.note}")
        kept_labels = [lab for lab, k in zip(labels, keep) if k]
        for lab in set(kept_labels):
            rows = np.array([x == lab for x in kept_labels])
            per_class[lab].append(shown.values[rows])
            trials_of[lab].add(trial.id)
    wl = session.wavelengths(stream)
    out: dict[str, ClassSpectrum] = {}
    for cid in wanted:
        if not per_class[cid]:
            continue
        values = np.concatenate(per_class[cid])
        mean, std = mean_and_spread(values)
        out[cid] = ClassSpectrum(cid, int(values.shape[0]), len(trials_of[cid]), mean, std)
    if wl is None:
        npx = next((c.mean.size for c in out.values()), 0)
        wl = np.arange(npx, dtype=float)
    return ClassOverview(np.asarray(wl, dtype=float), kind, out, "; ".join(n for n in notes if n))
