"""``train(on_fit=...)`` reports the CV curve points and Table I rows as they are known,
so a screen can show them before the training ends."""

from __future__ import annotations

from spectrogui.core.model import TrainingConfig, train
from spectrogui.core.model.synthetic import make_sim_dataset


def test_curve_points_and_table_rows_are_reported_before_train_returns_and_match_it():
    data = make_sim_dataset(
        240, classes=["kiwi/real", "banana/real", "lemon/fake"], trials_per_class=3, seed=2
    )
    events = []
    config = TrainingConfig(
        models=("logistic", "linear_svm"),
        components=(2, 4),
        folds=2,
        split="trial",
        measure_latency=False,
        n_jobs=1,
    )
    result = train(data, config, on_fit=lambda kind, info: events.append((kind, dict(info))))
    kinds = [k for k, _i in events]
    assert set(kinds) == {"cv", "row"}
    assert kinds.index("row") > max(i for i, k in enumerate(kinds) if k == "cv")  # CV first
    last = {}  # the latest report of each curve point is the final one
    for kind, info in events:
        if kind == "cv":
            last[(info["model"], info["components"])] = info["accuracy"]
    assert last == {(m, k): acc for m, c in result.curves.items() for k, acc in c.items()}
    rows = [info["row"] for kind, info in events if kind == "row"]
    assert [r.model for r in rows] == [r.model for r in result.table]
    assert [r.test_accuracy for r in rows] == [r.test_accuracy for r in result.table]
