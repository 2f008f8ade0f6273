"""The training search: successive halving against the exhaustive grid, the shared RBF
kernel against plain scikit-learn, and the Dask path against the local threads.

Tiny data only: speed is measured in bench/training.py, never here.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from spectrogui.core.model import TrainingConfig, train
from spectrogui.core.model.estimators import make_estimator, param_list
from spectrogui.core.model.sweep import fit_cell, plan_rungs
from spectrogui.core.model.synthetic import make_sim_dataset

NOISY = dict(integration_time_ms=0.1, min_coupling=0.03)


def small_dataset(seed: int = 5):
    """960 noisy spectra of 8 simulated materials (real and fake fruit), 4 trials each."""
    from spectrogui.devices.sim.materials import MATERIALS

    classes = [m.id for m in MATERIALS[:8]]
    return make_sim_dataset(960, trials_per_class=4, classes=classes, seed=seed, **NOISY)


def small_config(**kw) -> TrainingConfig:
    base = dict(
        models=("logistic", "rbf_svm"),
        components=(3, 5, 8),
        folds=3,
        split="trial",
        grids={
            "logistic": {"C": [0.1, 1.0, 10.0]},
            "rbf_svm": {"C": [1.0, 10.0, 100.0], "gamma": [0.03, 0.3]},
        },
        search_max_rows=400,
        halving_min_rows=60,
        measure_latency=False,
        seed=1,
    )
    base.update(kw)
    return TrainingConfig(**base)


def fitted_spectra(result) -> int:
    """Spectra fitted in the whole search, from the result's note ("search: halving, N fits
    in C x F folds x R, ..." per rung: C candidates on R spectra of F folds)."""
    note = next(n for n in result.notes if n.startswith("search:"))
    rungs = re.findall(r"(\d+) x (\d+) folds x (\d+)", note)
    assert rungs, note
    return sum(int(c) * int(f) * int(r) for c, f, r in rungs)


def test_halving_does_fewer_fits_and_its_choice_scores_like_the_exhaustive_grids():
    ds = small_dataset()
    halving = train(ds, small_config(search="halving"))
    exhaustive = train(ds, small_config(search="exhaustive"))
    assert fitted_spectra(halving) < 0.6 * fitted_spectra(exhaustive)
    assert len(halving.classes) == len(exhaustive.classes) >= 4
    # both chose a model that classifies the held-out trials about as well
    assert halving.best.test_accuracy > 0.5
    assert abs(halving.best.test_accuracy - exhaustive.best.test_accuracy) <= 0.05


def test_halving_rungs_grow_to_the_exhaustive_grids_rows_and_folds():
    rungs = plan_rungs("halving", 2000, 5, 32, 3.0)
    assert rungs[-1].rows == 2000 and rungs[-1].folds == 5
    assert [r.rows for r in rungs] == sorted(r.rows for r in rungs)
    assert rungs[0].rows < 2000 / 3 and rungs[0].folds < 5
    assert plan_rungs("exhaustive", 2000, 5, 32, 3.0) == [rungs[-1]]


def test_early_rungs_score_on_as_few_validation_spectra_as_they_fit_and_the_last_on_all():
    from spectrogui.core.model.nmf import Compressed
    from spectrogui.core.model.sweep import run_sweep

    rng = np.random.default_rng(3)
    centres = np.abs(rng.normal(size=(4, 12))) + 0.5
    y = np.repeat(np.arange(4), 300)
    Z = np.abs(centres[y] + 0.3 * rng.normal(size=(y.size, 12)))
    order = rng.permutation(y.size)
    folds = [(np.setdiff1d(order, order[i::3]), np.sort(order[i::3])) for i in range(3)]
    comp = {f: Compressed(Z[a], rank=8, seed=0) for f, (a, _v) in enumerate(folds)}
    found = run_sweep(
        {"mean": Z},
        y,
        folds,
        models=["logistic"],
        plists={"logistic": param_list({"C": [0.1, 1.0, 10.0]})},
        preps=["mean"],
        comps=[2, 3, 4, 5],
        compressed=lambda p, f: comp[f],
        max_rows=600,
        min_rows=60,
        n_jobs=1,
    )
    rungs = found.rungs
    assert len(rungs) >= 2
    for r in rungs[:-1]:
        assert r["validation"] <= r["rows"] + 4  # thinned per class, like the fitting rows
    assert rungs[-1]["validation"] == max(v.size for _a, v in folds)  # every one at the end
    assert found.best["logistic"][3] > 0.9


