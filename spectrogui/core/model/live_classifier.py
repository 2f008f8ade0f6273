"""Fast single-spectrum inference for the live view.

:class:`LiveClassifier` evaluates a :class:`~.trained.TrainedModel` on one spectrum with
precomputed arrays: the usable pixels are gathered and bin-averaged, clipped, then - since
smoothing, the "mean" normalisation's numerator and the NMF projection are all linear - one
``(k, n_bins)`` matrix gives the NMF features directly (``w = (A S) z / (s . z)``); then the
standardisation, the estimator's decision (NumPy, no scikit-learn dispatch) and the softmax
calibration. Results equal :meth:`TrainedModel.predict_proba` to rounding (1e-9).

One LiveClassifier per thread (it keeps buffers). Feed it spectra only while an object is in
view and pass the probabilities to a :class:`~.bayes.BayesFilter` (see there).
"""

from __future__ import annotations

import numpy as np

__all__ = ["LiveClassifier"]


class LiveClassifier:
    """Single-spectrum probabilities of a trained model.

    Attributes: ``classes`` (list of str), ``model_id`` (str), ``wavelengths`` (nm).
    """

    def __init__(self, model) -> None:
        self.model = model
        self.classes = list(model.classes)
        self.model_id = model.model_id
        self.wavelengths = model.wavelengths
        chain = model.chain.copy()
        self._chain = chain
        self._usable = chain.usable
        self._sel = np.empty(self._usable.size)
        A = model.projection
        S = chain.smoother
        norm = chain.config.normalise
        self._folded = chain.folds_linearly
        if self._folded:
            self._M = np.ascontiguousarray(A @ S if S is not None else A)
            if norm == "mean":
                self._s = (
                    S.mean(axis=0) if S is not None else np.full(chain.n_out, 1.0 / chain.n_out)
                )
            else:
                self._s = None
        self._mean = model.scaler_mean
        self._inv_scale = 1.0 / model.scaler_scale
        from spectrogui.core.model.estimators import Decision

        # its own Decision: the RBF path keeps scratch buffers, one set per classifier
        self._decision = Decision(model.estimator, model.estimator_arrays, len(self.classes))
        self._a = model.calibration.a
        self._b = model.calibration.b
        self._n_in = chain.n_in
        self._openset = getattr(model, "openset", None)
        #: the open set's verdict on the last spectrum (True = unlike the training data)
        self.last_unknown = False

    def _features(self, x: np.ndarray) -> np.ndarray:
        if x.shape != (self._n_in,):
            x = np.asarray(x, dtype=np.float64).ravel()
            self._chain._check(x.shape[0])
        sel = np.take(x, self._usable, out=self._sel)
        z = self._chain.binned_one(sel)  # NaN (masked) pixels are left out of their bins
        if self._folded:
            w = self._M @ z
            if self._s is not None:
                m = float(self._s @ z)
                if m > 1e-12:
                    w /= m
        else:
            w = self.model.projection @ self._chain.after_bins(z)
        w -= self._mean
        w *= self._inv_scale
        return w

    def predict_proba_one(self, reflectance: np.ndarray) -> np.ndarray:
        """Class probabilities (n_classes,) of one reflectance spectrum (n_wl,) on the
        model's grid; a new array summing to 1. Sets :attr:`last_unknown`."""
        x = (
            reflectance
            if isinstance(reflectance, np.ndarray) and reflectance.dtype == np.float64
            else np.asarray(reflectance, dtype=np.float64)
        )
        f = self._features(x)
        if self._openset is not None:
            self.last_unknown = self._openset.one(f) > self._openset.threshold or (
                np.isfinite(self._openset.residual_threshold)
                and self._residual(x) > self._openset.residual_threshold
            )
        d = self._decision.one(f)
        s = d * self._a
        s += self._b
        s -= s.max()
        np.exp(s, out=s)
        s /= s.sum()
        return s

    def _residual(self, x: np.ndarray) -> float:
        from spectrogui.core.model.openset import relative_residual

        z = self._chain.transform_one(x)
        return float(relative_residual(z, self.model.components, self.model.projection))

    def predict_proba_counts(self, counts: np.ndarray, calibration) -> np.ndarray:
        """Probabilities (n_classes,) of one raw-count spectrum (n_pixels,) calibrated with
        a :class:`~spectrogui.core.spectra.calibration.Calibration` (masked pixels become NaN and
        are left out)."""
        return self.predict_proba_one(calibration.reflectance(counts))

    def predict_one(self, reflectance: np.ndarray) -> str:
        """The most probable class id of one spectrum."""
        return self.classes[int(np.argmax(self.predict_proba_one(reflectance)))]
