"""``spectrogui evaluate`` on a model trained in-process: output, JSON keys, bad models."""

from __future__ import annotations

import json

import numpy as np
import pytest

from spectrogui.core.model import TrainingConfig, save_model, train
from spectrogui.core.model.synthetic import make_sim_dataset
from tests.test_train_command import CLASSES, cli, one_clear_line, write_csv


@pytest.fixture(scope="module")
def model_file(tmp_path_factory):
    ds = make_sim_dataset(
        480,
        classes=CLASSES,
        trials_per_class=4,
        seed=1,
        wavelengths=np.linspace(420, 1000, 150),
        integration_time_ms=0.3,
    )
    res = train(
        ds,
        TrainingConfig(
            models=("rbf_svm",),
            components=(4,),
            folds=2,
            grids={"rbf_svm": {"C": [10.0], "gamma": [0.1]}},
        ),
    )
    return save_model(res.model, tmp_path_factory.mktemp("m") / "rbf.sgmodel")


def test_evaluate_prints_scores_confusion_and_filter_accuracy(model_file, tmp_path):
    data = write_csv(tmp_path / "test.csv", seed=5)
    res = cli("evaluate", model_file, data, "--group-column", "trial")
    assert res.returncode == 0, res.stderr
    assert "accuracy:" in res.stdout and "macro-F1:" in res.stdout
    assert "kiwi/fake" in res.stdout  # confusion rows are named
    assert "Bayes filter decision accuracy" in res.stdout
    res = cli("evaluate", model_file, data, "--group-column", "trial", "--json")
    out = json.loads(res.stdout.strip().splitlines()[-1])
    assert {"accuracy", "macro_f1", "n", "sequence_accuracy"} <= set(out)
    assert out["n"] == 480 and 0.8 < out["accuracy"] <= 1.0
    assert np.asarray(out["confusion"]).sum() == 480


def test_evaluate_refuses_tampered_and_foreign_models(model_file, tmp_path):
    data = write_csv(tmp_path / "d.csv", seed=6)
    raw = bytearray(model_file.read_bytes())
    raw[-200] ^= 0x01
    bad = tmp_path / "bad.sgmodel"
    bad.write_bytes(bytes(raw))
    line = one_clear_line(cli("evaluate", bad, data), "evaluate")
    assert "bad.sgmodel" in line
    line = one_clear_line(cli("evaluate", data, data), "evaluate")
    assert "not a SpectroGUI model" in line
    nolabel = tmp_path / "nolabel.csv"
    nolabel.write_text("450,500,550\n0.1,0.2,0.3\n")
    assert "no label column" in one_clear_line(cli("evaluate", model_file, nolabel), "evaluate")
