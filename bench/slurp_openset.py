"""Open-set scores on SLURP, one container material left out at a time (issue 14).

The protocol of ``tests/test_honest_classification.py``'s left-out test: Silicone, Wood,
Styrofoam and Acrylic, every 2nd spectrum, one material left out, a trial split of the
others (test 0.2, ``--seed``), 3 trial folds inside the training part, the default chain,
NMF(6), logistic regression. Every score's threshold is a quantile (0.975, 0.95, 0.9) of
its out-of-fold values on held-out trials of known classes (as in ``build()``): either one
threshold on the distance to the nearest class ("global") or one per class, from that
class's own held-out trials ("per-class"). ``OR ...`` rows call a spectrum unknown when
any of their scores does (each at its own global threshold).

Spaces: F = standardised NMF features, Z = chain output (mean-normalised bins), R = raw
reflectance of the finite pixels, B = the chain without normalisation (what the mean
normalisation divides away: brightness), FR = F plus log mean reflectance.

Prints per score and left-out material: the unknown fraction of the left-out material, the
unknown rate of the known test trials, and the AUROC of the score (left-out spectra vs
known test spectra: whether *any* threshold could separate them).

Measured (seeds 0-3): no score or OR of scores is above 0.5 for three of the four
materials at a known unknown rate below 0.3 on more than 2 of the 4 seeds. Styrofoam sits
inside the known classes in every space (AUROC 0.03-0.73); Wood (2 trials) is separable
only in F, and only on some splits (AUROC 0.3-0.9), hardly in the raw spaces (0.06-0.16
Mahalanobis, 0.6-0.74 kNN); Silicone and Acrylic are well separated in the raw spaces
(AUROC 0.9-1.0), and called unknown once the quantile is 0.9 rather than 0.975.

Run: ``PYTHONPATH=. python bench/slurp_openset.py --cache /tmp/slurp4.npz [--seed 0]``
(about 15 s after the first run, which loads SLURP).
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

MATERIALS = ["Silicone", "Wood", "Styrofoam", "Acrylic"]
Q = 0.975


def load(cache: str | None):
    if cache and os.path.exists(cache):
        d = np.load(cache, allow_pickle=True)
        return d["X"], d["wl"], d["y"], d["g"]
    from spectrogui.core.model import load_slurp

    here = os.path.dirname(os.path.abspath(__file__))
    root = os.path.join(here, "..", "..", "shared", "data", "slurp")
    if not os.path.isdir(root):
        root = "/work/shared/data/slurp"
    ds = load_slurp(root)
    keep = np.isin(ds.y, MATERIALS)
    ds = ds.subset(np.flatnonzero(keep)[::2])
    out = ds.X, ds.wavelengths, ds.y, ds.groups
    if cache:
        np.savez(cache, X=out[0], wl=out[1], y=out[2], g=out[3])
    return out


def auroc(neg: np.ndarray, pos: np.ndarray) -> float:
    """P(score of a left-out spectrum > score of a known one), ties half."""
    from scipy.stats import rankdata

    s = np.concatenate([neg, pos])
    r = rankdata(s)
    n0, n1 = neg.size, pos.size
    return float((r[n0:].sum() - n1 * (n1 + 1) / 2) / (n0 * n1))


# ----------------------------------------------------------------------------- scorers
# Each scorer: fit(S (n, m) spectra in its space, y (n,), K, ctx) -> self;
# per_class(S) -> (n, n_fit_classes) scores, larger = farther from that class.
def _pca(S, pcs):
    mu = S.mean(axis=0)
    _u, _s, vt = np.linalg.svd(S - mu, full_matrices=False)
    return mu, vt[:pcs]


class Maha:
    """Mahalanobis to each class mean; ``pooled`` or per-class Ledoit-Wolf covariance,
    optionally in a PCA (``pcs``) of the space."""

    def __init__(self, pooled=False, pcs=None):
        self.pooled, self.pcs = pooled, pcs
        self.name = f"{'pooled' if pooled else 'class'} Mahalanobis" + (
            "" if pcs is None else f" PCA{pcs}"
        )

    def _x(self, S):
        return S if self.pcs is None else (S - self.mu) @ self.V.T

    def fit(self, S, y, K, ctx):
        from sklearn.covariance import ledoit_wolf

        if self.pcs is not None:
            self.mu, self.V = _pca(S, self.pcs)
        X = self._x(S)
        cs = np.unique(y)
        self.m = [X[y == c].mean(axis=0) for c in cs]
        if self.pooled:
            R = np.concatenate([X[y == c] - m for c, m in zip(cs, self.m)])
            cov, _ = ledoit_wolf(R, assume_centered=True)
            covs = [cov] * len(cs)
        else:
            covs = [ledoit_wolf(X[y == c] - m, assume_centered=True)[0] for c, m in zip(cs, self.m)]
        k = X.shape[1]
        self.P = [np.linalg.inv(c + 1e-6 * np.eye(k) * np.trace(c) / k) for c in covs]
        return self

    def per_class(self, S):
        X = self._x(S)
        return np.stack(
            [np.einsum("nk,kj,nj->n", X - m, P, X - m) for m, P in zip(self.m, self.P)], axis=1
        )


class Residual:
    name = "NMF relative residual"
    space = "Z"

    def fit(self, S, y, K, ctx):
        self.H, self.A = ctx["H"], ctx["A"]
        self.nc = np.unique(y).size
        return self

    def per_class(self, S):
        from spectrogui.core.model.openset import relative_residual

        r = relative_residual(S, self.H, self.A)
        return np.repeat(r[:, None], self.nc, axis=1)


class Simca:
    """Per class a PCA (``a`` components): Q (squared residual off the subspace) and T2
    (Hotelling on the scores), each over the class's 0.95 quantile on its own training
    spectra; per-class score max(Q/Qlim, T2/T2lim) (``mode="max"``) or Q/Qlim (``"q"``)."""

    def __init__(self, a=4, mode="max"):
        self.a, self.mode = a, mode
        self.name = f"SIMCA a={a} {mode}"

    def fit(self, S, y, K, ctx):
        self.models = []
        for c in np.unique(y):
            R = S[y == c]
            mu = R.mean(axis=0)
            _u, s, vt = np.linalg.svd(R - mu, full_matrices=False)
            a = min(self.a, vt.shape[0] - 1)
            V, lam = vt[:a], (s[:a] ** 2) / max(R.shape[0] - 1, 1)
            q, t2 = self._qt(R, mu, V, lam)
            self.models.append((mu, V, lam, np.quantile(q, 0.95), np.quantile(t2, 0.95)))
        return self

    @staticmethod
    def _qt(X, mu, V, lam):
        D = X - mu
        T = D @ V.T
        return np.sum(D * D, axis=1) - np.sum(T * T, axis=1), np.sum(T * T / lam, axis=1)

    def per_class(self, S):
        out = []
        for mu, V, lam, ql, tl in self.models:
            q, t2 = self._qt(S, mu, V, lam)
            out.append(np.maximum(q / ql, t2 / tl) if self.mode == "max" else q / ql)
        return np.stack(out, axis=1)


class Knn:
    """Mean distance to the ``k`` nearest training spectra of each class, over that class's
    median distance of a spectrum to the nearest spectra of the class's *other* trials."""

    def __init__(self, k=5, pcs=None):
        self.k, self.pcs = k, pcs
        self.name = f"kNN ratio k={k}" + ("" if pcs is None else f" PCA{pcs}")

    def _x(self, S):
        return S if self.pcs is None else (S - self.mu) @ self.V.T

    def fit(self, S, y, K, ctx):
        from sklearn.neighbors import NearestNeighbors

        if self.pcs is not None:
            self.mu, self.V = _pca(S, self.pcs)
        X, g = self._x(S), ctx["g_fit"]
        self.nn, self.scale = [], []
        for c in np.unique(y):
            R, gc = X[y == c], g[y == c]
            d = []
            for t in np.unique(gc):
                o = gc != t
                if o.sum() >= self.k:
                    nn_o = NearestNeighbors(n_neighbors=self.k).fit(R[o])
                    d.append(nn_o.kneighbors(R[~o][::5])[0].mean(axis=1))
            self.nn.append(NearestNeighbors(n_neighbors=min(self.k, R.shape[0])).fit(R))
            self.scale.append(np.median(np.concatenate(d)) if d else 1.0)
        return self

    def per_class(self, S):
        X = self._x(S)
        return np.stack(
            [nn.kneighbors(X)[0].mean(axis=1) / s for nn, s in zip(self.nn, self.scale)], axis=1
        )


