"""Detector model of the simulated StellarNet BLUE-Wave: light sources, optics and noise.

Signal chain for one pixel ``p`` at wavelength ``l`` and integration time ``t`` (ms)::

    mean = offset[p] + t * dark_rate[p]                       (dark: offset + dark current)
         + t * coupling * lamp[p] * R(l)                      (object under the halogen lamp)
         + t * ambient * room[p]                              (room light, the overhead LED)

where ``lamp[p]`` is the quartz-tungsten-halogen lamp (a ~3000 K blackbody) times the
silicon detector's response times the fibre/grating throughput, scaled so that a perfect
reflector at full coupling gives ``lamp_peak_counts_per_ms`` at its brightest pixel, and
``room[p]`` is a white LED (blue die at ~454 nm, green and red phosphor humps at ~516 and
~619 nm) with a little broadband stray light, fitted to the shape of the lab's real
BLUE-Wave raw spectrum. Noise: shot noise as a Gaussian with variance
``(mean - offset) / gain`` (counts^2), plus read noise; averaging N scans divides the
variance by N (one Gaussian draw, not N scans). Counts clip at 65535; the first 22 pixels
read 0 and the last few roll off, like the real device.

Everything that depends only on the settings and the target is precomputed
(:class:`ScanPlan`), so one 2048-pixel reading is a handful of vector operations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "N_PIXELS",
    "WAVELENGTH_COEFFS",
    "DEAD_PIXELS",
    "FULL_SCALE",
    "wavelength_axis",
    "halogen_lamp",
    "silicon_response",
    "optics_throughput",
    "white_led",
    "room_light",
    "pixel_edge_gain",
    "DetectorParams",
    "DetectorModel",
    "ScanPlan",
]

#: Detector pixels of the BLUE-Wave.
N_PIXELS = 2048
#: lambda(p) = c0 + c1 p + c2 p^2 in nm (fitted to the real device's axis, hardware.md).
WAVELENGTH_COEFFS = (338.35, 0.34120505, 3.1205e-5)
#: The first pixels read 0 on the real device.
DEAD_PIXELS = 22
#: 16-bit ADC full scale, counts.
FULL_SCALE = 65535.0

_C2_NM_K = 1.4388e7  # second radiation constant h c / k in nm K


def wavelength_axis(n_pixels: int = N_PIXELS) -> np.ndarray:
    """Wavelength of each pixel in nm, shape (n_pixels,), increasing (338.35 to ~1167.6)."""
    p = np.arange(n_pixels, dtype=np.float64)
    c0, c1, c2 = WAVELENGTH_COEFFS
    return c0 + c1 * p + c2 * p * p


def _gauss(wl: np.ndarray, centre: float, sigma: float) -> np.ndarray:
    return np.exp(-0.5 * ((wl - centre) / sigma) ** 2)


def halogen_lamp(wavelengths_nm, temperature_k: float = 3000.0) -> np.ndarray:
    """Relative spectral radiance of a blackbody at ``temperature_k``, same shape as the
    input wavelengths (nm), normalised to 1.0 at the blackbody's peak (~966 nm at 3000 K)."""
    wl = np.asarray(wavelengths_nm, dtype=np.float64)
    peak = 2.897771955e6 / temperature_k  # Wien's law, nm

    def planck(x):
        return x**-5.0 / np.expm1(_C2_NM_K / (x * temperature_k))

    return planck(wl) / planck(peak)


def silicon_response(wavelengths_nm) -> np.ndarray:
    """Relative response of the silicon CCD in [0, 1], same shape as the input (nm).

    Rises from ~350 nm, broad maximum at 600-750 nm, falls to a few % by 1150 nm.
    """
    wl = np.asarray(wavelengths_nm, dtype=np.float64)
    return 1.0 / (1.0 + np.exp(-(wl - 395.0) / 28.0)) / (1.0 + np.exp((wl - 975.0) / 50.0))


def optics_throughput(wavelengths_nm) -> np.ndarray:
    """Fibre and grating efficiency in [0, 1], same shape as the input (nm); broad, ~560 nm
    blaze."""
    wl = np.asarray(wavelengths_nm, dtype=np.float64)
    return 0.55 + 0.45 * np.exp(-(((wl - 560.0) / 380.0) ** 2))


