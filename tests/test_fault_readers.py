"""Hostile inputs to every reader: one clear error or a correct result, never a traceback,
never a modified input (issue 11's case classes: session contents, deep nesting, arguments,
model files, CSV dialects, TOML)."""

from __future__ import annotations

import hashlib
import io
import json
import shutil
import sqlite3
import zipfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from spectrogui import cli
from spectrogui.core.session import Session

FUZZ = settings(
    max_examples=25, suppress_health_check=[HealthCheck.function_scoped_fixture], deadline=None
)


def digest(path: Path) -> str:
    """SHA-256 of a file, or of every file in a folder (to prove nothing was modified)."""
    h = hashlib.sha256()
    files = sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]
    for f in files:
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def run_cli(capsys, *argv: str) -> tuple[int, str, str]:
    """``spectrogui ARGV`` in this process: (exit code, stdout, stderr)."""
    try:
        code = cli.main(list(argv))
    except SystemExit as exc:  # argparse's usage errors
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def assert_clean_failure_or_success(code: int, err: str, *names: str) -> None:
    """Exit 0, or exit 1/2 with one line naming a file and no fallback 'unexpected error'."""
    assert "Traceback" not in err, err
    assert "unexpected" not in err, err
    if code == 0:
        return
    assert code in (1, 2), (code, err)
    lines = [ln for ln in err.strip().splitlines() if "INFO" not in ln and "WARNING" not in ln]
    assert len(lines) == 1, err
    if names:
        assert any(n in lines[0] for n in names), lines[0]


