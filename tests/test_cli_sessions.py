"""The session commands as a user runs them: ``spectrogui info|import|export|record``.

Bad files give one line on stderr naming the file and the problem, exit status 1, no
traceback, and the file is left as it was. Most cases call :func:`spectrogui.cli.main` in
this process (:func:`run_cli`: what it prints, its exit code, and no log line that a process
would show on stderr; the fixture is in conftest.py); each command also runs once as a real process (:func:`cli`), so the
entry point, the exit status and stderr of a process are covered too.
"""

from __future__ import annotations

import json
import os
import sqlite3
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from spectrogui.core.session import SCHEMA_VERSION, Session
from tests.conftest import shared_data

ROOT = Path(__file__).resolve().parents[1]


def cli(*args, timeout: float = 120) -> subprocess.CompletedProcess:
    """``spectrogui ARGS`` as a process (the smoke test of each command)."""
    env = {**os.environ, "QT_QPA_PLATFORM": "offscreen"}
    return subprocess.run(
        [sys.executable, "-m", "spectrogui", *map(str, args)],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def assert_one_clear_line(res: subprocess.CompletedProcess, command: str, *words: str):
    assert res.returncode == 1, (res.returncode, res.stdout, res.stderr)
    assert "Traceback" not in res.stderr, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert lines[0].startswith(f"spectrogui {command}: ")
    for w in words:
        assert w in lines[0], lines[0]
    assert res.stdout == ""


def make_session(path: Path, *, n_trials=2, n=30, px=256) -> Path:
    rng = np.random.default_rng(1)
    with Session.create(path, metadata={"rig": "sim"}) as s:
        s.register_stream("spectrometer", "spectrum", wavelengths=np.linspace(340, 1000, px))
        s.register_stream("scene", "frame")
        for k in range(n_trials):
            t0 = k * 10_000_000_000
            t = s.begin_trial(t_ns=t0, label=f"class{k}", object_id=f"obj{k}")
            s.insert_spectra(
                [
                    (
                        "spectrometer",
                        t,
                        i,
                        t0 + i * 10_000_000,
                        i,
                        None,
                        10.0,
                        1,
                        None,
                        rng.uniform(0, 6e4, px),
                    )
                    for i in range(n)
                ]
            )
            s.insert_frames([("scene", t, k, t0, None, 4, 4, b"\xff\xd8 not decoded here")])
            s.insert_gripper_states(
                [(t, i, t0 + i, 80.0, 0.0, 1.0, 0.0, 0, 1, 0, 0) for i in range(3)]
            )
            if k == 0:
                s.end_trial(t, t_ns=t0 + n * 10_000_000, status="completed")
        s.commit()
    return path


@pytest.fixture(scope="module")
def bad_files(tmp_path_factory) -> dict[str, tuple[Path, tuple[str, ...]]]:
    d = tmp_path_factory.mktemp("bad")
    good = make_session(d / "good.sgsession", n_trials=4, n=200)
    data = good.read_bytes()
    cases: dict[str, tuple[Path, tuple[str, ...]]] = {}

    def add(name, content, *words):
        p = d / name
        p.write_bytes(content)
        cases[name] = (p, words)

    for frac in (0.002, 0.3, 0.7, 0.98):
        add(f"truncated{frac}.sgsession", data[: int(len(data) * frac)], "damaged or truncated")
    add("truncated_header.sgsession", data[:40], "damaged or truncated")
    add("zero.sgsession", b"", "is empty (0 bytes)")
    add("text.sgsession", b"trial,label\n1,kiwi\n" * 50, "not an SQLite file")
    add("random.sgsession", np.random.default_rng(0).bytes(8192), "not an SQLite file")
    foreign = d / "foreign.sgsession"
    c = sqlite3.connect(foreign)  # closed at once: a connection left to the GC could write
    with c:  # its WAL back into the file later, mid-test
        c.execute("CREATE TABLE measurements (t REAL, value REAL)")
    c.close()
    cases["foreign.sgsession"] = (foreign, ("not a SpectroGUI session", "no meta"))
    for name, version, words in (
        ("newer.sgsession", SCHEMA_VERSION + 1, "newer SpectroGUI"),
        ("version0.sgsession", 0, "unknown session format version 0"),
    ):
        p = d / name
        p.write_bytes(data)
        c = sqlite3.connect(p)
        with c:
            c.execute(f"PRAGMA user_version = {version}")
        c.close()
        cases[name] = (p, (words,))
    return cases


BAD_NAMES = [f"truncated{f}.sgsession" for f in (0.002, 0.3, 0.7, 0.98)] + [
    "truncated_header.sgsession",
    "zero.sgsession",
    "text.sgsession",
    "random.sgsession",
    "foreign.sgsession",
    "newer.sgsession",
    "version0.sgsession",
]


@pytest.mark.parametrize("name", BAD_NAMES)
@pytest.mark.parametrize("as_json", [False, True])
def test_info_on_a_bad_file_is_one_clear_line_and_the_file_is_untouched(
    bad_files, name, as_json, run_cli
):
    path, words = bad_files[name]
    before = path.read_bytes()
    res = run_cli("info", path, *(["--json"] if as_json else []))
    assert_one_clear_line(res, "info", str(path), *words)
    assert path.read_bytes() == before


def test_info_on_a_truncated_file_in_a_process_is_one_clear_line(bad_files):
    path, words = bad_files["truncated0.3.sgsession"]
    before = path.read_bytes()
    assert_one_clear_line(cli("info", path, "--json"), "info", str(path), *words)
    assert path.read_bytes() == before


def test_info_on_a_missing_file_or_a_folder(tmp_path, run_cli):
    assert_one_clear_line(
        run_cli("info", tmp_path / "nope.sgsession"), "info", "nope.sgsession", "does not exist"
    )
    assert_one_clear_line(run_cli("info", tmp_path), "info", "is a folder")


def test_info_json_has_schema_trials_with_counts_and_stream_totals(tmp_path):
    path = make_session(tmp_path / "s.sgsession")
    res = cli("info", path, "--json")
    assert res.returncode == 0, res.stderr
    out = res.stdout.strip().splitlines()
    assert len(out) == 1
    info = json.loads(out[0])
    assert info["schema_version"] == SCHEMA_VERSION
    assert info["streams"] == {"spectrometer": 60, "scene": 2, "gripper": 6}
    assert [(t["id"], t["label"], t["status"]) for t in info["trials"]] == [
        (1, "class0", "completed"),
        (2, "class1", "interrupted"),
    ]
    assert info["trials"][0]["counts"] == {"spectrometer": 30, "scene": 1, "gripper": 3}
    assert info["trials"][0]["duration_s"] == pytest.approx(0.3)
    assert info["statuses"] == {"completed": 1, "interrupted": 1}
    assert info["time_span_ns"] == [0, 10_000_000_000 + 29 * 10_000_000]


def test_info_text_shows_trials_labels_counts_span_and_statuses(tmp_path, run_cli):
    path = make_session(tmp_path / "s.sgsession")
    res = run_cli("info", path)
    assert res.returncode == 0, res.stderr
    out = res.stdout
    assert "time span 10.3 s" in out
    assert "exit statuses: completed 1, interrupted 1" in out
    assert "labels (trials): class0 1, class1 1" in out
    rows = [line.split() for line in out.splitlines() if line.strip().startswith(("1 ", "2 "))]
    assert rows == [
        ["1", "class0", "obj0", "completed", "0.3", "s", "30", "1", "3"],
        ["2", "class1", "obj1", "interrupted", "-", "30", "1", "3"],
    ]


def test_import_csv_bad_input_is_one_line_and_leaves_nothing_behind(tmp_path, run_cli):
    src = tmp_path / "ragged.csv"
    src.write_text("label,400,500\nkiwi,1,2\npear,3\n")
    res = run_cli(
        "import", "csv", src, "--out", tmp_path / "x.sgsession", "--label-column", "label"
    )
    assert_one_clear_line(res, "import", "ragged.csv", "line 3 has 2 fields")
    assert src.read_text() == "label,400,500\nkiwi,1,2\npear,3\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ragged.csv"]
    src.write_text("label,400,500\nkiwi,1,2\n")
    res = run_cli(
        "import", "csv", src, "--out", tmp_path / "x.sgsession", "--label-column", "class"
    )
    assert_one_clear_line(res, "import", "no label column 'class'", "'label', '400', '500'")