def white_led(wavelengths_nm) -> np.ndarray:
    """Emission of the overhead white LED, relative (red phosphor hump = 1), same shape as
    the input (nm): blue die at 454 nm, green phosphor at 516 nm, red phosphor at 619 nm."""
    wl = np.asarray(wavelengths_nm, dtype=np.float64)
    red = np.where(wl < 618.85, _gauss(wl, 618.85, 56.83), _gauss(wl, 618.85, 33.82))
    return 0.4196 * _gauss(wl, 454.44, 11.04) + 0.3265 * _gauss(wl, 516.5, 18.94) + red


def room_light(wavelengths_nm) -> np.ndarray:
    """Light of the room reaching a bare probe, relative, same shape as the input (nm):
    the white LED plus a weak broadband (3000 K) stray component."""
    return white_led(wavelengths_nm) + 0.15 * halogen_lamp(wavelengths_nm)


def pixel_edge_gain(n_pixels: int = N_PIXELS) -> np.ndarray:
    """Per-pixel readout gain, shape (n_pixels,): 0 for the first 22 pixels, a ramp over the
    next five, 1 in the middle, rolling off over the last four (the last pixel reads 0)."""
    g = np.ones(n_pixels)
    g[:DEAD_PIXELS] = 0.0
    ramp = (np.arange(DEAD_PIXELS, DEAD_PIXELS + 5) - 21.15) / 5.07
    g[DEAD_PIXELS : DEAD_PIXELS + 5] = np.clip(ramp, 0.0, 1.0)
    g[-4:] = (0.80, 0.60, 0.34, 0.0)
    return g


@dataclass(frozen=True)
class DetectorParams:
    """Constants of the simulated detector (counts are ADC counts of one scan).

    ``gain_e_per_count``: electrons per count (shot-noise variance = signal / gain).
    ``read_noise_counts``: RMS read noise of one scan. ``dark_offset_counts`` plus a ramp
    of ``dark_offset_slope_counts`` across the array: the electronic baseline.
    ``dark_current_counts_per_ms``: thermal signal, proportional to integration time.
    ``lamp_peak_counts_per_ms``: a perfect reflector at full coupling, brightest pixel.
    ``ambient_peak_counts_per_ms``: room light reaching a bare probe, brightest pixel.
    ``lamp_temperature_k``: colour temperature of the halogen lamp.
    """

    gain_e_per_count: float = 15.0
    read_noise_counts: float = 8.0
    dark_offset_counts: float = 1400.0
    dark_offset_slope_counts: float = 70.0
    dark_current_counts_per_ms: float = 5.0
    lamp_peak_counts_per_ms: float = 3860.0
    ambient_peak_counts_per_ms: float = 300.0
    lamp_temperature_k: float = 3000.0


class ScanPlan:
    """Everything one reading needs for fixed settings and target (arrays of (n_pixels,)).

    Built by :meth:`DetectorModel.plan`; :meth:`render` turns a coupling, an ambient
    fraction and a standard-normal vector into counts.
    """

    __slots__ = (
        "dark",
        "offset",
        "obj",
        "amb",
        "inv_gain",
        "read_var",
        "scans",
        "edge",
        "_mean",
        "_tmp",
        "_inv_scans",
    )

    def __init__(self, dark, offset, obj, amb, inv_gain, read_var, scans, edge) -> None:
        self.dark = dark  # offset + t * dark current, counts
        self.offset = offset  # electronic offset, counts (carries no shot noise)
        self.obj = obj  # t * lamp * R: the object at full coupling, counts
        self.amb = amb  # t * room light, counts
        self.inv_gain = float(inv_gain)
        self.read_var = float(read_var)
        self.scans = int(scans)
        self.edge = edge
        self._inv_scans = 1.0 / self.scans
        self._mean = np.empty_like(dark)
        self._tmp = np.empty_like(dark)

    def mean(self, coupling: float, ambient: float) -> np.ndarray:
        """Expected counts (before noise, clipping and edge gain), a new (n_pixels,) array."""
        return self.dark + coupling * self.obj + ambient * self.amb

    def render(self, coupling: float, ambient: float, normal: np.ndarray) -> np.ndarray:
        """One reading: counts (n_pixels,) float64, averaged over ``scans``.

        ``normal`` is a standard-normal vector of shape (n_pixels,); it is overwritten.
        Noise std per pixel = sqrt(((mean - offset) / gain + read_noise^2) / scans).
        Edge pixels are scaled (the first 22 read 0), the result clipped to [0, 65535] and
        rounded to whole counts when ``scans == 1``.
        """
        m, v = self._mean, self._tmp
        np.multiply(self.obj, coupling, out=m)
        if ambient:
            m += ambient * self.amb
        m += self.dark
        np.subtract(m, self.offset, out=v)
        v *= self.inv_gain
        v += self.read_var
        if self.scans != 1:
            v *= self._inv_scans
        np.sqrt(v, out=v)
        normal *= v
        normal += m
        normal *= self.edge
        np.clip(normal, 0.0, FULL_SCALE, out=normal)
        if self.scans == 1:
            np.rint(normal, out=normal)
        return normal


