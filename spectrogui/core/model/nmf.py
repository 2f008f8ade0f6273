"""Non-negative matrix factorisation: fitting components, and projecting new spectra.

``X (n, m) ~= W (n, k) @ H (k, m)`` with ``W, H >= 0``. :func:`fit_nmf` learns the
components ``H`` with HALS (hierarchical alternating least squares, Cichocki & Phan 2009)
on a compressed copy of the data: ``X`` is replaced by its projection on its top ``r``
right singular vectors (``r = k + 20``, which holds all but noise of spectra), so each
iteration costs ``O(n r k)`` instead of ``O(n m k)``; :class:`Compressed` is built once per
training set and shared by every ``k``.

A trained model's features are the *ridge least-squares* coordinates of a spectrum on the
components (:func:`ls_projection`: one fixed matrix ``A = (H H^T + r I)^-1 H``, linear, so
the live path folds it with the chain; coordinates may come out slightly negative).
:class:`NNLSProjector` is the alternative with the components fixed: the exact
non-negative least-squares solution ``argmin_{w >= 0} |x - H^T w|``, which is unique (``H``
has full rank), so the batched path used in training and the single-spectrum live path give
the same features. Batched: unconstrained solution where it is non-negative, else HALS sweeps
to find the active set, an exact solve per active set and a KKT check; single: the same
checks with a cache of the last active set, Lawson-Hanson as the fallback.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

import numpy as np

__all__ = ["Compressed", "fit_nmf", "ls_projection", "NNLSProjector", "nnls_gram"]

_EPS = 1e-12


class Compressed:
    """A data matrix ``X (n, m) >= 0`` and its rank-``r`` compression for NMF fitting.

    ``V (m, r)``: top right singular vectors; ``Y = X V (n, r)``. ``X ~= Y V^T``.
    ``max_rows``: keep a random subset of at most this many rows (seeded).
    """

    def __init__(
        self, X: np.ndarray, rank: int = 40, *, max_rows: int | None = None, seed: int = 0
    ) -> None:
        X = np.ascontiguousarray(X, dtype=np.float64)
        if max_rows is not None and X.shape[0] > max_rows:
            # the components of thousands of near-duplicate spectra are learnt as well from
            # a random subset of them, at a fraction of the cost
            rows = np.sort(
                np.random.default_rng(seed).choice(X.shape[0], int(max_rows), replace=False)
            )
            X = X[rows]
        self.X = X
        n, m = X.shape
        r = int(min(rank, m, n))
        gram = X.T @ X
        vals, vecs = np.linalg.eigh(gram)
        self.V = np.ascontiguousarray(vecs[:, ::-1][:, :r])
        self.Y = X @ self.V
        self.norm2 = float(np.einsum("ij,ij->", X, X))

    @property
    def shape(self) -> tuple[int, int]:
        return self.X.shape


def _init(X: np.ndarray, k: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """NNDSVDa initialisation (scikit-learn's), deterministic."""
    try:
        from sklearn.decomposition._nmf import _initialize_nmf

        W, H = _initialize_nmf(X, k, init="nndsvda", random_state=seed)
    except Exception:  # pragma: no cover - private API moved
        rng = np.random.default_rng(seed)
        avg = np.sqrt(X.mean() / k)
        W = avg * rng.random((X.shape[0], k))
        H = avg * rng.random((k, X.shape[1]))
    return np.asarray(W, dtype=np.float64), np.asarray(H, dtype=np.float64)


def _init_compressed(comp: Compressed, k: int) -> tuple[np.ndarray, np.ndarray]:
    """NNDSVDa initialisation (as :func:`_init`) from the compression's exact top singular
    vectors: ``X V = U S`` (``V`` are eigenvectors of ``X^T X``), so no randomized SVD of
    ``X`` is needed. NNDSVD does not depend on the singular vectors' signs."""
    X, V, Y = comp.X, comp.V, comp.Y
    S = np.sqrt(np.einsum("ij,ij->j", Y[:, :k], Y[:, :k]))
    U = Y[:, :k] / np.maximum(S, _EPS)
    Vt = V[:, :k].T
    W = np.zeros((X.shape[0], k))
    H = np.zeros((k, X.shape[1]))
    W[:, 0] = np.sqrt(S[0]) * np.abs(U[:, 0])
    H[0] = np.sqrt(S[0]) * np.abs(Vt[0])
    for j in range(1, k):
        x, y = U[:, j], Vt[j]
        x_p, y_p = np.maximum(x, 0), np.maximum(y, 0)
        x_n, y_n = np.maximum(-x, 0), np.maximum(-y, 0)
        xp, yp, xn, yn = (float(np.linalg.norm(a)) for a in (x_p, y_p, x_n, y_n))
        m_p, m_n = xp * yp, xn * yn
        if m_p > m_n:
            u, v, sigma = x_p / max(xp, _EPS), y_p / max(yp, _EPS), m_p
        else:
            u, v, sigma = x_n / max(xn, _EPS), y_n / max(yn, _EPS), m_n
        lbd = np.sqrt(S[j] * sigma)
        W[:, j] = lbd * u
        H[j] = lbd * v
    avg = X.mean()
    W[W < 1e-6] = avg
    H[H < 1e-6] = avg
    return W, H


def fit_nmf(
    data: Compressed | np.ndarray,
    k: int,
    *,
    max_iter: int = 200,
    tol: float = 1e-4,
    seed: int = 0,
    cancel: threading.Event | None = None,
    on_cancel: Callable[[], None] | None = None,
) -> np.ndarray:
    """Components ``H (k, m)`` of a non-negative ``X`` (or :class:`Compressed`).

    HALS on the compressed data until the relative change of ``H`` per iteration is below
    ``tol`` or ``max_iter``. Rows of ``H`` are scaled to unit maximum and sorted by their
    mean weight (largest first) so the factorisation is reproducible and comparable.
    ``cancel`` is checked every iteration; when set, ``on_cancel()`` is called (it should
    raise).
    """
    comp = data if isinstance(data, Compressed) else Compressed(data)
    X, V, Y = comp.X, comp.V, comp.Y
    n, m = X.shape
    k = int(k)
    if not 1 <= k <= min(n, m):
        raise ValueError(f"NMF needs 1 <= components <= min(samples, features), got {k}.")
    W, H = _init_compressed(comp, k) if k <= V.shape[1] else _init(X, k, seed)
    # W is kept transposed (k, n): every HALS row update then reads contiguous memory
    Wt = np.ascontiguousarray(np.maximum(W, _EPS).T)
    H = np.maximum(H, _EPS)
    Yt = np.ascontiguousarray(Y.T)
    for it in range(max_iter):
        if cancel is not None and cancel.is_set() and on_cancel is not None:
            on_cancel()
        # W update: needs (X H^T)^T ~= (H V) Y^T
        HXt = (H @ V) @ Yt
        HHt = H @ H.T
        for j in range(k):
            hjj = HHt[j, j]
            if hjj <= 0:
                continue
            Wt[j] += (HXt[j] - HHt[j] @ Wt) / hjj
            np.maximum(Wt[j], _EPS, out=Wt[j])
        # H update: needs W^T X ~= (W^T Y) V^T
        WtX = (Wt @ Y) @ V.T
        WtW = Wt @ Wt.T
        H_old = H.copy()
        for j in range(k):
            wjj = WtW[j, j]
            if wjj <= 0:
                continue
            H[j] += (WtX[j] - WtW[j] @ H) / wjj
            np.maximum(H[j], _EPS, out=H[j])
        delta = np.linalg.norm(H - H_old) / max(np.linalg.norm(H), _EPS)
        if delta < tol and it > 5:
            break
    W = Wt.T
    scale = H.max(axis=1)
    scale[scale <= 0] = 1.0
    H = H / scale[:, None]
    W = W * scale[None, :]
    order = np.argsort(-W.mean(axis=0), kind="stable")
    return np.ascontiguousarray(H[order])


def nnls_gram(
    G: np.ndarray, b: np.ndarray, *, tol: float | None = None, max_iter: int | None = None
) -> np.ndarray:
    """Exact ``argmin_{w >= 0} 0.5 w^T G w - b^T w`` (Lawson-Hanson active set).

    ``G (k, k)`` positive definite (``H H^T``), ``b (k,)`` (``H x``). Returns ``w (k,)``.
    """
    k = b.shape[0]
    if tol is None:
        tol = 1e-12 * max(1.0, float(np.abs(b).max()))
    passive = np.zeros(k, dtype=bool)
    w = np.zeros(k)
    grad = b.copy()
    for _ in range(max_iter or 3 * k + 10):
        cand = np.where(passive, -np.inf, grad)
        j = int(np.argmax(cand))
        if cand[j] <= tol:
            break
        passive[j] = True
        while True:
            idx = np.flatnonzero(passive)
            s = np.zeros(k)
            s[idx] = np.linalg.solve(G[np.ix_(idx, idx)], b[idx])
            if (s[idx] > 0).all():
                w = s
                break
            neg = passive & (s <= 0)
            alpha = float(np.min(w[neg] / (w[neg] - s[neg])))
            w = w + alpha * (s - w)
            passive &= w > _EPS * max(1.0, float(np.abs(w).max()))
            w[~passive] = 0.0
            if not passive.any():
                break
        grad = b - G @ w
    return w


class NNLSProjector:
    """Features ``w >= 0`` of new data under fixed components ``H (k, m)``.

    :meth:`transform` (batch, (n, m) -> (n, k)) and :meth:`transform_one` ((m,) -> (k,),
    live) give the same exact NNLS solution. ``transform_one`` keeps a small cache and
    buffers: use one projector per thread (:meth:`copy`).
    """

    def __init__(self, H: np.ndarray) -> None:
        H = np.ascontiguousarray(H, dtype=np.float64)
        if H.ndim != 2 or H.shape[0] < 1 or not np.isfinite(H).all():
            raise ValueError("NMF components must be a finite (k, m) array.")
        self.H = H
        self.k = H.shape[0]
        self.G = H @ H.T
        try:
            self.Ginv = np.linalg.inv(self.G)
        except np.linalg.LinAlgError:
            raise ValueError("NMF components are linearly dependent.") from None
        self._cache: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}
        self._last: bytes | None = None
        self._b = np.empty(self.k)
        self._w = np.empty(self.k)

    def copy(self) -> NNLSProjector:
        """A projector on the same components with its own cache and buffers."""
        return NNLSProjector(self.H)

    def _tol(self, b: np.ndarray) -> float:
        return 1e-9 * max(1.0, float(np.abs(b).max()))

    def _kkt_ok(self, w: np.ndarray, b: np.ndarray, passive: np.ndarray) -> bool:
        if (w[passive] <= 0).any():
            return False
        if passive.all():
            return True
        grad = b - self.G @ w  # must be <= 0 (up to tol) on the active set
        return bool((grad[~passive] <= self._tol(b)).all())

    def _solve_passive(self, key: bytes, passive: np.ndarray, b: np.ndarray) -> np.ndarray:
        entry = self._cache.get(key)
        if entry is None:
            idx = np.flatnonzero(passive)
            entry = (idx, np.linalg.inv(self.G[np.ix_(idx, idx)]))
            if len(self._cache) > 256:
                self._cache.clear()
            self._cache[key] = entry
        idx, inv = entry
        w = np.zeros(self.k)
        w[idx] = inv @ b[idx]
        return w

    def transform_one(self, x: np.ndarray) -> np.ndarray:
        """Features (k,) of one input row (m,) (a new array)."""
        b = np.dot(self.H, x, out=self._b)
        w = self.Ginv @ b
        if (w > 0).all():
            return w
        if self._last is not None:
            passive = np.frombuffer(self._last, dtype=bool)
            w = self._solve_passive(self._last, passive, b)
            if self._kkt_ok(w, b, passive):
                return w
        w = nnls_gram(self.G, b.copy())
        passive = w > 0
        key = passive.tobytes()
        w2 = self._solve_passive(key, passive, b) if passive.any() else w
        self._last = key
        return w2 if self._kkt_ok(w2, b, passive) else w

    def transform(self, X: np.ndarray, *, sweeps: int = 60) -> np.ndarray:
        """Features (n, k) of input rows ``X`` (n, m)."""
        X = np.asarray(X, dtype=np.float64)
        B = X @ self.H.T
        W = B @ self.Ginv.T
        bad = np.flatnonzero((W <= 0).any(axis=1))
        if bad.size == 0:
            return W
        Bb = B[bad]
        Wb = np.maximum(W[bad], 0.0)
        G = self.G
        diag = np.diag(G)
        # HALS sweeps to find each row's active set
        for _ in range(sweeps):
            for j in range(self.k):
                Wb[:, j] = np.maximum(0.0, Wb[:, j] + (Bb[:, j] - Wb @ G[:, j]) / diag[j])
        passive_all = Wb > 0
        keys = np.packbits(passive_all, axis=1)
        uniq, inverse = np.unique(keys, axis=0, return_inverse=True)
        inverse = inverse.ravel()
        out = np.zeros_like(Bb)
        for u in range(uniq.shape[0]):
            rows = np.flatnonzero(inverse == u)
            passive = passive_all[rows[0]]
            if not passive.any():
                continue
            idx = np.flatnonzero(passive)
            inv = np.linalg.inv(G[np.ix_(idx, idx)])
            out[np.ix_(rows, idx)] = Bb[np.ix_(rows, idx)] @ inv.T
        # KKT check per row; exact Lawson-Hanson where the sweeps found the wrong set
        tol = 1e-9 * np.maximum(1.0, np.abs(Bb).max(axis=1))
        grad = Bb - out @ G
        ok = ((out > 0) | ~passive_all).all(axis=1) & np.where(
            passive_all, True, grad <= tol[:, None]
        ).all(axis=1)
        for r in np.flatnonzero(~ok):
            w = nnls_gram(G, Bb[r].copy())
            p = w > 0
            if p.any():
                idx = np.flatnonzero(p)
                w2 = np.zeros(self.k)
                w2[idx] = np.linalg.inv(G[np.ix_(idx, idx)]) @ Bb[r, idx]
                if (w2[idx] > 0).all():
                    w = w2
            out[r] = w
        W[bad] = out
        return W


def ls_projection(H: np.ndarray, ridge: float = 1e-4) -> np.ndarray:
    """The linear map ``A (k, m)`` giving features ``w = A x`` of an input row ``x (m,)``:
    ridge-stabilised least-squares coordinates on the components,
    ``A = (H H^T + lambda I)^-1 H`` with ``lambda = ridge * mean(diag(H H^T))``.

    Linear, so it folds into the chain's smoothing matrix and costs one small
    matrix-vector product live; training and live inference use the same ``A``.
    """
    H = np.asarray(H, dtype=np.float64)
    G = H @ H.T
    lam = float(ridge) * float(np.mean(np.diag(G)))
    return np.ascontiguousarray(np.linalg.solve(G + lam * np.eye(G.shape[0]), H))
