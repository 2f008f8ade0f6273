"""The classifiers (the paper's four on NMF features; PLS-DA and SNV+logistic on the chain's
bins), their grids, the plain baselines, and their decision functions as arrays.

Training fits scikit-learn estimators (:func:`make_estimator`); a fitted one is then
*compiled* (:func:`compile_estimator`) into plain arrays - the model file stores those, and
:class:`Decision` evaluates them with NumPy only (batch and one spectrum), so loading a model
never unpickles anything and live inference has no scikit-learn dispatch overhead.

Decision scores ``D (n, n_classes)`` per estimator:

* ``logistic``, ``linear_svm``, ``snv_logistic``, ``plsda``: ``Z @ coef.T + intercept``
  (binary: ``[0, d]``);
* ``rbf_svm``: the one-vs-one decisions of libsvm turned into per-class scores
  ``votes + sum_conf / (3 (|sum_conf| + 1))`` (scikit-learn's ovr transform; argmax is the
  OvO vote winner);
* ``mlp``: the output-layer logits (ReLU hidden layers).

Probabilities come from :class:`Softmax` calibration fitted on out-of-fold scores
(temperature scaling ``softmax(a D)``; the argmax stays the estimator's decision).
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

__all__ = [
    "MODELS",
    "MODEL_NAMES",
    "DIRECT_MODELS",
    "NMF_MODELS",
    "BASELINES",
    "default_grids",
    "param_list",
    "make_estimator",
    "fit_quietly",
    "compile_estimator",
    "Decision",
    "Softmax",
]

#: Estimator keys in Table I order, with display names.
try:  # scipy's CSR kernel without the sparse-matrix dispatch (a few us per live spectrum)
    from scipy.sparse._sparsetools import csr_matvec as _csr_matvec
except ImportError:  # pragma: no cover
    _csr_matvec = None

MODEL_NAMES = {
    "logistic": "Logistic",
    "linear_svm": "Linear SVM",
    "rbf_svm": "RBF SVM",
    "mlp": "MLP",
    "plsda": "PLS-DA",
    "snv_logistic": "SNV+Logistic",
}
MODELS = tuple(MODEL_NAMES)
#: Models on the chain's bins themselves (no NMF): ``{model: preprocessing}``.
DIRECT_MODELS = {"plsda": "mean", "snv_logistic": "snv"}
#: Models on NMF features (the paper's four).
NMF_MODELS = tuple(m for m in MODELS if m not in DIRECT_MODELS)
#: The plain baselines every Table I run measures on its split: ``{name: (model,
#: preprocessing, NMF components or 0 = none, params)}``.
BASELINES = {
    "nmf10_rbf_svm": ("rbf_svm", "mean", 10, {"C": 1.0, "gamma": 0.1}),
    "snv_logistic": ("snv_logistic", "snv", 0, {"C": 1.0}),
    "plsda": ("plsda", "mean", 0, {"n_components": 10}),
}


def default_grids() -> dict[str, dict[str, list]]:
    """Hyperparameter grids per estimator (on standardised NMF features; the direct models
    on the chain's standardised bins). Every baseline's configuration is in its model's
    grid, so model selection can always choose it. ``class_weight`` "balanced" weighs the
    classes equally (SLURP is 45:1 imbalanced); None = as many as the spectra."""
    return {
        "logistic": {"C": [0.1, 1.0, 10.0, 100.0], "class_weight": [None, "balanced"]},
        "linear_svm": {"C": [0.01, 0.1, 1.0, 10.0], "class_weight": [None, "balanced"]},
        "rbf_svm": {
            "C": [1.0, 10.0, 100.0, 1000.0],
            "gamma": [0.03, 0.1, 0.3],
            "class_weight": [None, "balanced"],
        },
        "mlp": {"hidden_layer_sizes": [[64], [128], [64, 64]]},
        "plsda": {"n_components": [5, 10, 20]},
        "snv_logistic": {"C": [0.1, 1.0, 10.0], "class_weight": [None, "balanced"]},
    }


def param_list(grid: dict[str, list]) -> list[dict[str, Any]]:
    """Every combination of a grid, in a fixed order."""
    out: list[dict[str, Any]] = [{}]
    for key in sorted(grid):
        values = grid[key]
        if not isinstance(values, (list, tuple)) or not values:
            raise ValueError(f"grid values for {key!r} must be a non-empty list.")
        out = [{**p, key: v} for p in out for v in values]
    return out


def _class_weight(params: dict[str, Any]) -> str | None:
    cw = params.get("class_weight")
    if cw not in (None, "balanced"):
        raise ValueError(f"class_weight must be None or 'balanced', got {cw!r}.")
    return cw


def make_estimator(model: str, params: dict[str, Any], seed: int = 0):
    """An unfitted scikit-learn estimator for ``model`` with ``params``."""
    if model in ("logistic", "snv_logistic"):
        from sklearn.linear_model import LogisticRegression

        return LogisticRegression(
            C=float(params.get("C", 1.0)),
            max_iter=300,
            tol=1e-3,
            class_weight=_class_weight(params),
        )
    if model == "plsda":
        return PLSDA(int(params.get("n_components", 10)))
    if model == "linear_svm":
        from sklearn.svm import LinearSVC

        return LinearSVC(
            C=float(params.get("C", 1.0)),
            dual=False,
            max_iter=2000,
            tol=1e-4,
            class_weight=_class_weight(params),
        )
    if model == "rbf_svm":
        from sklearn.svm import SVC

        return SVC(
            C=float(params.get("C", 1.0)),
            gamma=float(params.get("gamma", 0.1)),
            kernel="rbf",
            decision_function_shape="ovo",
            cache_size=500,
            tol=1e-3,
            class_weight=_class_weight(params),
        )
    if model == "mlp":
        from sklearn.neural_network import MLPClassifier

        layers = tuple(int(v) for v in params.get("hidden_layer_sizes", (64,)))
        # 40 epochs: the default sweep's MLP fits hold the GIL (per-batch Python work) and
        # were a third of its CPU time at 80; on the 10,443-spectrum bench 40 costs 0.05
        # points of the MLP's test accuracy (bench/training.py). A grid may set max_iter.
        return MLPClassifier(
            hidden_layer_sizes=layers,
            alpha=float(params.get("alpha", 1e-4)),
            max_iter=int(params.get("max_iter", 40)),
            batch_size=512,
            learning_rate_init=5e-3,
            tol=1e-4,
            n_iter_no_change=5,
            random_state=seed,
        )
    raise ValueError(f"unknown model {model!r}; choose from {', '.join(MODELS)}.")


def fit_quietly(est, X: np.ndarray, y: np.ndarray, *, guard: bool = True):
    """``est.fit(X, y)`` without convergence warnings (iteration limits are deliberate).

    ``guard=False`` skips the (process-wide, not thread-safe) ``catch_warnings``: for
    worker threads whose caller already silences the warnings around them.
    """
    from sklearn.exceptions import ConvergenceWarning

    if not guard:
        return est.fit(X, y)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        warnings.simplefilter("ignore", UserWarning)
        est.fit(X, y)
    return est


# ----------------------------------------------------------------------------- compiled
def compile_estimator(model: str, est, n_classes: int) -> dict[str, np.ndarray]:
    """The arrays of a fitted estimator (class order = ``est.classes_``, which must be
    ``0..n_classes-1``)."""
    if model == "plsda" and n_classes == 2:  # one score column, as the binary logistic's
        W, b = np.asarray(est.coef_, float), np.asarray(est.intercept_, float)
        return {"coef": (W[1] - W[0])[None, :], "intercept": np.array([b[1] - b[0]])}
    if model in ("logistic", "linear_svm", "snv_logistic", "plsda"):
        return {
            "coef": np.asarray(est.coef_, float),
            "intercept": np.asarray(np.atleast_1d(est.intercept_), float),
        }
    if model == "rbf_svm":
        n_sv = np.asarray(est.n_support_, np.int64)
        return {
            "support_vectors": np.asarray(est.support_vectors_, float),
            "dual_coef": np.asarray(est._dual_coef_, float),
            "intercept": np.asarray(est._intercept_, float),
            "n_support": n_sv,
            "gamma": np.array([float(est._gamma)]),
        }
    if model == "mlp":
        out: dict[str, np.ndarray] = {}
        for i, (w, b) in enumerate(zip(est.coefs_, est.intercepts_)):
            out[f"W{i}"] = np.asarray(w, float)
            out[f"b{i}"] = np.asarray(b, float)
        out["n_layers"] = np.array([len(est.coefs_)])
        return out
    raise ValueError(f"unknown model {model!r}")


LINEAR_MODELS = ("logistic", "linear_svm", "snv_logistic", "plsda")


class PLSDA:
    """PLS discriminant analysis: PLS regression of the one-hot classes on the features,
    the class of largest predicted value wins. Linear, so it compiles to ``coef`` and
    ``intercept`` like the logistic model (``decision = Z @ coef.T + intercept``)."""

    def __init__(self, n_components: int = 10) -> None:
        self.n_components = int(n_components)

    def fit(self, X: np.ndarray, y: np.ndarray) -> PLSDA:
        """Fit on features ``X`` (n, d) and integer labels ``y`` (n,)."""
        from sklearn.cross_decomposition import PLSRegression

        self.classes_ = np.unique(y)
        Y = (y[:, None] == self.classes_[None, :]).astype(np.float64)
        k = max(1, min(self.n_components, X.shape[1], X.shape[0] - 1))
        pls = PLSRegression(n_components=k, scale=False).fit(X, Y)
        W = np.asarray(pls.coef_, float)  # (n_classes, d) in scikit-learn >= 1.3
        if W.shape[0] != Y.shape[1]:
            W = W.T
        self.coef_ = W
        self.intercept_ = np.asarray(pls.predict(np.zeros((1, X.shape[1])))[0], float)
        return self

    def decision_function(self, X: np.ndarray) -> np.ndarray:
        """Predicted one-hot values (n, n_classes)."""
        return X @ self.coef_.T + self.intercept_

    def predict(self, X: np.ndarray) -> np.ndarray:
        """Class labels (n,)."""
        return self.classes_[self.decision_function(X).argmax(axis=1)]


class Decision:
    """Decision scores of a compiled estimator (see the module docstring)."""

    def __init__(self, model: str, arrays: dict[str, np.ndarray], n_classes: int) -> None:
        self.model = model
        self.k = int(n_classes)
        a = {key: np.asarray(v) for key, v in arrays.items()}
        self.arrays = a
        if model in LINEAR_MODELS:
            self.coef = np.ascontiguousarray(a["coef"], float)
            self.intercept = np.ascontiguousarray(a["intercept"], float)
            self.binary = self.coef.shape[0] == 1
            if self.coef.shape[0] != (1 if self.k == 2 else self.k) or self.intercept.shape != (
                self.coef.shape[0],
            ):
                raise ValueError("linear model arrays have the wrong shapes.")
            self.n_features = self.coef.shape[1]
        elif model == "rbf_svm":
            sv = np.ascontiguousarray(a["support_vectors"], float)
            dual = np.ascontiguousarray(a["dual_coef"], float)
            nsv = np.asarray(a["n_support"], np.int64)
            self.gamma = float(np.asarray(a["gamma"]).ravel()[0])
            n_pairs = self.k * (self.k - 1) // 2
            inter = np.asarray(a["intercept"], float).ravel()
            if (
                nsv.shape != (self.k,)
                or nsv.sum() != sv.shape[0]
                or dual.shape != (self.k - 1, sv.shape[0])
                or inter.shape != (n_pairs,)
            ):
                raise ValueError("RBF SVM arrays have the wrong shapes.")
            self.sv = sv
            self.sv_sq = np.einsum("ij,ij->i", sv, sv)
            self.dual = dual
            self.inter = inter
            self.nsv = nsv
            k = self.k
            ii, jj = np.triu_indices(k, 1)
            self.pi, self.pj = ii.astype(np.int64), jj.astype(np.int64)
            # Pair matrix P (n_pairs, n_SV): decision of pair (i, j) = P[p] . K + inter[p].
            # libsvm layout: SV s of class c holds in dual row r its coefficient for the
            # pair of c with class r (r < c) or r + 1 (r >= c).
            pair_id = np.zeros((k, k), dtype=np.int64)
            pair_id[ii, jj] = np.arange(ii.size)
            cls = np.repeat(np.arange(k), nsv)
            cols = np.arange(sv.shape[0])
            rows_l, cols_l, vals_l = [], [], []
            for r in range(k - 1):
                other = np.where(r < cls, r, r + 1)
                rows_l.append(pair_id[np.minimum(cls, other), np.maximum(cls, other)])
                cols_l.append(cols)
                vals_l.append(dual[r])
            from scipy.sparse import csr_matrix

            self.P = csr_matrix(
                (np.concatenate(vals_l), (np.concatenate(rows_l), np.concatenate(cols_l))),
                shape=(ii.size, sv.shape[0]),
            )
            E = np.zeros((k, ii.size))
            E[ii, np.arange(ii.size)] = 1.0
            E[jj, np.arange(ii.size)] = -1.0
            self.E = E
            self._votes_j = np.bincount(jj, minlength=k).astype(np.float64)
            self._two = np.empty((ii.size, 2))
            self._pos = np.empty(ii.size, dtype=bool)
            self.n_features = sv.shape[1]
        elif model == "mlp":
            n = int(np.asarray(a["n_layers"]).ravel()[0])
            self.W = [np.ascontiguousarray(a[f"W{i}"], float) for i in range(n)]
            self.b = [np.ascontiguousarray(a[f"b{i}"], float) for i in range(n)]
            for w, b in zip(self.W, self.b):
                if w.ndim != 2 or b.shape != (w.shape[1],):
                    raise ValueError("MLP arrays have the wrong shapes.")
            for w1, w2 in zip(self.W, self.W[1:]):
                if w1.shape[1] != w2.shape[0]:
                    raise ValueError("MLP layer sizes do not chain.")
            if self.W[-1].shape[1] != (1 if self.k == 2 else self.k):
                raise ValueError("MLP output layer does not match the classes.")
            self.n_features = self.W[0].shape[0]
        else:
            raise ValueError(f"unknown model {model!r}")

    def __call__(self, Z: np.ndarray) -> np.ndarray:
        """Scores (n, n_classes) of standardised features ``Z`` (n, n_features)."""
        Z = np.asarray(Z, dtype=np.float64)
        if self.model in LINEAR_MODELS:
            d = Z @ self.coef.T + self.intercept
            return np.hstack([np.zeros_like(d), d]) if self.binary else d
        if self.model == "mlp":
            h = Z
            for w, b in zip(self.W[:-1], self.b[:-1]):
                h = np.maximum(h @ w + b, 0.0)
            d = h @ self.W[-1] + self.b[-1]
            return np.hstack([np.zeros_like(d), d]) if d.shape[1] == 1 else d
        # rbf
        d2 = self.sv_sq[None, :] - 2.0 * (Z @ self.sv.T) + np.einsum("ij,ij->i", Z, Z)[:, None]
        K = np.exp(-self.gamma * np.maximum(d2, 0.0))
        dec = np.asarray(self.P @ K.T).T + self.inter  # (n, n_pairs)
        # libsvm's sign: a positive decision votes for the first class of the pair
        win = np.where(dec > 0, self.pi[None, :], self.pj[None, :])
        votes = np.zeros((Z.shape[0], self.k))
        np.add.at(votes, (np.repeat(np.arange(Z.shape[0]), win.shape[1]), win.ravel()), 1.0)
        conf = dec @ self.E.T
        return votes + conf / (3.0 * (np.abs(conf) + 1.0))

    def _pairs(self, kvec: np.ndarray) -> np.ndarray:
        """OvO decisions (n_pairs,) from kernel values against every support vector."""
        if _csr_matvec is None:  # pragma: no cover - scipy moved its kernels
            return self.P @ kvec + self.inter
        out = self.inter.copy()  # csr_matvec adds P @ kvec into out
        P = self.P
        _csr_matvec(P.shape[0], P.shape[1], P.indptr, P.indices, P.data, kvec, out)
        return out

    def _ovr(self, dec: np.ndarray) -> np.ndarray:
        # votes = (wins as second class) + E @ [dec > 0]; confidences = E @ dec: one product
        two = self._two
        two[:, 0] = dec
        np.greater(dec, 0.0, out=self._pos)
        two[:, 1] = self._pos
        R = self.E @ two
        conf = R[:, 0]
        return self._votes_j + R[:, 1] + conf / (3.0 * (np.abs(conf) + 1.0))

    def one(self, z: np.ndarray) -> np.ndarray:
        """Scores (n_classes,) of one standardised feature vector (n_features,)."""
        if self.model == "rbf_svm":
            d2 = self.sv_sq - 2.0 * (self.sv @ z) + float(z @ z)
            np.maximum(d2, 0.0, out=d2)
            d2 *= -self.gamma
            np.exp(d2, out=d2)
            return self._ovr(self._pairs(d2))
        return self(z[None, :])[0]


class Softmax:
    """Calibrated probabilities ``softmax(a * D + b)`` from decision scores ``D``.

    ``a`` (scalar > 0) and ``b`` (n_classes,) minimise the log loss on out-of-fold scores
    (:meth:`fit`), with a small L2 penalty on ``b``.
    """

    def __init__(self, a: float = 1.0, b: np.ndarray | None = None, n_classes: int = 2) -> None:
        self.a = float(a)
        self.b = np.zeros(n_classes) if b is None else np.asarray(b, dtype=np.float64)

    @classmethod
    def fit(cls, D: np.ndarray, y: np.ndarray, n_classes: int, *, bias: bool = False) -> Softmax:
        """Fit on scores ``D`` (n, n_classes) and integer labels ``y`` (n,).

        ``bias=False`` (the default) fits the temperature ``a`` only (``b = 0``), so the
        most probable class is always the estimator's own decision: one decision rule from
        model selection to Table I and the live view. ``bias=True`` also fits per-class
        offsets (which can change the winner)."""
        from scipy.optimize import minimize

        D = np.asarray(D, dtype=np.float64)
        y = np.asarray(y, dtype=np.int64)
        n = D.shape[0]
        Y = np.zeros((n, n_classes))
        Y[np.arange(n), y] = 1.0
        scale = float(np.std(D)) or 1.0

        def loss(theta):
            la, b = theta[0], theta[1:]
            a = np.exp(la) / scale
            S = a * D + b
            S -= S.max(axis=1, keepdims=True)
            lse = np.log(np.exp(S).sum(axis=1))
            P = np.exp(S - lse[:, None])
            nll = float((lse - (S * Y).sum(axis=1)).mean()) + 1e-3 * float(b @ b)
            G = (P - Y) / n
            ga = float((G * D).sum()) * a
            gb = G.sum(axis=0) + 2e-3 * b if bias else np.zeros(n_classes)
            return nll, np.r_[ga, gb]

        theta0 = np.r_[np.log(1.0), np.zeros(n_classes)]
        res = minimize(loss, theta0, jac=True, method="L-BFGS-B", options={"maxiter": 200})
        return cls(float(np.exp(res.x[0]) / scale), res.x[1:], n_classes)

    def __call__(self, D: np.ndarray) -> np.ndarray:
        """Probabilities (n, n_classes), rows sum to 1."""
        S = self.a * np.asarray(D, dtype=np.float64) + self.b
        S -= S.max(axis=-1, keepdims=True)
        np.exp(S, out=S)
        S /= S.sum(axis=-1, keepdims=True)
        return S