# (space, scorer): F = standardised NMF features, Z = chain output, R = raw reflectance of
# the finite pixels (what the chain's normalisation divides away: brightness)
SCORERS = [
    ("F", lambda: Maha(pooled=True)),
    ("Z", Residual),
    ("F", lambda: Maha()),
    ("Z", lambda: Maha(pooled=True, pcs=10)),
    ("Z", lambda: Maha(pcs=10)),
    ("Z", lambda: Simca(4)),
    ("Z", lambda: Simca(8)),
    ("Z", lambda: Simca(4, "q")),
    ("Z", lambda: Knn(1)),
    ("F", lambda: Knn(5)),
    ("R", lambda: Maha(pcs=10)),
    ("R", lambda: Simca(4)),
    ("R", lambda: Knn(5, pcs=10)),
    ("FR", lambda: Maha()),
    ("B", lambda: Maha(pcs=10)),
    ("B", lambda: Maha(pooled=True, pcs=10)),
    ("B", lambda: Simca(4)),
]
#: OR of several scores' tests (each at its own threshold): names of SCORERS rows
COMBOS = {
    "OR pooled[F]+resid (current)": ["pooled Mahalanobis [F]", "NMF relative residual [Z]"],
    "OR class[F]+classPCA10[B]": ["class Mahalanobis [F]", "class Mahalanobis PCA10 [B]"],
    "OR class[F]+classPCA10[B]+resid": [
        "class Mahalanobis [F]",
        "class Mahalanobis PCA10 [B]",
        "NMF relative residual [Z]",
    ],
    "OR pooled[F]+resid+classPCA10[B]": [
        "pooled Mahalanobis [F]",
        "NMF relative residual [Z]",
        "class Mahalanobis PCA10 [B]",
    ],
    "OR kNN5[F]+kNN5 PCA10[R]": ["kNN ratio k=5 [F]", "kNN ratio k=5 PCA10 [R]"],
}
QUANTILES = (0.975, 0.95, 0.9)


