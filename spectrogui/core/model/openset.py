"""Open set: is a spectrum like anything the model was trained on?

:class:`OpenSet` measures the squared Mahalanobis distance of a spectrum's standardised
features to the nearest class mean (one covariance pooled over the classes, shrunk towards
its diagonal by Ledoit-Wolf so that it stays invertible with few spectra or many features).
A spectrum farther than :attr:`OpenSet.threshold` from every class is *unknown*: the model
has seen nothing like it, and its class probabilities say nothing. So is one whose NMF
reconstruction leaves more of it unexplained than :attr:`OpenSet.residual_threshold`
(:func:`relative_residual`): a new material can differ exactly where the components do not
look, and the features alone would never show it.

The threshold is calibrated on held-out objects (:func:`calibrate_threshold`): the
``quantile`` (default 0.975, for each of the two tests) of the distances of out-of-fold spectra - spectra of objects the
fold's model did not see - whose class the fold's model does know. So about 5 % of new
objects of known materials are called unknown, and a material never trained on mostly is.
"""

from __future__ import annotations

import numpy as np

__all__ = ["OpenSet", "calibrate_threshold", "relative_residual"]

#: Quantile of the held-out known-class distances (and residuals) used as thresholds.
DEFAULT_QUANTILE = 0.975


def relative_residual(Z: np.ndarray, components: np.ndarray, projection: np.ndarray):
    """``|z - H^T A z| / |z|`` per row of chain output ``Z`` (n, m) or one (m,): how much of
    a spectrum the NMF components ``H`` (k, m) cannot express (0 for a model on the bins)."""
    Z = np.asarray(Z, dtype=np.float64)
    R = Z - (Z @ projection.T) @ components
    num = np.sqrt(np.sum(R * R, axis=-1))
    den = np.sqrt(np.sum(Z * Z, axis=-1))
    return num / np.where(den > 1e-12, den, 1.0)


class OpenSet:
    """Distances of standardised features to class means.

    ``means`` (n_classes, k), ``precision`` (k, k) - the inverse pooled covariance -,
    ``threshold`` (squared distance; ``inf`` = nothing is unknown).
    """

    def __init__(
        self,
        means: np.ndarray,
        precision: np.ndarray,
        threshold: float = np.inf,
        residual_threshold: float = np.inf,
    ):
        self.means = np.asarray(means, dtype=np.float64)
        self.precision = np.asarray(precision, dtype=np.float64)
        self.threshold = float(threshold)
        #: largest relative NMF reconstruction residual of a known spectrum (see
        #: :func:`relative_residual`): what the NMF components cannot express is new too
        self.residual_threshold = float(residual_threshold)
        k = self.means.shape[1]
        if self.precision.shape != (k, k):
            raise ValueError("open-set precision does not match the class means.")
        # d(x, c) = (x - m_c)^T P (x - m_c) = x'Px - 2 m_c'P x + m_c'P m_c
        self._PM = self.means @ self.precision  # (n_classes, k)
        self._mPm = np.einsum("ck,ck->c", self._PM, self.means)

    @classmethod
    def fit(cls, F: np.ndarray, y: np.ndarray, n_classes: int) -> OpenSet:
        """Class means and shrunk pooled covariance of features ``F`` (n, k), labels ``y``
        (n,) in ``0..n_classes-1`` (a class without spectra gets an unreachable mean)."""
        from sklearn.covariance import ledoit_wolf

        F = np.asarray(F, dtype=np.float64)
        k = F.shape[1]
        means = np.full((n_classes, k), 1e6)
        resid = []
        for c in range(n_classes):
            rows = F[y == c]
            if rows.shape[0]:
                means[c] = rows.mean(axis=0)
                resid.append(rows - means[c])
        R = np.concatenate(resid) if resid else F - F.mean(axis=0)
        cov, _shrink = ledoit_wolf(R, assume_centered=True)
        cov += 1e-6 * np.eye(k) * max(float(np.trace(cov)) / k, 1e-12)
        return cls(means, np.linalg.inv(cov))

    def distances(self, F: np.ndarray) -> np.ndarray:
        """Squared distances (n, n_classes) of features ``F`` (n, k) to each class mean."""
        F = np.asarray(F, dtype=np.float64)
        if F.ndim == 1:
            F = F[None, :]
        xPx = np.einsum("nk,kj,nj->n", F, self.precision, F)
        return np.maximum(xPx[:, None] - 2.0 * F @ self._PM.T + self._mPm[None, :], 0.0)

    def nearest(self, F: np.ndarray) -> np.ndarray:
        """Squared distance (n,) to the nearest class mean."""
        return self.distances(F).min(axis=1)

    def unknown(self, F: np.ndarray) -> np.ndarray:
        """True (n,) where a spectrum is farther than the threshold from every class."""
        return self.nearest(F) > self.threshold

    def one(self, f: np.ndarray) -> float:
        """Squared distance to the nearest class mean of one feature vector (k,)."""
        d = self.precision @ f
        return float(max(0.0, (f @ d) + (self._mPm - 2.0 * (self.means @ d)).min()))


def calibrate_threshold(distances: np.ndarray, quantile: float = DEFAULT_QUANTILE) -> float:
    """The threshold from held-out known-class squared distances (see the module
    docstring); ``inf`` when there are none."""
    d = np.asarray(distances, dtype=np.float64)
    d = d[np.isfinite(d)]
    if d.size < 5:
        return float("inf")
    return float(np.quantile(d, float(quantile)))