def test_the_shared_kernel_svm_decides_exactly_as_scikit_learns_rbf_svc():
    rng = np.random.default_rng(0)
    centres = rng.normal(size=(4, 6)) * 2.0
    y = np.repeat(np.arange(4), 60)
    Z = np.abs(centres[y] + rng.normal(size=(y.size, 6)))
    fit_rows, val_rows = np.arange(0, y.size, 2), np.arange(1, y.size, 2)
    params = param_list({"C": [1.0, 100.0], "gamma": [0.1, 1.0]})
    cands = [("rbf_svm", i, p) for i, p in enumerate(params)]
    _H, shared, _n = fit_cell(Z, y, fit_rows, val_rows, 0, None, None, cands, {"shared": True})
    _H, plain, _n = fit_cell(Z, y, fit_rows, val_rows, 0, None, None, cands, {"shared": False})
    assert shared == plain
    # and "plain" is scikit-learn's SVC on the standardised bins
    Fa, Fv = Z[fit_rows], Z[val_rows]
    mu, sd = Fa.mean(axis=0), Fa.std(axis=0)
    est = make_estimator("rbf_svm", params[3]).fit((Fa - mu) / sd, y[fit_rows])
    assert plain[("rbf_svm", 3)] == pytest.approx(
        np.mean(est.predict((Fv - mu) / sd) == y[val_rows])
    )


def test_the_dask_cluster_chooses_the_same_model_as_the_local_threads():
    distributed = pytest.importorskip(
        "distributed", reason="dask[distributed] is not installed (pip install '.[cluster]')"
    )
    ds = small_dataset(seed=8)
    config = small_config()
    local = train(ds, config)
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        seen = []
        remote = train(ds, small_config(cluster=client), progress=lambda f, m: seen.append(m))
    assert any("on 2 workers" in m for m in seen)
    assert remote.best.model == local.best.model
    assert remote.best.components == local.best.components
    assert remote.model.params == local.model.params
    for a, b in zip(local.table, remote.table):
        assert (a.model, a.components, a.cv_accuracy) == (b.model, b.components, b.cv_accuracy)
    assert remote.best.test_accuracy == local.best.test_accuracy


def test_train_with_an_unreachable_cluster_is_one_clear_line_and_writes_no_model(tmp_path, run_cli):
    pytest.importorskip("distributed", reason="dask[distributed] is not installed")
    from tests.test_train_command import one_clear_line, write_csv

    data = write_csv(tmp_path / "d.csv", seed=1)
    out = tmp_path / "m.sgmodel"
    # port 9 (discard) on this machine: nothing listens, the connection is refused
    line = one_clear_line(run_cli("train", data, "--out", out, "--cluster", "127.0.0.1:9"), "train")
    assert "cannot reach the Dask scheduler at tcp://127.0.0.1:9" in line
    assert "--cluster local" in line
    assert not out.exists()


def test_a_failing_cell_ends_the_sweep_only_after_the_other_running_cells_stopped(monkeypatch):
    """A cell's error stops the search, and the cells running beside it have stopped by the
    time it is raised: nothing of theirs (a fit's warning, a result) lands after train()
    has moved on."""
    import threading
    import time

    from spectrogui.core.model import sweep

    started, stopped = threading.Event(), threading.Event()

    def cell(Z, y, fit_rows, val_rows, k, H, compressed, candidates, options, cancel=None):
        if k == 2:  # the failing cell, once the other one is running
            assert started.wait(10)
            raise ValueError("this cell's data is bad")
        started.set()
        while not cancel.is_set():  # a long fit, stopping at its next check
            time.sleep(0.01)
        time.sleep(0.2)  # finishing the fit in progress
        stopped.set()
        raise sweep.SweepCancelled()

    monkeypatch.setattr(sweep, "fit_cell", cell)
    y = np.repeat(np.arange(2), 20)
    folds = [(np.arange(0, 40, 2), np.arange(1, 40, 2))]
    with pytest.raises(ValueError, match="bad"):
        sweep.run_sweep(
            {"mean": np.ones((40, 4))},
            y,
            folds,
            models=["logistic"],
            plists={"logistic": [{}]},
            preps=["mean"],
            comps=[3, 2],
            compressed=lambda p, f: None,
            search="exhaustive",
            n_jobs=2,
        )
    assert stopped.is_set(), "the other cell was still running when the error came out"
