"""Model files carry the SpectroGUI version that wrote them, and `spectrogui info` shows it."""

from __future__ import annotations

import json

import pytest

from spectrogui import __version__
from spectrogui.cli import main
from spectrogui.core.model import TrainingConfig, load_model, save_model, train
from spectrogui.core.model.synthetic import make_sim_dataset


@pytest.fixture(scope="module")
def model_path(tmp_path_factory):
    ds = make_sim_dataset(
        640,
        classes=["kiwi/real", "kiwi/fake"],
        trials_per_class=3,
        seed=1,
        integration_time_ms=0.2,
    )
    cfg = TrainingConfig(
        components=(3,), folds=2, models=("logistic",), grids={"logistic": {"C": [1.0]}}
    )
    model = train(ds, cfg).models["logistic"]
    return save_model(model, tmp_path_factory.mktemp("model") / "kiwi.sgmodel")


def test_a_saved_model_remembers_the_version_that_wrote_it(model_path):
    assert load_model(model_path).app_version == __version__


def test_info_prints_a_model_files_version_classes_and_metrics(model_path, capsys):
    assert main(["info", str(model_path)]) == 0
    out = capsys.readouterr().out
    assert f"model file format 1, SpectroGUI {__version__}" in out
    assert "2 classes, 3 NMF components" in out and "test_accuracy" in out


def test_info_json_of_a_model(model_path, capsys):
    assert main(["info", str(model_path), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["kind"] == "model" and doc["app_version"] == __version__
    assert doc["classes"] == ["kiwi/real", "kiwi/fake"]
    assert doc["model_id"] == load_model(model_path).model_id


def test_a_damaged_model_file_is_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.sgmodel"
    bad.write_bytes(b"SGMODEL1\nnot really")
    assert main(["info", str(bad)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("spectrogui info: ") and "checksum mismatch" in err
    assert "Traceback" not in err
