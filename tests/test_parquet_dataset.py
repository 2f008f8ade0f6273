"""Parquet datasets: ``spectrogui export SESSION... --format parquet`` and ``spectrogui train
DIR``, read back as the big-data tools read them."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from spectrogui.core.model.dataset import load_dataset
from spectrogui.core.model.parquet_dataset import (
    DEFAULT_MAX_SPECTRA,
    ParquetDatasetError,
    load_parquet_dataset,
    stratified_quota,
)
from spectrogui.core.model.synthetic import make_sim_dataset, sim_calibration
from spectrogui.core.session import Session
from tests.conftest import CLI_CLASSES

pa = pytest.importorskip("pyarrow")
pads = pytest.importorskip("pyarrow.dataset")
pq = pytest.importorskip("pyarrow.parquet")
CLASSES = list(CLI_CLASSES)
N_WL = 2048  # the simulated rig's wavelength axis


def record_session(path, seed: int):
    """A recorded-looking session: raw counts and a stored calibration; 16 labelled trials
    of 30 spectra, each of one of 8 physical objects, in phase ``approach`` then ``hold``;
    the first trial excluded; one more trial of 20 spectra left unlabelled."""
    it = 0.3
    cal, _ = sim_calibration(integration_time_ms=it, seed=seed)
    ds = make_sim_dataset(
        480,
        classes=CLASSES,
        trials_per_class=4,
        objects_per_class=2,
        seed=seed,
        counts=True,
        integration_time_ms=it,
    )
    with Session.create(path, metadata={"rig": "sim"}) as s:
        s.register_stream("spectrometer", "spectrum", wavelengths=ds.wavelengths)
        cid = s.add_calibration(cal.to_dict(), t_ns=0)
        seq = 0
        tids = []
        trials = [(g, np.flatnonzero(ds.groups == g)) for g in dict.fromkeys(ds.groups.tolist())]
        trials.append((None, np.arange(20)))  # the unlabelled trial
        for k, (g, rows) in enumerate(trials):
            t0 = (k + 1) * 10_000_000_000
            tid = s.begin_trial(
                t_ns=t0,
                label=None if g is None else str(ds.y[rows[0]]),
                object_id=None if g is None else str(ds.objects[rows[0]]),
                calibration_id=cid,
            )
            hold = int(0.4 * rows.size)
            s.add_phase(tid, "approach", t0)
            s.add_phase(tid, "hold", t0 + hold * 10_000_000)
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
                        "approach" if i < hold else "hold",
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


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """Two recorded sessions (500 spectra each: 480 labelled, one excluded trial, 20
    unlabelled) and their Parquet dataset, written by the command a user runs."""
    from spectrogui import cli

    root = tmp_path_factory.mktemp("parquet")
    a = record_session(root / "a.sgsession", seed=3)
    b = record_session(root / "b.sgsession", seed=4)
    out = root / "ds"
    assert cli.main(["export", str(a), str(b), "--format", "parquet", "--out", str(out)]) == 0
    return a, b, out


def _session_rows(path):
    """Per spectrum of the session, as a user sees it there: ids, trial ids, labels,
    object ids, phases, excluded flags."""
    with Session.open(path, read_only=True) as s:
        table = s.spectra(None)
        objects = {t.id: t.object_id for t in s.trials()}
        return {
            "spectrum_id": table.ids.tolist(),
            "trial_id": table.trial_id.tolist(),
            "label": s.sample_labels(table),
            "object_id": [objects[t] for t in table.trial_id.tolist()],
            "phase": list(table.phase),
            "excluded": table.excluded.astype(bool).tolist(),
        }


def _reflectance(table) -> np.ndarray:
    """The ``reflectance`` column of a pyarrow table as an (n, n_wl) float32 array."""
    return table.column("reflectance").combine_chunks().values.to_numpy().reshape(-1, N_WL)


def test_pyarrow_reads_back_each_sessions_labels_trial_ids_object_ids_phases_and_reflectance(
    exported,
):
    a, b, out = exported
    table = pads.dataset(out, format="parquet", partitioning="hive").to_table()
    wl = np.array(json.loads(table.schema.metadata[b"spectrogui.wavelengths_nm"]))
    assert table.num_rows == 1000
    for path, name in ((a, "a"), (b, "b")):
        part = table.filter(pads.field("session") == name)
        rows = _session_rows(path)
        for column, values in rows.items():
            assert part.column(column).to_pylist() == values, column
        assert None in rows["label"] and {"approach", "hold"} <= set(rows["phase"])
        assert part.column("calibration_id").null_count == 0
        assert "Kiwi (real)" in part.column("label_name").to_pylist()
        # the spectra are those training on the session itself uses (calibration applied),
        # as float32, NaN on the masked edge pixels
        trained = load_dataset([path])
        usable = ~np.asarray(rows["excluded"]) & np.array([x is not None for x in rows["label"]])
        R = _reflectance(part)[usable]
        np.testing.assert_array_equal(R, trained.X.astype(np.float32))
        np.testing.assert_allclose(wl, trained.wavelengths)
        assert np.isnan(R[:, 0]).all() and np.isfinite(R[:, N_WL // 2]).all()


def test_pandas_reads_the_folder_as_one_frame_with_a_session_column(exported):
    a, _b, out = exported
    pd = pytest.importorskip("pandas")
    df = pd.read_parquet(out)
    assert len(df) == 1000 and set(df["session"].astype(str)) == {"a", "b"}
    rows = _session_rows(a)
    mine = df[df["session"].astype(str) == "a"]
    assert mine["spectrum_id"].tolist() == rows["spectrum_id"]
    for column in ("label", "object_id"):
        assert [None if pd.isna(v) else v for v in mine[column]] == rows[column], column
    assert mine["phase"].tolist() == rows["phase"]
    assert len(mine["reflectance"].iloc[0]) == N_WL
    assert str(mine["time"].dtype).startswith("datetime64")
    # one label's mean spectrum, as an analyst would take it
    kiwi = np.stack(mine.loc[mine["label"] == "kiwi/real", "reflectance"].to_numpy())
    assert kiwi.shape == (120, N_WL) and 0.0 < np.nanmean(kiwi) < 1.5


def test_polars_scans_the_folder_lazily_and_filters_by_phase(exported):
    _a, _b, out = exported
    pl = pytest.importorskip("polars")
    lf = pl.scan_parquet(f"{out}/**/*.parquet", hive_partitioning=True)
    got = (
        lf.filter(pl.col("phase") == "hold", ~pl.col("excluded"), pl.col("label").is_not_null())
        .group_by("session", "label")
        .agg(pl.len().alias("n"), pl.col("object_id").n_unique().alias("objects"))
        .sort("session", "label")
        .collect()
    )
    assert got.height == 8
    # 4 trials x 30 spectra per class, 18 of each in the hold; kiwi/real lost one trial
    n = dict(zip(zip(got["session"], got["label"]), got["n"]))
    assert n[("a", "kiwi/real")] == 3 * 18 and n[("a", "banana/fake")] == 4 * 18
    assert set(got["objects"]) == {2}
    first = lf.select("reflectance").head(1).collect()["reflectance"][0]
    assert len(first) == N_WL


def test_duckdb_queries_the_folder_with_sql(exported):
    _a, _b, out = exported
    duckdb = pytest.importorskip("duckdb")
    rows = duckdb.sql(
        f"SELECT session, label, count(*) AS n, avg(reflectance[{N_WL // 2}]) AS r "
        f"FROM read_parquet('{out}/**/*.parquet', hive_partitioning=true) "
        "WHERE NOT excluded AND label IS NOT NULL GROUP BY ALL ORDER BY ALL"
    ).fetchall()
    assert [(r[0], r[1], r[2]) for r in rows[:4]] == [
        ("a", "banana/fake", 120),
        ("a", "banana/real", 120),
        ("a", "kiwi/fake", 120),
        ("a", "kiwi/real", 90),  # its first trial is excluded
    ]
    assert len(rows) == 8 and all(0.0 < r[3] < 1.5 for r in rows)


def test_training_data_from_the_folder_equals_the_sessions(exported):
    a, b, out = exported
    direct = load_dataset([a, b])
    from_parquet = load_parquet_dataset(out)
    np.testing.assert_array_equal(from_parquet.X, direct.X.astype(np.float32))
    assert from_parquet.y.tolist() == direct.y.tolist()
    assert [g.split("#")[1] for g in from_parquet.groups] == [
        g.split("#")[1] for g in direct.groups
    ]
    assert from_parquet.object_ids().tolist() == direct.object_ids().tolist()
    assert any("left out 60 spectra of excluded" in n for n in from_parquet.notes)
    assert any("left out 40 unlabelled" in n for n in from_parquet.notes)


def test_a_capped_read_keeps_every_class_and_trial_spread_over_each_trial(exported):
    _a, _b, out = exported
    full = load_parquet_dataset(out)
    small = load_parquet_dataset(out, max_spectra=120)
    assert len(small) == 120
    assert set(small.groups) == set(full.groups) and set(small.y) == set(full.y)
    counts = np.unique(small.groups, return_counts=True)[1]
    assert counts.max() - counts.min() <= 1  # equal trials: equal shares
    # evenly over the trial, not its first spectra: the approach (rising signal) and the hold
    g = full.groups[0]
    picked = small.X[small.groups == g]
    whole = full.X[full.groups == g]
    np.testing.assert_array_equal(picked[0], whole[0])
    np.testing.assert_array_equal(picked[-1], whole[-1])
    assert any("trained on 120 of its 900" in n for n in small.notes)


def test_the_share_is_water_filled_so_short_trials_stay_whole():
    q = stratified_quota(np.array([5, 100, 1000, 3]), 200)
    assert q.sum() == 200 and q[0] == 5 and q[3] == 3
    assert abs(int(q[1]) - int(q[2])) <= 1
    assert stratified_quota(np.array([5, 7]), None).tolist() == [5, 7]
    assert stratified_quota(np.array([5, 7]), 100).tolist() == [5, 7]
    with pytest.raises(ParquetDatasetError, match="fewer than the 3"):
        stratified_quota(np.array([5, 7, 9]), 2)


def test_the_cap_default_is_the_same_everywhere():
    import inspect

    from spectrogui.cli import build_parser

    args = build_parser().parse_args(["train", "x", "--out", "m.sgmodel"])
    assert args.max_train_spectra == DEFAULT_MAX_SPECTRA
    assert inspect.signature(load_dataset).parameters["max_spectra"].default == (
        DEFAULT_MAX_SPECTRA
    )


def test_train_on_a_parquet_folder_saves_a_model_that_classifies_a_new_session(
    exported, tmp_path, run_cli
):
    _a, _b, out = exported
    model = tmp_path / "m.sgmodel"
    res = run_cli(
        "train",
        out,
        "--out",
        model,
        "--models",
        "logistic",
        "--components",
        "3",
        "--folds",
        "2",
        "--preprocessing",
        "mean",
        "--max-train-spectra",
        "300",
    )
    assert res.returncode == 0, res.stderr
    assert "note: ds: trained on 300 of its 900" in res.stderr
    assert "saved" in res.stdout
    # a session recorded later (another seed and spectrometer unit), never exported
    new = record_session(tmp_path / "new.sgsession", seed=5)
    res = run_cli("evaluate", model, new, "--json")
    assert res.returncode == 0, res.stderr
    report = json.loads(res.stdout.strip().splitlines()[-1])
    assert report["n"] == 450 and report["accuracy"] > 0.8


def _one_line_exit_2(res):
    assert res.returncode == 2, (res.stdout, res.stderr)
    assert "Traceback" not in res.stderr
    lines = [ln for ln in res.stderr.strip().splitlines() if ln.strip()]
    assert len(lines) == 1, res.stderr
    assert lines[0].startswith("spectrogui train: ")
    return lines[0]


def test_an_empty_partial_or_corrupt_folder_is_one_clear_line(exported, tmp_path, run_cli):
    import shutil

    _a, _b, out = exported

    def train(folder):
        return _one_line_exit_2(run_cli("train", folder, "--out", tmp_path / "m.sgmodel"))

    empty = tmp_path / "empty"
    empty.mkdir()
    assert "holds no Parquet files" in train(empty)

    partial = tmp_path / f".ds.{os.getpid()}.partial"
    shutil.copytree(out, partial)
    assert "unfinished export" in train(partial)

    truncated = tmp_path / "truncated"
    shutil.copytree(out, truncated)
    f = next(truncated.glob("session=b/*.parquet"))
    f.write_bytes(f.read_bytes()[: f.stat().st_size // 2])
    line = train(truncated)
    assert "truncated or damaged" in line and str(truncated) in line

    garbage = tmp_path / "garbage"
    (garbage / "session=x").mkdir(parents=True)
    (garbage / "session=x" / "part-0.parquet").write_bytes(b"PAR1 not really" * 20)
    assert "truncated or damaged" in train(garbage)

    foreign = tmp_path / "foreign"
    foreign.mkdir()
    pq.write_table(pa.table({"x": [1.0, 2.0]}), foreign / "t.parquet")
    assert "not a SpectroGUI spectra dataset" in train(foreign)


def test_damaged_bytes_inside_a_file_stop_training_with_one_line_not_wrong_spectra(
    exported, tmp_path, run_cli
):
    """The footer is intact, so the damage shows only when the spectra are read: the
    pages' checksums catch it (the 0xff bytes would otherwise read as NaN, masked pixels)."""
    import shutil

    _a, _b, out = exported
    damaged = tmp_path / "damaged"
    shutil.copytree(out, damaged)
    f = next(damaged.glob("session=b/*.parquet"))
    chunk = pq.ParquetFile(f).metadata.row_group(0).column(0)  # the reflectance
    start = min(x for x in (chunk.dictionary_page_offset, chunk.data_page_offset) if x)
    data = bytearray(f.read_bytes())
    at = start + 4096  # inside the first page's values, not a header
    data[at : at + 64] = b"\xff" * 64
    f.write_bytes(bytes(data))
    res = run_cli("train", damaged, "--out", tmp_path / "m.sgmodel")
    assert res.returncode == 2 and "Traceback" not in res.stderr
    # the progress bar of the read so far, then the one line
    lines = [ln for ln in res.stderr.strip().splitlines() if ln.strip()]
    assert [ln for ln in lines if not ln.startswith("[")] == [lines[-1]]
    assert lines[-1].startswith(f"spectrogui train: {damaged}: is not a readable Parquet")
    assert "checksum" in lines[-1] and "damaged" in lines[-1]
    assert not (tmp_path / "m.sgmodel").exists()