# ------------------------------------------------------------------------- session contents
@pytest.fixture(scope="module")
def healthy_session(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("fuzz") / "good.sgsession"
    rng = np.random.default_rng(0)
    with Session.create(path, metadata={"rig": "sim", "note": 1.5}) as s:
        s.register_stream("spectrometer", "spectrum", wavelengths=np.linspace(400, 900, 16))
        tid = s.begin_trial(t_ns=0, label="kiwi/real", object_id="k1")
        s.insert_spectra(
            [
                ("spectrometer", tid, i, i * 1000, i, None, 10.0, 1, None, rng.random(16))
                for i in range(5)
            ]
        )
        s.add_event("torque", json.dumps({"x": 1, "y": 2, "z": 3}), t_ns=10)
        s.end_trial(tid, t_ns=10_000)
    return path


# (table, column) pairs a damaged or hand-edited file may have anything in
_CELLS = [
    ("streams", "wavelengths"),
    ("streams", "identity"),
    ("meta", "value"),
    ("spectra", "counts"),
    ("spectra", "dtype"),
    ("spectra", "n_pixels"),
    ("spectra", "t_ns"),
    ("spectra", "trial_id"),
    ("trials", "start_ns"),
    ("trial_stops", "stop_ns"),
    ("events", "message"),
    ("label_events", "new"),
    ("label_events", "field"),
]
_VALUES = st.one_of(
    st.binary(max_size=40),
    st.text(max_size=20),
    st.integers(min_value=-(2**63), max_value=2**63 - 1),
    st.floats(allow_nan=True, allow_infinity=True),
    st.none(),
    st.sampled_from(["{not json", "NaN", "[" * 3000, '"\\ud800"', "<f8", "|O", "x"]),
)


@FUZZ
@given(cell=st.sampled_from(_CELLS), value=_VALUES, where=st.sampled_from(["all", "first"]))
def test_damaged_session_contents_give_one_line_or_a_result(
    healthy_session, tmp_path, capsys, cell, value, where
):
    table, column = cell
    path = tmp_path / f"d{abs(hash((cell, repr(value), where))) % 10**8}.sgsession"
    shutil.copy(healthy_session, path)
    conn = sqlite3.connect(path)
    try:
        sel = "" if where == "all" else f" WHERE rowid=(SELECT min(rowid) FROM {table})"
        conn.execute(f"UPDATE {table} SET {column}=?{sel}", (value,))
        conn.commit()
    except sqlite3.IntegrityError:
        conn.close()
        return  # the schema refuses the value: a file cannot hold it
    conn.close()
    before = digest(path)
    for argv in (
        ["info", str(path), "--json"],
        ["info", str(path)],
        ["check", str(path)],
        ["export", str(path), "--format", "csv", "--out", str(tmp_path / "out")],
    ):
        code, out, err = run_cli(capsys, *argv)
        if argv[0] == "check" and code == 1 and not err:
            assert "DAMAGED" in out and "problem:" in out, out  # the report says what
        else:
            assert_clean_failure_or_success(code, err, path.name)
        if argv[-1] == "--json" and code == 0:
            json.loads(out)  # strict JSON: no bare NaN
        assert digest(path) == before, argv
        shutil.rmtree(tmp_path / "out", ignore_errors=True)


def test_a_nan_meta_value_prints_valid_json(healthy_session, tmp_path, capsys):
    path = tmp_path / "nan.sgsession"
    shutil.copy(healthy_session, path)
    with sqlite3.connect(path) as conn:
        conn.execute("UPDATE meta SET value='NaN' WHERE key='created_at'")
    code, out, err = run_cli(capsys, "info", str(path), "--json")
    assert code == 0, err
    assert json.loads(out)["created_at"] is None


def test_wavelengths_of_one_byte_are_named_as_damage(healthy_session, tmp_path, capsys):
    path = tmp_path / "wl.sgsession"
    shutil.copy(healthy_session, path)
    with sqlite3.connect(path) as conn:
        conn.execute("UPDATE streams SET wavelengths=x'00'")
    code, _, err = run_cli(capsys, "info", str(path))
    assert code == 1
    assert "wl.sgsession" in err and "wavelength axis" in err and "damaged" in err


# --------------------------------------------------------------------- deep nesting (TOML/JSON)
@pytest.mark.parametrize("depth", [5000])
def test_deeply_nested_plan_and_rig_files_are_one_line(tmp_path, capsys, depth):
    deep = tmp_path / "deep.toml"
    deep.write_text("a = " + "[" * depth + "]" * depth + "\n")
    before = digest(deep)
    code, _, err = run_cli(
        capsys, "collect", "--rig", "sim", "--plan", str(deep), "--out", str(tmp_path / "o")
    )
    assert code == 2 and "deep.toml" in err and "nested too deeply" in err, err
    code, _, err = run_cli(
        capsys, "collect", "--rig", str(deep), "--plan", str(deep), "--out", str(tmp_path / "o")
    )
    assert code == 2 and "deep.toml" in err and "nested too deeply" in err, err
    assert digest(deep) == before


def test_damaged_settings_and_taxonomy_in_the_home_are_set_aside(tmp_path):
    from spectrogui.core.settings import SettingsStore
    from spectrogui.core.taxonomy.editing import TaxonomyStore

    (tmp_path / "settings.json").write_text("[" * 5000)
    (tmp_path / "taxonomy.toml").write_text("a = " + "[" * 5000)
    store = SettingsStore(tmp_path / "settings.json")
    store.load()
    taxonomy = TaxonomyStore(tmp_path / "taxonomy.toml")
    assert "nested too deeply" in store.load_warnings[0]
    assert "nested too deeply" in taxonomy.load_error and "moved to" in taxonomy.load_error
    assert len(taxonomy.taxonomy.classes) == 32  # the shipped one: the app starts
    names = sorted(p.name.split(".broken-")[0] for p in tmp_path.glob("*.broken-*"))
    assert names == ["settings.json", "taxonomy.toml"]
    assert not (tmp_path / "settings.json").exists()


TOML_TEXT = st.one_of(
    st.text(alphabet="ab=[]{}\"'.,\n 1#", max_size=80),
    st.builds(lambda n: "a = " + "[" * n + "]" * n, st.integers(0, 3000)),
    st.builds(lambda n: "x = " + "{a=" * n + "1" + "}" * n, st.integers(0, 1500)),
    st.sampled_from(
        [
            'format = "spectrogui-plan"\nversion = 99\nclasses = ["kiwi/real"]\n',
            "classes = []\n",
            'classes = ["no/such"]\nrepeats = 1e400\n',
            "\x00\x01",
        ]
    ),
)


@FUZZ
@given(text=TOML_TEXT)
def test_any_plan_rig_or_taxonomy_text_is_a_result_or_its_own_error(tmp_path, text):
    from spectrogui.core.grasp.plan import PlanError, load_plan
    from spectrogui.core.taxonomy.classes import TaxonomyError, load_taxonomy
    from spectrogui.devices.config import RigConfig, RigConfigError

    path = tmp_path / "f.toml"
    path.write_text(text, encoding="utf-8")
    before = digest(path)
    for load, error in (
        (load_plan, PlanError),
        (load_taxonomy, TaxonomyError),
        (RigConfig.load, RigConfigError),
    ):
        try:
            load(path)
        except error as err:
            assert "f.toml" in str(err)
    assert digest(path) == before


def test_a_plan_of_a_newer_version_is_refused(tmp_path):
    from spectrogui.core.grasp.plan import PlanError, load_plan

    path = tmp_path / "p.toml"
    path.write_text('format = "spectrogui-plan"\nversion = 99\nclasses = ["kiwi/real"]\n')
    with pytest.raises(PlanError, match="version 99"):
        load_plan(path)


# ------------------------------------------------------------------------------- arguments
@pytest.mark.parametrize(
    "argv, words",
    [
        (["record", "--sim", "--seed", "-5", "--out", "{tmp}/a.sgsession"], ["--seed"]),
        (["record", "--sim", "--out", "{tmp}/afile.txt/x"], ["afile.txt", "is a file"]),
        (["record", "--sim", "--out", "{tmp}/" + "n" * 300 + ".sgsession"], ["too long"]),
        (["record", "--sim", "--rate", "20000", "--out", "{tmp}/r.sgsession"], ["--rate"]),
        (["record", "--sim", "--out", "{tmp}"], ["is a folder"]),
        (["info", "{tmp}/" + "n" * 300 + ".sgsession"], ["too long"]),
    ],
)
def test_bad_arguments_are_one_line_with_exit_2(tmp_path, capsys, argv, words):
    (tmp_path / "afile.txt").write_text("x")
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    code, _, err = run_cli(capsys, *argv)
    assert code == 2, err
    assert "Traceback" not in err
    for w in words:
        assert w in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile.txt"]


# ------------------------------------------------------------------------------ model files
@pytest.fixture(scope="module")
def model_file(tmp_path_factory) -> Path:
    from spectrogui.core.model import TrainingConfig, save_model, train
    from spectrogui.core.model.synthetic import make_sim_dataset

    ds = make_sim_dataset(
        160, classes=["kiwi/real", "kiwi/fake"], trials_per_class=4, seed=1, integration_time_ms=0.2
    )
    cfg = TrainingConfig(
        components=(3,), folds=2, models=("logistic",), grids={"logistic": {"C": [1.0]}}
    )
    res = train(ds, cfg)
    return save_model(next(iter(res.models.values())), tmp_path_factory.mktemp("m") / "m.sgmodel")


def _entries(path: Path) -> dict[str, bytes]:
    from spectrogui.core.model.model_file import unwrap_payload

    with zipfile.ZipFile(io.BytesIO(unwrap_payload(path.read_bytes()))) as z:
        return {n: z.read(n) for n in z.namelist()}


def _pack(entries: dict[str, bytes], compress=zipfile.ZIP_DEFLATED) -> bytes:
    from spectrogui.core.model.model_file import wrap_payload

    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compress) as z:
        for n, b in entries.items():
            z.writestr(n, b)
    return wrap_payload(buf.getvalue())


