"""The preprocessing chain: reflectance spectra to the features NMF factorises.

Steps, in order (one definition for training, live inference and review):

1. *calibrate* - done before the chain (:mod:`spectrogui.core.spectra.calibration` turns counts
   into reflectance ``(S - D) / (W - D)``; :class:`Chain` takes reflectance, or counts plus
   a ``Calibration`` in :meth:`Chain.transform_counts`).
2. *mask* - wavelengths the calibration masked (NaN in more than 1 % of the training
   spectra) or whose median reflectance is absurd (``> mask_max``: white signal barely
   above dark) are dropped.
3. *crop* - to ``crop_nm`` (default: from the first to the last usable wavelength).
4. *resample* - averaging the usable pixels into ``n_bins`` bins of equal width in nm
   (2,048 pixels become 256 values; bin-averaging is also the first smoothing).
5. *clip* to ``[0, clip_max]`` (reflectance is non-negative; noise can dip below 0).
6. *scatter* correction (optional, ``scatter``): ``"snv"`` (standard normal variate: each
   spectrum minus its mean, divided by its standard deviation) or ``"msc"`` (multiplicative
   scatter correction: each spectrum regressed on the mean training spectrum, ``(z - a) /
   b``); both remove gain and offset differences (probe distance, gloss).
7. *smooth* - Savitzky-Golay over the bins (``smooth_window`` bins, ``smooth_polyorder``),
   applied as a fixed matrix so it costs one small matrix-vector product (and, being
   linear, folds into the model's NMF projection for live inference); with ``derivative``
   1 or 2 the same filter gives the smoothed first or second derivative instead (it removes
   offsets, and with 2 also slopes; the normalisation below is then computed before it).
8. *normalise* - ``"mean"`` divides each spectrum by its mean (removes the probe-distance
   brightness), ``"max"`` by its maximum, ``"l2"`` by its norm, ``"none"`` keeps it.
9. *shift* - scatter-corrected and derivative spectra take negative values: a fixed offset
   per output (learnt from the training spectra) keeps them non-negative for NMF.

:data:`PREPROCESSINGS` names the variants training searches (``ChainConfig.variant``).

:class:`ChainConfig` is the serialisable recipe; :meth:`ChainConfig.fit` learns the usable
wavelengths from training spectra and returns a :class:`Chain`, whose state
(:meth:`Chain.to_dict`, arrays included) goes into the model file.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

__all__ = ["ChainConfig", "Chain", "ChainError", "NORMALISATIONS", "SCATTERS", "PREPROCESSINGS"]

NORMALISATIONS = ("mean", "max", "l2", "none")
SCATTERS = ("none", "snv", "msc")
#: Named preprocessing variants: ``{name: (scatter, derivative, normalise)}``.
PREPROCESSINGS = {
    "mean": ("none", 0, "mean"),
    "snv": ("snv", 0, "none"),
    "msc": ("msc", 0, "none"),
    "sg1": ("none", 1, "mean"),
    "sg2": ("none", 2, "mean"),
}


class ChainError(ValueError):
    """A chain setting or input that cannot be used; the message says which."""


@dataclass(frozen=True)
class ChainConfig:
    """Settings of the preprocessing chain (see the module docstring for the steps).

    ``crop_nm``: (low, high) nm or None (all usable wavelengths). ``n_bins``: number of
    resampled values (0 = keep every usable pixel). ``smooth_window`` (odd, in bins; 0 or 1
    = off) and ``smooth_polyorder``. ``clip_max``: reflectance ceiling. ``mask_max``:
    wavelengths whose median training reflectance exceeds this are masked.
    ``normalise``: one of :data:`NORMALISATIONS`.
    """

    crop_nm: tuple[float, float] | None = None
    n_bins: int = 256
    smooth_window: int = 5
    smooth_polyorder: int = 2
    clip_max: float = 3.0
    mask_max: float = 5.0
    normalise: str = "mean"
    scatter: str = "none"
    derivative: int = 0

    @property
    def signed(self) -> bool:
        """True when the chain's output can be negative (scatter correction, derivative)."""
        return self.scatter != "none" or int(self.derivative) > 0

    @property
    def preprocessing(self) -> str:
        """The :data:`PREPROCESSINGS` name of these settings ("custom" if none)."""
        key = (self.scatter, int(self.derivative), self.normalise)
        return next((n for n, v in PREPROCESSINGS.items() if v == key), "custom")

    def variant(self, name: str) -> ChainConfig:
        """These settings with the scatter/derivative/normalisation of ``name``."""
        from dataclasses import replace

        if name not in PREPROCESSINGS:
            raise ChainError(
                f"unknown preprocessing {name!r}; choose from {', '.join(PREPROCESSINGS)}."
            )
        scatter, deriv, norm = PREPROCESSINGS[name]
        return replace(self, scatter=scatter, derivative=deriv, normalise=norm)

    def __post_init__(self) -> None:
        if self.crop_nm is not None:
            lo, hi = (float(v) for v in self.crop_nm)
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise ChainError(
                    f"crop range must be two increasing wavelengths in nm, got {self.crop_nm!r}."
                )
            object.__setattr__(self, "crop_nm", (lo, hi))
        if int(self.n_bins) < 0 or (0 < int(self.n_bins) < 4):
            raise ChainError(f"number of bins must be 0 (off) or at least 4, got {self.n_bins}.")
        w, p = int(self.smooth_window), int(self.smooth_polyorder)
        if w > 1 and (w % 2 == 0 or p < 0 or p >= w):
            raise ChainError(
                f"smoothing window must be odd and larger than the polynomial "
                f"order, got window {w}, order {p}."
            )
        if self.normalise not in NORMALISATIONS:
            raise ChainError(
                f"normalisation must be one of {NORMALISATIONS}, got {self.normalise!r}."
            )
        if not (self.clip_max > 0 and self.mask_max > 0):
            raise ChainError("clip_max and mask_max must be positive.")
        if self.scatter not in SCATTERS:
            raise ChainError(f"scatter correction must be one of {SCATTERS}, got {self.scatter!r}.")
        if int(self.derivative) not in (0, 1, 2):
            raise ChainError(f"derivative must be 0, 1 or 2, got {self.derivative}.")

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable settings."""
        d = asdict(self)
        d["crop_nm"] = None if self.crop_nm is None else list(self.crop_nm)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ChainConfig:
        """Inverse of :meth:`to_dict` (unknown keys refused)."""
        if not isinstance(d, dict):
            raise ChainError("chain settings must be a table of values.")
        known = {
            "crop_nm",
            "n_bins",
            "smooth_window",
            "smooth_polyorder",
            "clip_max",
            "mask_max",
            "normalise",
            "scatter",
            "derivative",
        }
        extra = set(d) - known
        if extra:
            raise ChainError(f"unknown chain settings {sorted(extra)}.")
        d = dict(d)
        if d.get("crop_nm") is not None:
            d["crop_nm"] = tuple(float(v) for v in d["crop_nm"])
        for key in ("n_bins", "smooth_window", "smooth_polyorder", "derivative"):
            if key in d:
                d[key] = int(d[key])
        return cls(**d)

    def fit(self, X: np.ndarray, wavelengths: np.ndarray) -> Chain:
        """Learn the usable wavelengths from training reflectance ``X`` (n, n_wl)."""
        X = np.asarray(X, dtype=np.float64)
        wl = np.asarray(wavelengths, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] != wl.shape[0]:
            raise ChainError(f"spectra of shape {X.shape} do not match {wl.shape[0]} wavelengths.")
        finite = np.isfinite(X)
        ok = finite.mean(axis=0) >= 0.99
        sample = X[:: max(1, X.shape[0] // 2000)][:, ok]
        med = np.full(wl.shape, np.inf)
        if sample.size:
            import warnings

            with warnings.catch_warnings(), np.errstate(all="ignore"):
                warnings.simplefilter("ignore", RuntimeWarning)
                med[ok] = np.nan_to_num(np.nanmedian(np.abs(sample), axis=0), nan=np.inf)
        ok &= med <= self.mask_max
        if self.crop_nm is not None:
            ok &= (wl >= self.crop_nm[0]) & (wl <= self.crop_nm[1])
        usable = np.flatnonzero(ok)
        if usable.size < 4:
            raise ChainError(
                f"only {usable.size} usable wavelengths after masking and "
                "cropping: check the calibration and the crop range."
            )
        chain = Chain(self, wl, usable)
        if self.scatter == "msc" or self.signed:
            sel = X[:, usable]
            Z = np.add.reduceat(np.nan_to_num(sel, nan=0.0), chain.starts, axis=1)
            Z = np.clip(Z * chain.inv_sizes, 0.0, self.clip_max)
            if self.scatter == "msc":
                chain.reference = Z.mean(axis=0)
            if self.signed:
                out = chain.after_bins(Z)
                chain.shift = np.maximum(-out.min(axis=0), 0.0) + 0.05 * np.ptp(out, axis=0)
        return chain


class Chain:
    """A fitted chain: fixed input grid, usable pixels, bins and smoothing matrix.

    ``transform(X)`` maps (n, n_wl) reflectance to (n, n_out) features; ``transform_one(x)``
    does the same for one (n_wl,) spectrum with preallocated buffers (not thread-safe: one
    :class:`Chain` per live thread - :meth:`copy`). Both give the same numbers.
    """

    def __init__(self, config: ChainConfig, wavelengths: np.ndarray, usable: np.ndarray) -> None:
        self.config = config
        self.wavelengths = np.asarray(wavelengths, dtype=np.float64)
        self.usable = np.asarray(usable, dtype=np.int64)
        wl_u = self.wavelengths[self.usable]
        n_bins = int(config.n_bins)
        if n_bins == 0 or self.usable.size <= n_bins:
            starts = np.arange(self.usable.size)
        else:
            edges = np.linspace(wl_u[0], wl_u[-1], n_bins + 1)
            b = np.clip(np.searchsorted(edges, wl_u, side="right") - 1, 0, n_bins - 1)
            starts = np.flatnonzero(np.r_[True, b[1:] != b[:-1]])
        self.starts = starts.astype(np.int64)
        sizes = np.diff(np.r_[self.starts, self.usable.size])
        self.inv_sizes = 1.0 / sizes
        self.out_wavelengths = np.add.reduceat(wl_u, self.starts) * self.inv_sizes
        n_out = self.starts.size
        w = int(config.smooth_window)
        deriv = int(config.derivative)
        p = int(config.smooth_polyorder)
        if deriv:  # a derivative needs a window: at least 7 bins and order >= the derivative
            w, p = max(w, 7), max(p, deriv)
            w = w if n_out >= w else (n_out if n_out % 2 else n_out - 1)
        if w > 1 and n_out >= w and w > p:
            from scipy.signal import (
                savgol_filter,
            )  # here: reading a model file needs no scipy.signal

            self.smoother: np.ndarray | None = savgol_filter(
                np.eye(n_out), w, p, deriv=deriv, axis=0, mode="interp"
            )
        else:
            self.smoother = None
        self.n_out = n_out
        self.reference: np.ndarray | None = None  # MSC reference (n_out,), set by fit
        self.shift: np.ndarray | None = None  # offset making signed output >= 0 (n_out,)
        self._buf = np.empty(n_out)
        self._sel = np.empty(self.usable.size)

    @property
    def n_in(self) -> int:
        """Number of input wavelengths."""
        return int(self.wavelengths.size)

    def copy(self) -> Chain:
        """An independent chain with its own buffers."""
        out = Chain(self.config, self.wavelengths, self.usable)
        out.reference, out.shift = self.reference, self.shift
        return out

    @property
    def folds_linearly(self) -> bool:
        """True when everything after binning is linear up to the mean normalisation (the
        live classifier then folds it into one matrix)."""
        return not self.config.signed and self.config.normalise in ("mean", "none")

    def after_bins(self, Z: np.ndarray) -> np.ndarray:
        """Steps 6-9 on clipped bin averages ``Z`` ((n, n_out) or (n_out,)); a new array."""
        cfg = self.config
        Z = np.array(Z, dtype=np.float64)
        if cfg.scatter == "snv":
            mu = Z.mean(axis=-1, keepdims=True)
            sd = Z.std(axis=-1, keepdims=True)
            Z = (Z - mu) / np.where(sd > 1e-12, sd, 1.0)
        elif cfg.scatter == "msc" and self.reference is not None:
            r = self.reference - self.reference.mean()
            rr = float(r @ r) or 1.0
            mu = Z.mean(axis=-1, keepdims=True)
            b = ((Z - mu) @ r)[..., None] / rr if Z.ndim > 1 else np.array([(Z - mu) @ r / rr])
            a = mu - b * self.reference.mean()
            Z = (Z - a) / np.where(np.abs(b) > 1e-12, b, 1.0)
        if int(cfg.derivative):
            Z = self._finish(Z)  # the normalisation of the spectrum, not of its derivative
            if self.smoother is not None:
                Z = Z @ self.smoother.T
        else:
            if self.smoother is not None:
                Z = Z @ self.smoother.T
            Z = self._finish(Z)
        if self.shift is not None:
            Z = Z + self.shift
        return Z

    def _check(self, n: int) -> None:
        if n != self.n_in:
            raise ChainError(
                f"spectrum has {n} values but the model expects {self.n_in} "
                f"(its wavelength grid {self.wavelengths[0]:.1f}-"
                f"{self.wavelengths[-1]:.1f} nm)."
            )

    def _finish(self, Z: np.ndarray) -> np.ndarray:
        cfg = self.config
        if cfg.normalise != "none":
            if cfg.normalise == "mean":
                s = Z.mean(axis=-1, keepdims=True)
            elif cfg.normalise == "max":
                s = Z.max(axis=-1, keepdims=True)
            else:
                s = np.sqrt((Z * Z).sum(axis=-1, keepdims=True))
            s = np.where(s > 1e-12, s, 1.0)
            Z /= s
        return Z

    def transform(self, X: np.ndarray) -> np.ndarray:
        """Features (n, n_out) of reflectance spectra ``X`` (n, n_wl); NaN in usable pixels
        is left out of its bin's average (a bin with nothing left reads 0)."""
        X = np.asarray(X, dtype=np.float64)
        if X.ndim == 1:
            X = X[None, :]
        self._check(X.shape[1])
        sel = X[:, self.usable]
        finite = np.isfinite(sel)
        if finite.all():
            Z = np.add.reduceat(sel, self.starts, axis=1) * self.inv_sizes
        else:
            cnt = np.add.reduceat(finite.astype(np.float64), self.starts, axis=1)
            tot = np.add.reduceat(np.where(finite, sel, 0.0), self.starts, axis=1)
            Z = np.where(cnt > 0, tot / np.where(cnt > 0, cnt, 1.0), 0.0)
            full = (cnt == (1.0 / self.inv_sizes)).all(axis=1)
            if full.any():  # rows without NaN: same arithmetic as the fast path
                Z[full] = np.add.reduceat(sel[full], self.starts, axis=1) * self.inv_sizes
        np.clip(Z, 0.0, self.config.clip_max, out=Z)
        if not self.folds_linearly:
            return self.after_bins(Z)
        if self.smoother is not None:
            Z = Z @ self.smoother.T
        return self._finish(Z)

    def transform_one(self, x: np.ndarray) -> np.ndarray:
        """Features (n_out,) of one reflectance spectrum (n_wl,); returns an internal buffer
        (copy it to keep it)."""
        if x.shape[0] != self.n_in:
            self._check(x.shape[0])
        sel = np.take(x, self.usable, out=self._sel)
        z = self.binned_one(sel)
        if not self.folds_linearly:
            return self.after_bins(z)
        if self.smoother is not None:
            z = np.dot(self.smoother, z, out=self._buf)
        return self._finish(z)

    def binned_one(self, sel: np.ndarray) -> np.ndarray:
        """Steps 4-5 for one spectrum's usable pixels (``x[usable]``): the clipped bin
        averages (n_out,), a new array; NaN pixels are left out of their bin's average."""
        z = np.add.reduceat(sel, self.starts)
        if np.isnan(z.sum()):  # masked pixels: average what is left (as transform does)
            finite = ~np.isnan(sel)
            cnt = np.add.reduceat(finite.astype(np.float64), self.starts)
            tot = np.add.reduceat(np.where(finite, sel, 0.0), self.starts)
            z = np.where(cnt > 0, tot / np.where(cnt > 0, cnt, 1.0), 0.0)
        else:
            z *= self.inv_sizes
        np.clip(z, 0.0, self.config.clip_max, out=z)
        return z

    # -- persistence ------------------------------------------------------------------------
    def to_arrays(self) -> dict[str, np.ndarray]:
        """The arrays that define this chain (with :attr:`config`)."""
        out = {"chain_wavelengths": self.wavelengths, "chain_usable": self.usable}
        if self.reference is not None:
            out["chain_reference"] = self.reference
        if self.shift is not None:
            out["chain_shift"] = self.shift
        return out

    @classmethod
    def from_arrays(cls, config: ChainConfig, arrays: dict[str, np.ndarray]) -> Chain:
        """Rebuild from :meth:`to_arrays` output; :class:`ChainError` if inconsistent."""
        wl = np.asarray(arrays["chain_wavelengths"], dtype=np.float64)
        usable = np.asarray(arrays["chain_usable"], dtype=np.int64)
        if (
            wl.ndim != 1
            or usable.ndim != 1
            or usable.size < 4
            or usable.min() < 0
            or usable.max() >= wl.size
            or np.any(np.diff(usable) <= 0)
        ):
            raise ChainError("the chain's wavelength arrays are inconsistent.")
        chain = cls(config, wl, usable)
        for key, attr in (("chain_reference", "reference"), ("chain_shift", "shift")):
            if key in arrays:
                v = np.asarray(arrays[key], dtype=np.float64)
                if v.shape != (chain.n_out,):
                    raise ChainError(f"the chain's {attr} array has the wrong shape.")
                setattr(chain, attr, v)
        return chain
