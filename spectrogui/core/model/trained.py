"""A trained classifier: chain + NMF projection + standardisation + estimator + calibration.

Everything is plain arrays and JSON-able settings (see :mod:`.model_file`), evaluated with
NumPy: ``reflectance -> chain -> features w = A z (NMF coordinates) -> (w - mean) / scale ->
decision scores D -> softmax(a D + b)``.
"""

from __future__ import annotations

import hashlib
import json
from typing import Any

import numpy as np

from spectrogui.core.model.chain import Chain
from spectrogui.core.model.estimators import MODEL_NAMES, Decision, Softmax

__all__ = ["TrainedModel", "content_hash", "row_hashes"]


def row_hashes(X: np.ndarray) -> np.ndarray:
    """A 64-bit hash (int64) of every row of ``X`` (n, m), to recognise spectra again."""
    X = np.ascontiguousarray(np.asarray(X, dtype=np.float64))
    out = np.empty(X.shape[0], dtype=np.int64)
    for i, row in enumerate(X):
        out[i] = np.frombuffer(hashlib.blake2b(row.tobytes(), digest_size=8).digest(), np.int64)[0]
    return out


def content_hash(arrays: dict[str, np.ndarray], meta: dict[str, Any]) -> str:
    """SHA-256 (hex) over every array (name, dtype, shape, bytes) and the canonical JSON of
    ``meta``: a model's identity and its file's integrity checksum."""
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())
    h.update(json.dumps(meta, sort_keys=True, separators=(",", ":"), allow_nan=False).encode())
    return h.hexdigest()


