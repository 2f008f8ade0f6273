"""``spectrogui train`` and ``spectrogui evaluate`` end to end, as a user runs them."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from spectrogui.core.model.synthetic import make_sim_dataset, sim_calibration
from spectrogui.core.session import Session
from tests.conftest import CLI_CLASSES, CLI_WAVELENGTHS

ROOT = Path(__file__).resolve().parents[1]
CLASSES = list(CLI_CLASSES)  # the classes of the session-wide trained models
FAST = ["--components", "3-5", "--folds", "3", "--preprocessing", "mean"]


def cli(*args, timeout: float = 300) -> subprocess.CompletedProcess:
    env = {**os.environ, "QT_QPA_PLATFORM": "offscreen"}
    return subprocess.run(
        [sys.executable, "-m", "spectrogui", *map(str, args)],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def one_clear_line(res, command):
    assert res.returncode == 1, (res.stdout, res.stderr)
    assert "Traceback" not in res.stderr
    lines = [ln for ln in res.stderr.strip().splitlines() if ln.strip()]
    assert len(lines) == 1, res.stderr
    assert lines[0].startswith(f"spectrogui {command}: ")
    return lines[0]


def write_csv(path: Path, seed: int, nan_rows: int = 0) -> Path:
    ds = make_sim_dataset(
        480,
        classes=CLASSES,
        trials_per_class=4,
        seed=seed,
        wavelengths=np.linspace(*CLI_WAVELENGTHS),
        integration_time_ms=0.3,
    )
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["label", "trial"] + [f"{x:.3f}" for x in ds.wavelengths])
        for i, (x, y, g) in enumerate(zip(ds.X, ds.y, ds.groups)):
            vals = ["" if (not np.isfinite(v) or i < nan_rows) else f"{v:.5f}" for v in x]
            w.writerow([y, g] + vals)
    return path


def make_session(path: Path, seed: int) -> Path:
    """A recorded-looking session: raw counts, a stored calibration, labelled trials, one
    excluded trial."""
    it = 0.3
    cal, _ = sim_calibration(integration_time_ms=it, seed=seed)
    ds = make_sim_dataset(
        480, classes=CLASSES, trials_per_class=4, seed=seed, counts=True, integration_time_ms=it
    )
    with Session.create(path, metadata={"rig": "sim"}) as s:
        s.register_stream("spectrometer", "spectrum", wavelengths=ds.wavelengths)
        cid = s.add_calibration(cal.to_dict(), t_ns=0)
        seq = 0
        tids = []
        for k, g in enumerate(dict.fromkeys(ds.groups.tolist())):
            rows = np.flatnonzero(ds.groups == g)
            t0 = (k + 1) * 10_000_000_000
            tid = s.begin_trial(t_ns=t0, label=str(ds.y[rows[0]]), calibration_id=cid)
            s.insert_spectra(
                [
                    (
                        "spectrometer",
                        tid,
                        seq + i,
                        t0 + i * 10_000_000,
                        i,
                        None,
                        it,
                        1,
                        None,
                        ds.X[r],
                    )
                    for i, r in enumerate(rows)
                ]
            )
            seq += rows.size
            s.end_trial(tid, t_ns=t0 + rows.size * 10_000_000, status="completed")
            tids.append(tid)
        s.commit()
        s.exclude(tids[0], reason="bad grasp")
    return path


def test_train_and_evaluate_on_csv(tmp_path, run_cli):
    """The two commands as processes (the other tests here call them in-process)."""
    data = write_csv(tmp_path / "train.csv", seed=1, nan_rows=3)
    model = tmp_path / "m.sgmodel"
    res = cli(
        "train",
        data,
        "--out",
        model,
        "--group-column",
        "trial",
        *FAST,
        "--json",
        "--models",
        "rbf_svm",
        "logistic",  # all four: tests/test_model_file.py, in-process
    )
    assert res.returncode == 0, res.stderr
    assert "%" in res.stderr and "dropped 3 row(s)" in res.stderr  # progress bar, warning
    assert "RBF SVM" in res.stdout and "Logistic" in res.stdout
    summary = json.loads(res.stdout.strip().splitlines()[-1])
    assert summary["best"]["test_accuracy"] > 0.8
    assert model.exists()

    test = write_csv(tmp_path / "test.csv", seed=2)
    res = cli("evaluate", model, test, "--group-column", "trial", "--json")
    assert res.returncode == 0, res.stderr
    assert "confusion" in res.stdout and "macro-F1" in res.stdout
    out = json.loads(res.stdout.strip().splitlines()[-1])
    assert out["n"] == 480 and out["accuracy"] > 0.8
    assert len(out["sequence_accuracy"]) == 10
    assert out["sequence_accuracy"][-1] >= out["sequence_accuracy"][0]

    res = run_cli("evaluate", model, test, "--json")  # no groups: each row alone (in-process)
    out = json.loads(res.stdout.strip().splitlines()[-1])
    assert out["sequence_accuracy"] is None


def test_train_and_evaluate_on_recorded_sessions(tmp_path, run_cli):
    a = make_session(tmp_path / "a.sgsession", seed=3)
    b = make_session(tmp_path / "b.sgsession", seed=4)
    model = tmp_path / "s.sgmodel"
    res = run_cli("train", a, "--out", model, "--models", "rbf_svm", "logistic", *FAST)
    assert res.returncode == 0, res.stderr
    assert "MLP" not in res.stdout and "saved" in res.stdout
    res = run_cli("evaluate", model, b, "--json")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout.strip().splitlines()[-1])
    assert out["n"] == 480 - 30  # the excluded trial is left out
    assert out["accuracy"] > 0.8
    assert out["sequence_accuracy"] and len(out["sequence_accuracy"]) == 10


def test_bad_input_gives_one_clear_line(tmp_path, run_cli):
    data = write_csv(tmp_path / "d.csv", seed=1)
    line = one_clear_line(
        run_cli("train", tmp_path / "missing.csv", "--out", tmp_path / "x"), "train"
    )
    assert "does not exist" in line
    nolabel = tmp_path / "nolabel.csv"
    nolabel.write_text("400,500,600\n0.1,0.2,0.3\n0.2,0.3,0.4\n")
    assert "no label column" in one_clear_line(
        run_cli("train", nolabel, "--out", tmp_path / "x"), "train"
    )
    single = tmp_path / "single.csv"
    single.write_text("label,400,500,600,700\n" + "a,0.1,0.2,0.3,0.4\n" * 5)
    assert "two classes" in one_clear_line(
        run_cli("train", single, "--out", tmp_path / "x", "--split", "spectrum"), "train"
    )
    res = run_cli(
        "train",
        data,
        "--out",
        tmp_path / "m.sgmodel",
        "--group-column",
        "trial",
        "--models",
        "logistic",
        "--components",
        "3",
        "--folds",
        "2",
    )
    assert res.returncode == 0, res.stderr
    short = tmp_path / "short.csv"
    short.write_text("label,1500,1600,1700\nkiwi/real,0.1,0.2,0.3\n")
    assert "do not overlap" in one_clear_line(
        run_cli("evaluate", tmp_path / "m.sgmodel", short), "evaluate"
    )
    tampered = tmp_path / "t.sgmodel"
    raw = bytearray((tmp_path / "m.sgmodel").read_bytes())
    raw[len(raw) // 3] ^= 0x55
    tampered.write_bytes(bytes(raw))
    assert "t.sgmodel" in one_clear_line(run_cli("evaluate", tampered, data), "evaluate")


def test_train_json_has_the_honest_figures_and_evaluate_warns_on_training_data(tmp_path, run_cli):
    data = write_csv(tmp_path / "a.csv", seed=5)
    model = tmp_path / "m.sgmodel"
    res = run_cli(
        "train", data, "--out", model, "--group-column", "trial", "--models", "logistic",
        *FAST, "--json",
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    d = json.loads(res.stdout.strip().splitlines()[-1])
    for key in ("split", "test_accuracy", "baselines", "ece", "confident_wrong_rate"):
        assert key in d, key
    assert d["split"] == "trial" and "unknown_rate" in d
    assert set(d["baselines"]) >= {"nmf10_rbf_svm", "snv_logistic", "plsda"}
    assert "baselines (same split)" in res.stdout
    res = run_cli("evaluate", model, data, "--group-column", "trial", "--json")
    assert res.returncode == 0, res.stderr
    e = json.loads(res.stdout.strip().splitlines()[-1])
    for key in ("accuracy", "macro_f1", "n", "sequence_accuracy", "confident_wrong_rate"):
        assert key in e, key
    assert "unknown_rate" in e
    assert any("trained on" in w for w in e["warnings"])
    assert "warning: this is the data the model was trained on" in res.stderr
