"""``spectrogui evaluate`` (in-process) on the session's trained model: output, JSON keys, bad
models. The command runs as a process in tests/test_train_command.py."""

from __future__ import annotations

import json

import numpy as np
import pytest

from spectrogui.core.model import save_model
from tests.test_train_command import one_clear_line, write_csv


@pytest.fixture(scope="module")
def model_file(tmp_path_factory, four_estimators):
    """The session's RBF SVM (tests/conftest.py), saved to a file."""
    _, res = four_estimators
    return save_model(res.models["rbf_svm"], tmp_path_factory.mktemp("m") / "rbf.sgmodel")


def test_evaluate_prints_scores_confusion_and_filter_accuracy(model_file, tmp_path, run_cli):
    data = write_csv(tmp_path / "test.csv", seed=5)
    res = run_cli("evaluate", model_file, data, "--group-column", "trial")
    assert res.returncode == 0, res.stderr
    assert "accuracy:" in res.stdout and "macro-F1:" in res.stdout
    assert "kiwi/fake" in res.stdout  # confusion rows are named
    assert "Bayes filter decision accuracy" in res.stdout
    res = run_cli("evaluate", model_file, data, "--group-column", "trial", "--json")
    out = json.loads(res.stdout.strip().splitlines()[-1])
    assert {"accuracy", "macro_f1", "n", "sequence_accuracy"} <= set(out)
    assert out["n"] == 480 and 0.8 < out["accuracy"] <= 1.0
    assert np.asarray(out["confusion"]).sum() == 480


def test_evaluate_refuses_tampered_and_foreign_models(model_file, tmp_path, run_cli):
    data = write_csv(tmp_path / "d.csv", seed=6)
    raw = bytearray(model_file.read_bytes())
    raw[-200] ^= 0x01
    bad = tmp_path / "bad.sgmodel"
    bad.write_bytes(bytes(raw))
    line = one_clear_line(run_cli("evaluate", bad, data), "evaluate")
    assert "bad.sgmodel" in line
    line = one_clear_line(run_cli("evaluate", data, data), "evaluate")
    assert "not a SpectroGUI model" in line
    nolabel = tmp_path / "nolabel.csv"
    nolabel.write_text("450,500,550\n0.1,0.2,0.3\n")
    assert "no label column" in one_clear_line(run_cli("evaluate", model_file, nolabel), "evaluate")