class TrainedModel:
    """A classifier of reflectance spectra into :attr:`classes`.

    Attributes
    ----------
    classes : list of str - class ids, the column order of :meth:`predict_proba`.
    wavelengths : ndarray (n_wl,) nm - the grid spectra must be on.
    model_id : str - content hash (changes with any parameter).
    name : str - e.g. ``"RBF SVM, 10 NMF components"``.
    estimator : str - ``"logistic"``, ``"linear_svm"``, ``"rbf_svm"`` or ``"mlp"``.
    params : dict - the estimator's hyperparameters.
    n_components : int
    metrics : dict - accuracies etc. from training.
    settings : dict - training settings (split, folds, seed, grids, ...).
    data_sha256 : str - fingerprint of the training data.
    taxonomy : dict - ``{"names": {id: display name}, "colours": {id: "#rrggbb"}}``.
    app_version : str or None - SpectroGUI version that wrote the model file it was loaded
        from (None for a model trained in this run, or a file from before versions were
        stored).
    """

    def __init__(
        self,
        *,
        classes: list[str],
        chain: Chain,
        components: np.ndarray,
        projection: np.ndarray,
        scaler_mean: np.ndarray,
        scaler_scale: np.ndarray,
        estimator: str,
        params: dict[str, Any],
        estimator_arrays: dict[str, np.ndarray],
        calibration: Softmax,
        metrics: dict | None = None,
        settings: dict | None = None,
        data_sha256: str = "",
        taxonomy: dict | None = None,
        name: str | None = None,
        openset=None,
        class_prior: np.ndarray | None = None,
        temper: float = 1.0,
        train_rows: np.ndarray | None = None,
    ) -> None:
        self.classes = list(classes)
        self.chain = chain
        self.app_version: str | None = None
        self.components = np.asarray(components, dtype=np.float64)
        self.projection = np.asarray(projection, dtype=np.float64)
        self.scaler_mean = np.asarray(scaler_mean, dtype=np.float64)
        self.scaler_scale = np.asarray(scaler_scale, dtype=np.float64)
        self.estimator = estimator
        self.params = dict(params)
        self.estimator_arrays = {k: np.asarray(v) for k, v in estimator_arrays.items()}
        self.calibration = calibration
        self.metrics = dict(metrics or {})
        self.settings = dict(settings or {})
        self.data_sha256 = data_sha256
        self.taxonomy = taxonomy if taxonomy is not None else _taxonomy_info(self.classes)
        k = self.components.shape[0]
        if (
            self.projection.shape != self.components.shape
            or self.components.shape[1] != chain.n_out
            or self.scaler_mean.shape != (k,)
            or self.scaler_scale.shape != (k,)
        ):
            raise ValueError("model arrays have inconsistent shapes (chain, NMF, scaler).")
        if self.calibration.b.shape != (len(self.classes),):
            raise ValueError("calibration does not match the classes.")
        self.decision = Decision(estimator, self.estimator_arrays, len(self.classes))
        if self.decision.n_features != k:
            raise ValueError(
                f"estimator expects {self.decision.n_features} features but the NMF gives {k}."
            )
        direct = np.array_equal(self.components, np.eye(chain.n_out))
        self.name = name or (
            f"{MODEL_NAMES.get(estimator, estimator)} on {chain.n_out} bins"
            if direct
            else f"{MODEL_NAMES.get(estimator, estimator)}, {k} NMF components"
        )
        #: :class:`~.openset.OpenSet` (None in models from before the open set).
        self.openset = openset
        if openset is not None and openset.means.shape != (len(self.classes), k):
            raise ValueError("open-set means do not match the classes and features.")
        prior = np.ones(len(self.classes)) if class_prior is None else class_prior
        self.class_prior = np.asarray(prior, dtype=np.float64)
        if self.class_prior.shape != (len(self.classes),) or not np.all(self.class_prior > 0):
            raise ValueError("class prior must be positive, one value per class.")
        #: Bayes filter evidence exponent fitted on held-out trials (:mod:`.bayes`).
        self.temper = float(temper)
        #: Sorted 64-bit hashes of the training split's spectra (:func:`row_hashes`).
        self.train_rows = (
            np.zeros(0, np.int64) if train_rows is None else np.asarray(train_rows, np.int64)
        )
        self._model_id: str | None = None

    # -- identity ---------------------------------------------------------------------------
    @property
    def n_components(self) -> int:
        """Number of NMF components."""
        return int(self.components.shape[0])

    @property
    def wavelengths(self) -> np.ndarray:
        """Input grid in nm."""
        return self.chain.wavelengths

    def arrays(self) -> dict[str, np.ndarray]:
        """Every array of the model, by name (what the model file stores)."""
        out = dict(self.chain.to_arrays())
        out.update(
            {
                "nmf_components": self.components,
                "nmf_projection": self.projection,
                "scaler_mean": self.scaler_mean,
                "scaler_scale": self.scaler_scale,
                "calibration_b": self.calibration.b,
            }
        )
        out.update({f"est_{k}": v for k, v in self.estimator_arrays.items()})
        out["class_prior"] = self.class_prior
        out["train_rows"] = self.train_rows
        if self.openset is not None:
            out["openset_means"] = self.openset.means
            out["openset_precision"] = self.openset.precision
        return out

    def meta(self) -> dict[str, Any]:
        """Every JSON setting of the model (what the model file stores)."""
        return {
            "classes": self.classes,
            "chain": self.chain.config.to_dict(),
            "estimator": self.estimator,
            "params": _jsonable(self.params),
            "calibration_a": self.calibration.a,
            "metrics": _jsonable(self.metrics),
            "settings": _jsonable(self.settings),
            "data_sha256": self.data_sha256,
            "taxonomy": self.taxonomy,
            "name": self.name,
            "temper": self.temper,
            "openset_threshold": None
            if self.openset is None or not np.isfinite(self.openset.threshold)
            else self.openset.threshold,
            "openset_residual": None
            if self.openset is None or not np.isfinite(self.openset.residual_threshold)
            else self.openset.residual_threshold,
        }

    @property
    def model_id(self) -> str:
        """Content hash (first 16 hex digits of SHA-256 over arrays and settings)."""
        if self._model_id is None:
            self._model_id = content_hash(self.arrays(), self.meta())[:16]
        return self._model_id

    # -- inference --------------------------------------------------------------------------
    def features(self, X: np.ndarray) -> np.ndarray:
        """Standardised NMF features (n, k) of reflectance ``X`` (n, n_wl)."""
        Z = self.chain.transform(X)
        F = Z @ self.projection.T
        return (F - self.scaler_mean) / self.scaler_scale

    def decision_scores(self, X: np.ndarray) -> np.ndarray:
        """Uncalibrated scores (n, n_classes)."""
        return self.decision(self.features(X))

    def predict_proba(self, X: np.ndarray) -> np.ndarray:
        """Class probabilities (n, n_classes) of reflectance spectra ``X`` (n, n_wl) (or one
        (n_wl,) spectrum -> (1, n_classes)); rows sum to 1."""
        X = np.asarray(X, dtype=np.float64)
        if X.ndim == 1:
            X = X[None, :]
        return self.calibration(self.decision_scores(X))

    def unknown(self, X: np.ndarray) -> np.ndarray:
        """True (n,) for spectra unlike anything in training (all False without an open
        set)."""
        X = np.asarray(X, dtype=np.float64)
        if X.ndim == 1:
            X = X[None, :]
        if self.openset is None:
            return np.zeros(X.shape[0], dtype=bool)
        from spectrogui.core.model.openset import relative_residual

        Z = self.chain.transform(X)
        F = (Z @ self.projection.T - self.scaler_mean) / self.scaler_scale
        res = relative_residual(Z, self.components, self.projection)
        return self.openset.unknown(F) | (res > self.openset.residual_threshold)

    def predict(self, X: np.ndarray) -> np.ndarray:
        """Class ids (n,) of the most probable class."""
        P = self.predict_proba(X)
        return np.asarray(self.classes, dtype=object)[P.argmax(axis=1)].astype(str)

    def live_classifier(self):
        """A :class:`~.live.LiveClassifier` (fast single-spectrum path) of this model."""
        from spectrogui.core.model.live_classifier import LiveClassifier

        return LiveClassifier(self)

    def display_name(self, class_id: str) -> str:
        """The taxonomy's name of a class (the id itself if unknown)."""
        return self.taxonomy.get("names", {}).get(class_id, class_id)

    def colour(self, class_id: str) -> str:
        """``"#rrggbb"`` of a class (grey if unknown)."""
        return self.taxonomy.get("colours", {}).get(class_id, "#808080")

    def __repr__(self) -> str:
        return f"TrainedModel({self.name!r}, {len(self.classes)} classes, id {self.model_id})"


def _taxonomy_info(classes: list[str]) -> dict:
    from spectrogui.core.taxonomy.classes import default_taxonomy

    tax = default_taxonomy()
    return {
        "source": "default",
        "names": {c: tax.display_name(c) for c in classes},
        "colours": {c: tax.colour(c) for c in classes},
    }


def _jsonable(obj: Any) -> Any:
    """Plain JSON types (tuples -> lists, NumPy scalars -> numbers, NaN -> None)."""
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        return v if np.isfinite(v) else None
    return obj