def test_import_then_export_through_the_command_line(tmp_path, run_cli):
    src = tmp_path / "s.csv"
    src.write_text("id,label,400,450.5\nA,kiwi,1,2\nA,kiwi,3,4\nB,pear,5,6\n")
    res = cli(
        "import",
        "csv",
        src,
        "--out",
        tmp_path / "s.sgsession",
        "--label-column",
        "label",
        "--group-column",
        "id",
    )
    assert res.returncode == 0, res.stderr
    assert "imported 2 trials (3 spectrometer)" in res.stdout
    res = cli("export", tmp_path / "s.sgsession", "--format", "hdf5", "--out", tmp_path / "h")
    assert res.returncode == 0, res.stderr
    with h5py.File(tmp_path / "h" / "s.h5", "r") as f:
        assert f["spectra/counts"][...].tolist() == [[1, 2], [3, 4], [5, 6]]
        assert [x.decode() for x in f["spectra/label"][...]] == ["kiwi", "kiwi", "pear"]
    res = run_cli("export", tmp_path / "s.sgsession", "--format", "hdf5", "--out", tmp_path / "h")
    assert_one_clear_line(res, "export", "s.h5", "already exists")
    res = run_cli("export", tmp_path / "s.sgsession", "--format", "xls", "--out", tmp_path)
    assert res.returncode == 2 and "invalid choice" in res.stderr
    assert "Traceback" not in res.stderr


