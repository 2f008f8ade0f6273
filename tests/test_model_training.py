"""Training on simulated spectra of all 32 classes: accuracy, the filter, splits, cancel."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from spectrogui.core.model import (
    BayesFilter,
    TrainingCancelled,
    TrainingConfig,
    TrainingError,
    evaluate,
    train,
)
from spectrogui.core.model.splits import cv_folds, folds_are_grouped, split_indices
from spectrogui.core.model.synthetic import make_sim_dataset

NOISY = dict(integration_time_ms=0.1, min_coupling=0.03)


@pytest.fixture(scope="module")
def rbf_result():
    ds = make_sim_dataset(1920, trials_per_class=4, seed=3, **NOISY)
    cfg = TrainingConfig(
        models=("rbf_svm", "logistic"),
        components=(6, 10),
        folds=3,
        grids={"rbf_svm": {"C": [10.0], "gamma": [0.1]}, "logistic": {"C": [1.0]}},
    )
    return ds, train(ds, cfg)


def test_rbf_svm_beats_chance_by_far_and_filter_improves(rbf_result):
    ds, res = rbf_result
    assert len(res.classes) == 32
    rbf = res.models["rbf_svm"]
    held_out = make_sim_dataset(960, trials_per_class=2, seed=9, **NOISY)
    ev = evaluate(rbf, held_out)
    assert ev.accuracy > 0.6  # chance is 1/32
    seq = ev.sequence_accuracy
    assert seq is not None and len(seq) == 10
    # one spectrum: the filter's decision is the likelihood's argmax (training prior out)
    labels = np.array([rbf.classes.index(c) for c in held_out.y])
    like = rbf.predict_proba(held_out.X) / rbf.class_prior
    assert seq[0] == pytest.approx(np.mean(like.argmax(axis=1) == labels))
    assert abs(seq[0] - ev.accuracy) < 0.02  # balanced data: nearly the classifier's own
    assert seq[9] > seq[0] + 0.03
    assert seq[4] >= seq[0]


def test_result_tables_and_curves(rbf_result):
    ds, res = rbf_result
    assert {r.model for r in res.table} == {"rbf_svm", "logistic"}
    assert set(res.curves["rbf_svm"]) == {6, 10}
    assert res.best in res.table
    assert res.confusion.shape == (32, 32) and res.confusion.sum() == res.n_test
    assert res.n_train + res.n_test == len(ds)
    text = res.format_table()
    assert "RBF SVM" in text and "Logistic" in text
    assert all(r.size_bytes > 1000 for r in res.table)
    d = res.to_dict()
    assert d["split"] == "trial" and d["best"]["model"] == res.best.model


def test_live_classifier_equals_predict_proba(rbf_result):
    ds, res = rbf_result
    for model in res.models.values():
        live = model.live_classifier()
        assert live.classes == model.classes and live.model_id == model.model_id
        X = ds.X[::37]
        batch = model.predict_proba(X)
        one = np.array([live.predict_proba_one(x) for x in X])
        np.testing.assert_allclose(one, batch, atol=1e-9, rtol=0)
        np.testing.assert_allclose(one.sum(axis=1), 1.0)
        x = ds.X[5].copy()
        x[model.chain.usable[[3, 4, 500]]] = np.nan  # pixels masked by another calibration
        np.testing.assert_allclose(
            live.predict_proba_one(x), model.predict_proba(x)[0], atol=1e-9, rtol=0
        )


def test_live_classifier_from_counts(rbf_result):
    from spectrogui.core.model.synthetic import sim_calibration

    ds, res = rbf_result
    counts = make_sim_dataset(
        64, classes=["kiwi/fake", "lemon/real"], trials_per_class=1, seed=5, counts=True, **NOISY
    )
    cal, _ = sim_calibration(integration_time_ms=NOISY["integration_time_ms"], seed=5)
    live = res.model.live_classifier()
    p = live.predict_proba_counts(counts.X[-1], cal)
    np.testing.assert_allclose(
        p, res.model.predict_proba(cal.reflectance(counts.X[-1]))[0], atol=1e-9
    )


def test_trial_split_never_puts_a_trial_on_both_sides():
    ds = make_sim_dataset(1280, trials_per_class=5, seed=1)
    index = {c: i for i, c in enumerate(ds.classes)}
    y = np.array([index[c] for c in ds.y])
    tr, te = split_indices(y, ds.groups, "trial", 0.2, seed=4)
    assert set(ds.groups[tr]).isdisjoint(ds.groups[te])
    assert len(te) > 0.1 * len(ds)
    for a, v in cv_folds(y[tr], ds.groups[tr], "trial", 3, 0):
        assert set(ds.groups[tr][a]).isdisjoint(ds.groups[tr][v])
    tr2, te2 = split_indices(y, ds.groups, "spectrum", 0.2, seed=4)
    assert not set(ds.groups[tr2]).isdisjoint(ds.groups[te2])  # the paper's protocol mixes


def test_two_trials_per_class_train_with_single_spectrum_cv_and_a_grouped_test():
    """A plan of 2 trials per class (the user guide's day) leaves one training trial per
    class after the trial test split: CV by trial would train folds on one class, so model
    selection uses single spectra, says so, and the test is still on held-out trials."""
    ds = make_sim_dataset(800, classes=["kiwi/real", "kiwi/fake"], trials_per_class=2, seed=2)
    cfg = TrainingConfig(
        models=("logistic",), components=(4,), folds=3, split="trial", measure_latency=False
    )
    res = train(ds, cfg)
    assert res.split == "trial"
    assert any("model selection by single spectra" in n for n in res.notes)
    assert res.table[0].test_accuracy > 0.9
    # thresholds set on neighbours of training spectra would call a new trial of a known
    # class unknown: without held-out trials the model has no unknown outcome
    new_trials = make_sim_dataset(200, classes=["kiwi/real"], trials_per_class=2, seed=7)
    live = res.model.live_classifier()
    unknown = [live.predict_proba_one(x) is not None and live.last_unknown for x in new_trials.X]
    assert not any(unknown)


def test_cancel_stops_training_promptly():
    """Cancelled at its first progress report, a sweep of minutes ends after a small part of
    its work (measured as the progress it reported, not in seconds)."""
    ds = make_sim_dataset(1280, trials_per_class=4, seed=2)
    cancel = threading.Event()
    seen = []

    def progress(frac, msg):
        seen.append(frac)
        if frac > 0:
            cancel.set()

    with pytest.raises(TrainingCancelled):
        train(
            ds,
            TrainingConfig(components=tuple(range(2, 21)), folds=5),
            progress=progress,
            cancel=cancel,
        )
    assert seen and all(0.0 <= f <= 1.0 for f in seen)
    assert max(seen) < 0.2, seen  # the cells already running finish; no new ones start


def test_bad_training_data_is_refused_clearly():
    ds = make_sim_dataset(64, classes=["kiwi/real"], trials_per_class=2, seed=0)
    with pytest.raises(TrainingError, match="two classes"):
        train(ds, TrainingConfig(models=("logistic",), components=(2,), folds=2))
    ds = make_sim_dataset(64, classes=["kiwi/real", "kiwi/fake"], trials_per_class=1, seed=0)
    with pytest.raises(TrainingError, match="only one trial"):
        train(ds, TrainingConfig(models=("logistic",), components=(2,), folds=2))
    with pytest.raises(TrainingError, match="unknown model"):
        train(ds, TrainingConfig(models=("forest",), components=(2,)))


def test_bayes_filter_floor_decision_and_reset():
    f = BayesFilter(3, floor=0.01, kappa=0.99, max_samples=10)
    assert np.allclose(f.belief, 1 / 3) and f.decision is None and not f.decided
    f.update([0.0, 1.0, 0.0])  # a confident wrong spectrum cannot zero the others
    assert (f.belief > 0).all() and not f.decided
    while not f.decided:
        f.update([0.7, 0.2, 0.1])
    assert f.decision == 0 and f.n_updates < 10  # decided at kappa, before max_samples
    assert f.belief.max() >= 0.99
    f = BayesFilter(3, floor=0.01, kappa=0.9, max_samples=5)
    assert f.n_updates == 0 and f.decision is None
    for _ in range(5):
        f.update([0.4, 0.35, 0.25])
    assert f.decided and f.decision == 0  # after max_samples even below kappa
    with pytest.raises(ValueError):
        f.update([0.5, 0.5])


def test_balanced_classes_search_class_weight_none_only_imbalanced_ones_both():
    """On classes of equal size "balanced" weights are all 1: the same fits twice, left out
    of the search; when one class has far more spectra both are candidates."""
    import re

    def candidates(ds) -> int:
        cfg = TrainingConfig(
            models=("logistic",),
            components=(4,),
            folds=2,
            split="spectrum",
            measure_latency=False,
            search="exhaustive",
        )
        note = next(n for n in train(ds, cfg).notes if n.startswith("search:"))
        return int(re.search(r"fits in (\d+) x", note).group(1))

    classes = ["kiwi/real", "kiwi/fake"]
    even = make_sim_dataset(400, classes=classes, trials_per_class=2, seed=3)
    uneven_rows = np.concatenate(
        [np.flatnonzero(even.y == "kiwi/real"), np.flatnonzero(even.y == "kiwi/fake")[:40]]
    )
    uneven = even.subset(uneven_rows)
    assert candidates(even) == 4  # C in 0.1..100
    assert candidates(uneven) == 8  # x class_weight None, balanced


def test_a_class_with_one_training_object_keeps_the_cv_grouped():
    """Folds may train without a class whose only object they hold out (how held-out objects
    of unseen classes calibrate "unknown", as on SLURP where 8 of 11 materials have one
    container); only folds that would train on a single class fall back to spectra."""
    y = np.repeat([0, 1, 2], 60)
    groups = np.repeat(["a1", "a2", "a3", "b1", "b2", "c1"], [20, 20, 20, 30, 30, 60])
    folds = cv_folds(y, groups, "object", 3, seed=0)
    assert folds_are_grouped(folds, groups)
    two = np.repeat([0, 1], 40)  # one object each: every grouped fold trains on one class
    folds = cv_folds(two, np.repeat(["a", "b"], 40), "object", 3, seed=0)
    assert not folds_are_grouped(folds, np.repeat(["a", "b"], 40))
    assert all(np.unique(two[a]).size == 2 for a, _v in folds)