# ----------------------------------------------------------------------------- protocol
def run(X, wl, y_str, g, left, seed=0, k=6):
    """Per scorer: left-out unknown fraction, known test unknown rate, AUROC, for global
    (nearest class) and per-class thresholds at each of :data:`QUANTILES`."""
    from spectrogui.core.model.chain import ChainConfig
    from spectrogui.core.model.estimators import fit_quietly, make_estimator
    from spectrogui.core.model.nmf import Compressed, fit_nmf, ls_projection
    from spectrogui.core.model.splits import cv_folds, split_indices

    finite = np.all(np.isfinite(X), axis=0)
    known = y_str != left
    Xk, yk_str, gk = X[known], y_str[known], g[known]
    classes = sorted(set(yk_str.tolist()))
    K = len(classes)
    yk = np.array([classes.index(c) for c in yk_str])
    tr, te = split_indices(yk, gk, "trial", 0.2, seed)
    chain = ChainConfig().fit(Xk[tr], wl)
    Zk, ZL = chain.transform(Xk), chain.transform(X[~known])
    from dataclasses import replace

    raw = replace(ChainConfig(), normalise="none").fit(Xk[tr], wl)
    Bk, BL = raw.transform(Xk), raw.transform(X[~known])
    Rk, RL = Xk[:, finite], X[~known][:, finite]
    ytr, gtr = yk[tr], gk[tr]

    def nmf(Zfit):
        H = fit_nmf(Compressed(np.maximum(Zfit, 0.0), rank=31, max_rows=4000, seed=0), k, seed=0)
        return H, ls_projection(H)

    def spaces(rows_Z, rows_R, A, mu, sd, rows_B):
        F = (rows_Z @ A.T - mu) / sd
        lr = np.log(np.maximum(rows_R.mean(axis=1, keepdims=True), 1e-3))
        return {"F": F, "Z": rows_Z, "R": rows_R, "FR": np.hstack([F, lr]), "B": rows_B}

    folds = cv_folds(ytr, gtr, "trial", 3, seed)
    scorers = [(sp, s()) for sp, s in SCORERS]
    oof = [[] for _ in scorers]  # (per-class scores of known held-out rows, their label)
    for a, v in folds:
        a_rows, v_rows = tr[a], tr[v]
        H, A = nmf(Zk[a_rows])
        Fa = Zk[a_rows] @ A.T
        mu, sd = Fa.mean(axis=0), Fa.std(axis=0) + 1e-12
        Sa = spaces(Zk[a_rows], Rk[a_rows], A, mu, sd, Bk[a_rows])
        Sv = spaces(Zk[v_rows], Rk[v_rows], A, mu, sd, Bk[v_rows])
        ctx = {"H": H, "A": A, "g_fit": gtr[a]}
        present = np.unique(ytr[a])
        keep = np.isin(ytr[v], present)
        lab = np.searchsorted(present, ytr[v][keep])
        for i, (sp, s) in enumerate(scorers):
            s.fit(Sa[sp], ytr[a], K, ctx)
            D = s.per_class(Sv[sp][keep])
            full = np.full((D.shape[0], K), np.inf)  # columns of the classes the fold knew
            full[:, present] = D
            oof[i].append((full, present[lab]))
    H, A = nmf(Zk[tr])
    F = Zk[tr] @ A.T
    mu, sd = F.mean(axis=0), F.std(axis=0) + 1e-12
    ctx = {"H": H, "A": A, "g_fit": gtr}
    Str = spaces(Zk[tr], Rk[tr], A, mu, sd, Bk[tr])
    Ste = spaces(Zk[te], Rk[te], A, mu, sd, Bk[te])
    SL = spaces(ZL, RL, A, mu, sd, BL)
    est = fit_quietly(make_estimator("logistic", {}, 0), Str["F"], ytr, guard=False)
    acc = float(np.mean(est.predict(Ste["F"]) == yk[te]))
    rows = {}
    for i, (sp, s) in enumerate(scorers):
        s.fit(Str[sp], ytr, K, ctx)
        Do = np.concatenate([d for d, _ in oof[i]])
        yo = np.concatenate([c for _, c in oof[i]])
        Dte, DL = s.per_class(Ste[sp]), s.per_class(SL[sp])
        r = {"auroc": auroc(Dte.min(axis=1), DL.min(axis=1))}
        r["auroc_pc"] = auroc(_pc_ratio(Dte, Do, yo, K), _pc_ratio(DL, Do, yo, K))
        for q in QUANTILES:
            thr = np.quantile(Do.min(axis=1), q)
            r[("g", q)] = (
                float(np.mean(DL.min(axis=1) > thr)),
                float(np.mean(Dte.min(axis=1) > thr)),
            )
            r[("gm", q)] = (DL.min(axis=1) > thr, Dte.min(axis=1) > thr)
            tc = _pc_thresholds(Do, yo, K, q)
            r[("c", q)] = (
                float(np.mean(np.all(DL > tc, axis=1))),
                float(np.mean(np.all(Dte > tc, axis=1))),
            )
        rows[f"{s.name} [{sp}]"] = r
    for cname, parts in COMBOS.items():
        r = {"auroc": float("nan"), "auroc_pc": float("nan")}
        for q in QUANTILES:
            uL = np.any([rows[p][("gm", q)][0] for p in parts], axis=0)
            ut = np.any([rows[p][("gm", q)][1] for p in parts], axis=0)
            r[("g", q)] = (float(uL.mean()), float(ut.mean()))
            r[("c", q)] = (float("nan"), float("nan"))
        rows[cname] = r
    return acc, rows