def _meta(entries) -> dict:
    arr = np.load(io.BytesIO(entries["meta.json.npy"]), allow_pickle=False)
    return json.loads(arr.tobytes().decode())


def _with_meta(entries, doc) -> dict:
    buf = io.BytesIO()
    np.save(buf, np.frombuffer(json.dumps(doc).encode(), dtype=np.uint8))
    return {**entries, "meta.json.npy": buf.getvalue()}


def test_a_zip_bomb_is_refused_before_it_is_unpacked(model_file, tmp_path):
    import resource

    from spectrogui.core.model import ModelFileError, load_model
    from spectrogui.core.model.model_file import wrap_payload

    entries = _entries(model_file)
    name = next(n for n in entries if n.startswith("a."))
    header = entries[name][:128]
    buf = io.BytesIO()  # the array entry: its header, then 400 MB of zeros (~1.7 MB packed)
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED, compresslevel=1) as z:
        for n, b in entries.items():
            if n != name:
                z.writestr(n, b)
        with z.open(name, "w", force_zip64=True) as f:
            f.write(header)
            zeros = bytes(1 << 22)
            for _ in range(400_000_000 // len(zeros)):
                f.write(zeros)
    path = tmp_path / "bomb.sgmodel"
    path.write_bytes(wrap_payload(buf.getvalue()))
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    with pytest.raises(ModelFileError, match="bomb.sgmodel"):
        load_model(path)
    grown_mb = (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - rss0) / 1024
    assert grown_mb < 100, grown_mb


def test_a_manifest_claiming_10_to_the_12_values_is_refused(model_file, tmp_path):
    from spectrogui.core.model import ModelFileError, load_model

    entries = _entries(model_file)
    doc = _meta(entries)
    name = next(iter(doc["arrays"]))
    doc["arrays"][name][1] = [10**6, 10**6]
    path = tmp_path / "huge.sgmodel"
    path.write_bytes(_pack(_with_meta(entries, doc)))
    with pytest.raises(ModelFileError, match="more than 1 GB"):
        load_model(path)


@FUZZ
@given(data=st.data())
def test_a_tampered_model_file_is_a_model_file_error(model_file, tmp_path, data):
    from spectrogui.core.model import ModelFileError, load_model

    entries = _entries(model_file)
    names = sorted(entries)
    kind = data.draw(st.sampled_from(["flip", "truncate", "drop", "extra", "meta", "stored"]))
    name = data.draw(st.sampled_from(names))
    blob = bytearray(entries[name])
    if kind == "flip" and blob:
        i = data.draw(st.integers(0, len(blob) - 1))
        blob[i] ^= data.draw(st.integers(1, 255))
        entries[name] = bytes(blob)
    elif kind == "truncate":
        entries[name] = bytes(blob[: data.draw(st.integers(0, len(blob)))])
    elif kind == "drop":
        del entries[name]
    elif kind == "extra":
        entries[data.draw(st.sampled_from(["a.x.npy", "evil.pkl", "../up.npy"]))] = b"\x93NUMPY"
    elif kind == "meta":
        doc = _meta(entries)
        key = data.draw(st.sampled_from(["arrays", "model", "version", "checksum", "format"]))
        doc[key] = data.draw(
            st.one_of(st.none(), st.integers(), st.text(max_size=5), st.just({"x": [1]}))
        )
        entries = _with_meta(entries, doc)
    path = tmp_path / "t.sgmodel"
    compress = zipfile.ZIP_STORED if kind == "stored" else zipfile.ZIP_DEFLATED
    path.write_bytes(_pack(entries, compress))
    before = digest(path)
    try:
        load_model(path)
    except ModelFileError as err:
        assert "t.sgmodel" in str(err)
    assert digest(path) == before


def test_a_model_file_whose_array_header_is_not_python_syntax_is_a_model_file_error(
    model_file, tmp_path
):
    """Found by the fuzzer: numpy parses a damaged .npy header with tokenize, whose
    TokenError escaped as a traceback."""
    from spectrogui.core.model import ModelFileError, load_model

    entries = _entries(model_file)
    name = next(n for n in sorted(entries) if n.startswith("a."))
    blob = bytearray(entries[name])
    blob[blob.index(b"{")] = ord("z")  # "{'descr': ..." -> "z'descr': ..."
    entries[name] = bytes(blob)
    path = tmp_path / "t.sgmodel"
    path.write_bytes(_pack(entries))
    with pytest.raises(ModelFileError, match="t.sgmodel"):
        load_model(path)
