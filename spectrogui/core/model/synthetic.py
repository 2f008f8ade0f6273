"""Labelled simulated spectra for tests and benchmarks, made fast from the simulated rig.

:func:`make_sim_dataset` renders grasps of the 32 simulated materials
(:mod:`spectrogui.devices.sim.materials`) through the simulated detector
(:mod:`spectrogui.devices.sim.optics`: lamp, room light, shot and read noise, dead edge
pixels), vectorised over spectra, and calibrates them with simulated dark and white
references, so the result looks like a recorded session: reflectance with NaN on masked
edge pixels, one group per trial, the signal rising as the fingers close on the object.
"""

from __future__ import annotations

import numpy as np

from spectrogui.core.model.dataset import Dataset

__all__ = ["make_sim_dataset", "sim_calibration"]


def sim_calibration(wavelengths=None, *, integration_time_ms: float = 10.0, seed: int = 0):
    """``(Calibration, DetectorModel)`` of a simulated spectrometer (dark cap, white tile)."""
    from spectrogui.core.spectra.calibration import Calibration, Reference
    from spectrogui.devices.sim.materials import WHITE_TILE
    from spectrogui.devices.sim.optics import DetectorModel, wavelength_axis

    wl = wavelength_axis() if wavelengths is None else np.asarray(wavelengths, float)
    det = DetectorModel(wl, seed=seed)
    t = float(integration_time_ms)
    dark = det.expected_counts(None, 0.0, 0.0, t)
    white = det.expected_counts(WHITE_TILE.reflectance(wl), 1.0, 0.0, t)
    cal = Calibration(
        Reference.from_scans("dark", dark, integration_time_ms=t, acquired_at=0),
        Reference.from_scans("white", white, integration_time_ms=t, acquired_at=0),
    )
    return cal, det


def make_sim_dataset(
    n_spectra: int = 3200,
    *,
    trials_per_class: int = 5,
    classes: list[str] | None = None,
    seed: int = 0,
    wavelengths=None,
    integration_time_ms: float = 10.0,
    min_coupling: float = 0.15,
    counts: bool = False,
    detector_seed: int | None = None,
) -> Dataset:
    """About ``n_spectra`` simulated spectra (exactly that many), evenly over ``classes``
    (default: all 32 materials) and ``trials_per_class`` trials each.

    In each trial the probe approaches (coupling rising from ``min_coupling`` to 1 over
    the first 40 % of the spectra) then holds the object; each trial has its own placement
    gain (+-5 %) and spectral tilt, so trials differ as real placements do. ``counts``:
    return raw counts instead of reflectance (X in counts), for calibration tests.
    ``detector_seed`` (default ``seed``) picks the simulated spectrometer unit (its
    fixed-pattern noise and references): keep it fixed to draw new spectra from the same
    instrument.
    """
    from spectrogui.devices.sim.materials import get_target, material_ids
    from spectrogui.devices.sim.optics import FULL_SCALE, wavelength_axis
    from spectrogui.devices.sim.world import AMBIENT_SHADOW

    classes = list(classes or material_ids())
    wl = wavelength_axis() if wavelengths is None else np.asarray(wavelengths, float)
    cal, det = sim_calibration(
        wl,
        integration_time_ms=integration_time_ms,
        seed=seed if detector_seed is None else detector_seed,
    )
    rng = np.random.default_rng(seed)
    n_trials = len(classes) * trials_per_class
    sizes = np.full(n_trials, n_spectra // n_trials)
    sizes[: n_spectra - sizes.sum()] += 1
    t = float(integration_time_ms)
    p = det.params
    dark = det.offset + t * det.dark_rate_per_ms
    X = np.empty((int(sizes.sum()), wl.size))
    y, groups = [], []
    row = 0
    trial = 0
    tilt_axis = (wl - 750.0) / 400.0
    for cid in classes:
        R = get_target(cid).reflectance(wl)
        for _rep in range(trials_per_class):
            n = int(sizes[trial])
            if n == 0:  # fewer spectra than trials: this trial gets none
                trial += 1
                continue
            gain = 1.0 + 0.05 * rng.standard_normal()
            tilt = 0.04 * rng.standard_normal()
            approach = max(1, int(0.4 * n))
            c = np.ones(n)
            c[:approach] = np.linspace(min_coupling, 1.0, approach)
            c = c * gain * (1.0 + 0.01 * rng.standard_normal(n))
            amb = 1.0 - AMBIENT_SHADOW * np.clip(c, 0, 1)
            obj = t * det.object_per_ms(np.clip(R * (1.0 + tilt * tilt_axis), 0, 1))
            mean = (
                dark[None, :]
                + c[:, None] * obj[None, :]
                + amb[:, None] * (t * det.room_per_ms)[None, :]
            )
            var = (mean - det.offset[None, :]) / p.gain_e_per_count + p.read_noise_counts**2
            block = mean + np.sqrt(np.maximum(var, 0)) * rng.standard_normal(mean.shape)
            block *= det.edge_gain[None, :]
            np.clip(block, 0.0, FULL_SCALE, out=block)
            np.rint(block, out=block)
            X[row : row + n] = block if counts else cal.reflectance(block)
            y += [cid] * n
            groups += [f"sim#{trial}"] * n
            row += n
            trial += 1
    return Dataset(
        X,
        wl,
        np.array(y),
        np.array(groups),
        ["simulated"],
        [f"simulated: {len(classes)} classes, {n_trials} trials, seed {seed}"],
    )
