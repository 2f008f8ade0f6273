"""Labelled simulated spectra for tests and benchmarks, made fast from the simulated rig.

:func:`make_sim_dataset` renders grasps of the 32 simulated materials
(:mod:`spectrogui.devices.sim.materials`) through the simulated detector
(:mod:`spectrogui.devices.sim.optics`: lamp, room light, shot and read noise, dead edge
pixels), vectorised over spectra, and calibrates them with simulated dark and white
references, so the result looks like a recorded session: reflectance with NaN on masked
edge pixels, one group per trial, the signal rising as the fingers close on the object.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from spectrogui.core.model.dataset import Dataset

__all__ = ["make_sim_dataset", "sim_calibration", "Variability", "FIELD", "LAB"]


@dataclass(frozen=True)
class Variability:
    """How much simulated objects and grasps differ (``make_sim_dataset(variability=)``).

    Per physical object, the variety's parameters are scaled by lognormal factors of these
    sigmas; per trial (placement) again by half of them. ``pigments``: every pigment
    absorbance (chlorophyll, anthocyanin, carotenoid, tannin; ripeness, batch). ``water``:
    the water bands. ``plateau``: the NIR scattering plateau. ``gloss``: a flat specular
    reflectance drawn uniformly from 0 to this per trial (varying +-30 % spectrum to
    spectrum with the angle). ``ambient``: the room light is multiplied by a factor drawn
    uniformly from this range per trial (it also falls as the probe closes in and the
    object shadows it: distance-dependent). ``flex``: the fibre flexing as the object is
    lifted - a spectral tilt that random-walks over the hold with this standard deviation
    per spectrum. ``paint``: fakes coloured by paint pigments, not the fruit's chlorophyll.
    """

    pigments: float = 0.35
    water: float = 0.2
    plateau: float = 0.1
    gloss: float = 0.05
    ambient: tuple[float, float] = (1.0, 4.0)
    flex: float = 0.004
    paint: bool = True


#: The lab: each class one fixed curve (the simulator before variability; fast decisions).
LAB: Variability | None = None
#: Objects and grasps as varied as real ones (pipelines lose ~30 points on it, as on SLURP).
FIELD = Variability()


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
    variability: Variability | str | None = None,
    objects_per_class: int | None = None,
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

    ``variability``: None or ``"lab"`` (default: each class is one curve, trials differ
    only in gain and tilt - what the GUI tests' fast decisions rely on), ``"field"``
    (:data:`FIELD`) or a :class:`Variability`. ``objects_per_class``: the trials of a class
    are spread over this many physical objects (each with its own draw of the variability;
    the dataset then names them, for the object split); None = no object ids.
    """
    from spectrogui.devices.sim.materials import get_target, material_ids, varied_reflectance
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
    if isinstance(variability, str):
        if variability not in ("lab", "field"):
            raise ValueError(
                f"variability must be 'lab', 'field' or a Variability, not {variability!r}"
            )
        variability = FIELD if variability == "field" else None
    vary = variability
    objects: list[str] = []
    n_obj = int(objects_per_class) if objects_per_class else None
    for cid in classes:
        target = get_target(cid)
        R = target.reflectance(wl)
        obj_factors = []
        if vary is not None:
            for _o in range(n_obj or trials_per_class):
                obj_factors.append(
                    {
                        "pigments": rng.lognormal(0.0, vary.pigments),
                        "water": rng.lognormal(0.0, vary.water),
                        "plateau": rng.lognormal(0.0, vary.plateau),
                    }
                )
        for rep in range(trials_per_class):
            n = int(sizes[trial])
            if n == 0:  # fewer spectra than trials: this trial gets none
                trial += 1
                continue
            o = rep % n_obj if n_obj else rep
            gain = 1.0 + 0.05 * rng.standard_normal()
            tilt = 0.04 * rng.standard_normal()
            approach = max(1, int(0.4 * n))
            c = np.ones(n)
            c[:approach] = np.linspace(min_coupling, 1.0, approach)
            c = c * gain * (1.0 + 0.01 * rng.standard_normal(n))
            amb = 1.0 - AMBIENT_SHADOW * np.clip(c, 0, 1)
            if vary is None:
                obj = t * det.object_per_ms(np.clip(R * (1.0 + tilt * tilt_axis), 0, 1))
                obj = np.broadcast_to(obj, (n, wl.size))
            else:
                f = {
                    key: val * rng.lognormal(0.0, getattr(vary, key) / 2)
                    for key, val in obj_factors[o].items()
                }
                Rv = varied_reflectance(target, wl, f, paint=vary.paint)
                gloss = rng.uniform(0.0, vary.gloss) * (1.0 + 0.3 * rng.standard_normal(n))
                flex = np.cumsum(vary.flex * rng.standard_normal(n))
                flex[:approach] = 0.0  # the fibre flexes once the object is lifted
                Rn = Rv[None, :] * (1.0 + (tilt + flex)[:, None] * tilt_axis[None, :])
                Rn = np.clip(Rn + np.maximum(gloss, 0.0)[:, None], 0.0, 1.0)
                obj = t * det.object_per_ms(Rn)
                amb = amb * rng.uniform(*vary.ambient)
            mean = dark[None, :] + c[:, None] * obj + amb[:, None] * (t * det.room_per_ms)[None, :]
            var = (mean - det.offset[None, :]) / p.gain_e_per_count + p.read_noise_counts**2
            block = mean + np.sqrt(np.maximum(var, 0)) * rng.standard_normal(mean.shape)
            block *= det.edge_gain[None, :]
            np.clip(block, 0.0, FULL_SCALE, out=block)
            np.rint(block, out=block)
            X[row : row + n] = block if counts else cal.reflectance(block)
            y += [cid] * n
            groups += [f"sim#{trial}"] * n
            objects += [f"{cid}#{o}"] * n
            row += n
            trial += 1
    return Dataset(
        X,
        wl,
        np.array(y),
        np.array(groups),
        ["simulated"],
        [
            f"simulated: {len(classes)} classes, {n_trials} trials, seed {seed}"
            + ("" if vary is None else ", field variability")
        ],
        np.array(objects) if n_obj else None,
    )