def _pc_thresholds(Do, yo, K, q):
    """Per class: the ``q`` quantile of the class's own held-out rows' score to it (inf
    when the class had no held-out rows: then it never rejects)."""
    own = Do[np.arange(yo.size), yo]
    t = np.full(K, np.quantile(own[np.isfinite(own)], q))  # classes without held-out rows
    for c in range(K):
        d = Do[yo == c, c]
        d = d[np.isfinite(d)]
        if d.size >= 5:
            t[c] = np.quantile(d, q)
    return t


def _pc_ratio(D, Do, yo, K):
    """min over classes of score / class's 0.975 threshold (for the per-class AUROC)."""
    t = _pc_thresholds(Do, yo, K, 0.975)
    return np.min(D / t, axis=1)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cache", default=None, help="npz cache of the loaded subset")
    ap.add_argument("--left", nargs="*", default=["Wood", "Styrofoam", "Acrylic", "Silicone"])
    ap.add_argument("--seed", type=int, default=0, help="seed of the trial split and folds")
    args = ap.parse_args(argv)
    X, wl, y, g = load(args.cache)
    res = {}
    for left in args.left:
        res[left] = run(X, wl, y, g, left, seed=args.seed)
        print(
            f"# left out {left}: known test accuracy (logistic, NMF6) {res[left][0]:.3f}",
            flush=True,
        )
    names = list(next(iter(res.values()))[1])
    print("\ncells: left-out unknown / known-test unknown; AUROC nearest-class / per-class-scaled")
    for rule, q in [(r, q) for r in ("g", "c") for q in QUANTILES]:
        label = "global" if rule == "g" else "per-class"
        print(f"\n## {label} threshold, quantile {q}")
        print(
            f"{'score':34s} | " + " | ".join(f"{m[:9]:>9s} unk/kn" for m in args.left) + " | AUROC"
        )
        for name in names:
            cells = [res[m][1][name][(rule, q)] for m in args.left]
            au = " ".join(
                f"{res[m][1][name]['auroc' if rule == 'g' else 'auroc_pc']:.2f}" for m in args.left
            )
            print(f"{name:34s} | " + " | ".join(f"{a:8.2f}/{b:.2f}" for a, b in cells) + f" | {au}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