class DetectorModel:
    """The simulated detector of one spectrometer unit: per-pixel constants, precomputed.

    ``DetectorModel(wavelengths_nm, params=DetectorParams(), seed=0)``. ``seed`` fixes the
    unit's fixed-pattern noise (offset, dark current and response non-uniformity), so two
    units differ a little and calibration is needed, as with real hardware.

    Arrays (all (n_pixels,), counts): :attr:`lamp_per_ms` (perfect reflector at full
    coupling, per ms), :attr:`room_per_ms` (room light on a bare probe, per ms),
    :attr:`offset`, :attr:`dark_rate_per_ms`, :attr:`edge_gain`.
    """

    def __init__(
        self, wavelengths_nm, params: DetectorParams | None = None, *, seed: int = 0
    ) -> None:
        self.params = p = params or DetectorParams()
        wl = np.asarray(wavelengths_nm, dtype=np.float64)
        self.wavelengths = wl
        n = wl.shape[0]
        rng = np.random.default_rng([int(seed), 0xF1ED])
        response = silicon_response(wl) * optics_throughput(wl)
        prnu = 1.0 + 0.004 * rng.standard_normal(n)  # photo-response non-uniformity
        lamp = halogen_lamp(wl, p.lamp_temperature_k) * response
        self.lamp_per_ms = p.lamp_peak_counts_per_ms * lamp / lamp.max() * prnu
        room = room_light(wl) * response
        self.room_per_ms = p.ambient_peak_counts_per_ms * room / room.max() * prnu
        ramp = np.arange(n) / max(1, n - 1)
        self.offset = (
            p.dark_offset_counts + p.dark_offset_slope_counts * ramp + 2.5 * rng.standard_normal(n)
        )
        dark_rate = p.dark_current_counts_per_ms * (1.0 + 0.08 * rng.standard_normal(n))
        hot = rng.choice(n, size=6, replace=False)
        dark_rate[hot] *= rng.uniform(3.0, 8.0, size=6)  # a few hot pixels
        self.dark_rate_per_ms = np.clip(dark_rate, 0.0, None)
        self.edge_gain = pixel_edge_gain(n)
        for arr in (
            self.lamp_per_ms,
            self.room_per_ms,
            self.offset,
            self.dark_rate_per_ms,
            self.edge_gain,
        ):
            arr.setflags(write=False)

    def object_per_ms(self, reflectance: np.ndarray) -> np.ndarray:
        """Counts per ms of an object of ``reflectance`` (n_pixels,) at full coupling."""
        return self.lamp_per_ms * reflectance

    def plan(
        self, object_per_ms: np.ndarray | None, integration_time_ms: float, scans_to_average: int
    ) -> ScanPlan:
        """Precompute a :class:`ScanPlan` for these settings; ``object_per_ms`` (n_pixels,)
        from :meth:`object_per_ms`, or None for nothing in front of the lamp."""
        t = float(integration_time_ms)
        p = self.params
        dark = self.offset + t * self.dark_rate_per_ms
        obj = np.zeros_like(dark) if object_per_ms is None else t * object_per_ms
        return ScanPlan(
            dark,
            self.offset,
            obj,
            t * self.room_per_ms,
            1.0 / p.gain_e_per_count,
            p.read_noise_counts**2,
            scans_to_average,
            self.edge_gain,
        )

    def expected_counts(
        self,
        reflectance: np.ndarray | None,
        coupling: float,
        ambient: float,
        integration_time_ms: float,
    ) -> np.ndarray:
        """Noise-free counts (n_pixels,) including clipping and edge gain (for checks)."""
        obj = None if reflectance is None else self.object_per_ms(reflectance)
        mean = self.plan(obj, integration_time_ms, 1).mean(coupling, ambient)
        return np.clip(mean, 0.0, FULL_SCALE) * self.edge_gain