def test_import_slurp_command_and_info(tmp_path, run_cli):
    src = shared_data("slurp")
    out = tmp_path / "slurp.sgsession"
    res = run_cli("import", "slurp", src, "--out", out)
    assert res.returncode == 0, res.stderr
    assert "imported 276 trials (8,280 spectrometer, 8,280 mantispectra" in res.stdout
    assert "Traceback" not in res.stderr
    info = json.loads(run_cli("info", out, "--json").stdout)
    assert len(info["trials"]) == 276
    assert info["streams"]["spectrometer"] == 8280
    assert {t["attributes"]["content"] for t in info["trials"]} >= {"Empty", "Milk", "Coke"}
    assert info["calibrations"] == 1


def test_record_sim_then_export_hdf5_gives_identical_spectra_labels_and_times(tmp_path, run_cli):
    out = tmp_path / "rec.sgsession"
    res = cli(
        "record", "--sim", "--seconds", "2", "--out", out, "--label", "kiwi/real", timeout=120
    )
    if res.returncode == 2 and "not available" in res.stdout + res.stderr:
        pytest.skip("spectrogui record is not available yet")
    assert res.returncode == 0, res.stderr
    res = run_cli("export", out, "--format", "hdf5", "--out", tmp_path / "h")
    assert res.returncode == 0, res.stderr
    with Session.open(out, read_only=True) as s, h5py.File(tmp_path / "h" / "rec.h5", "r") as f:
        sp = s.spectra()
        assert len(sp) > 0
        assert np.array_equal(f["spectra/counts"][...], sp.counts)
        assert np.array_equal(f["spectra/t_ns"][...], sp.t_ns)
        labels = [x.decode() for x in f["spectra/label"][...]]
        assert labels == [lab or "" for lab in s.sample_labels(sp)]
        assert "kiwi/real" in labels
        assert [x.decode() for x in f["trials/label"][...]] == [t.label or "" for t in s.trials()]