def test_export_never_overwrites_and_a_failed_export_leaves_nothing(exported, tmp_path, run_cli):
    a, _b, out = exported
    before = sorted(p.name for p in out.rglob("*"))
    res = run_cli("export", a, "--format", "parquet", "--out", out)
    assert res.returncode != 0 and "already exists" in res.stderr
    assert sorted(p.name for p in out.rglob("*")) == before

    # a second session on another grid fails after the first was written: no half dataset
    other = tmp_path / "other.sgsession"
    with Session.open(a, read_only=True) as s:
        cal = s.calibration()
    with Session.create(other) as s:
        s.register_stream("spectrometer", "spectrum", wavelengths=np.linspace(400, 900, 2048))
        cid = s.add_calibration(cal, t_ns=0)
        tid = s.begin_trial(t_ns=1, label="kiwi/real", calibration_id=cid)
        counts = np.asarray(cal["white"]["counts"], dtype=float)
        s.insert_spectra([("spectrometer", tid, 0, 2, 0, None, 0.3, 1, None, counts)])
        s.end_trial(tid, t_ns=3, status="completed")
        s.commit()
    target = tmp_path / "new"
    res = run_cli("export", a, other, "--format", "parquet", "--out", target)
    assert res.returncode == 1, res.stderr
    assert "another wavelength grid" in res.stderr and "Traceback" not in res.stderr
    assert not target.exists()
    assert [p.name for p in tmp_path.iterdir() if p.name.endswith(".partial")] == []
