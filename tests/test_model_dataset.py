"""Loading training data (CSV, sessions, SLURP) and the preprocessing chain."""

from __future__ import annotations

import numpy as np
import pytest

from spectrogui.core.model import ChainConfig, DatasetError, load_dataset
from spectrogui.core.model.chain import ChainError
from spectrogui.core.model.synthetic import make_sim_dataset
from spectrogui.core.session import Session
from tests.conftest import shared_data


def test_csv_auto_label_column_groups_nan_rows_and_grid(tmp_path):
    p = tmp_path / "a.csv"
    p.write_text(
        "Class,trial,400,500,600,700\n"
        "kiwi/real,t1,0.1,0.2,0.3,0.4\n"
        "kiwi/real,t1,0.1,,0.3,0.4\n"
        "kiwi/fake,t2,0.2,0.3,0.4,0.5\n"
        "kiwi/fake,t2,0.2,nan,0.4,0.5\n"
        "kiwi/fake,t3,0.3,0.3,0.3,0.3\n"
    )
    ds = load_dataset([p], group_column="trial")
    assert len(ds) == 3 and ds.classes == ["kiwi/real", "kiwi/fake"]
    assert ds.class_counts() == {"kiwi/real": 1, "kiwi/fake": 2}
    assert len(set(ds.groups)) == 3
    assert any("dropped 2 row(s)" in n for n in ds.notes)
    q = tmp_path / "b.csv"
    q.write_text("label,450,550,650\nlemon/real,1,2,3\n")
    both = load_dataset([p, q], group_column=None)
    np.testing.assert_array_equal(both.wavelengths, [400, 500, 600, 700])
    np.testing.assert_allclose(both.X[-1], [np.nan, 1.5, 2.5, np.nan])
    assert len(set(both.groups)) == len(both)  # no group column: each row its own group
    grid = load_dataset([q], wavelengths=np.array([450.0, 500.0, 650.0]))
    np.testing.assert_allclose(grid.X[0], [1.0, 1.5, 3.0])


def test_bad_files_name_the_file_and_problem(tmp_path):
    with pytest.raises(DatasetError, match="does not exist"):
        load_dataset([tmp_path / "nope.csv"])
    p = tmp_path / "x.csv"
    p.write_text("name,400,500\na,1,2\n")
    with pytest.raises(DatasetError, match=r"x\.csv.*no label column"):
        load_dataset([p])
    with pytest.raises(DatasetError, match="no label column 'kind'"):
        load_dataset([p], label_column="kind")


def _session(path, *, calibrate: bool, values):
    with Session.create(path) as s:
        s.register_stream("spectrometer", "spectrum", wavelengths=np.linspace(400, 900, 6))
        ids = []
        for k, lab in enumerate(["kiwi/real", "kiwi/fake", None]):
            t = s.begin_trial(t_ns=k * 10**9, label=lab)
            s.insert_spectra(
                [
                    (
                        "spectrometer",
                        t,
                        3 * k + i,
                        k * 10**9 + i,
                        i,
                        None,
                        0.0,
                        1,
                        None,
                        np.asarray(values, float) + i,
                    )
                    for i in range(3)
                ]
            )
            ids.append(t)
        s.commit()
        s.exclude(ids[0], reason="test")
    return path


def test_session_labels_exclusions_and_calibration(tmp_path):
    from spectrogui.core.model.synthetic import sim_calibration

    raw = _session(tmp_path / "raw.sgsession", calibrate=False, values=[1000.0] * 6)
    with pytest.raises(DatasetError, match="no calibration"):
        load_dataset([raw])
    refl = _session(tmp_path / "refl.sgsession", calibrate=False, values=[0.5] * 6)
    ds = load_dataset([refl])
    assert len(ds) == 3 and set(ds.y) == {"kiwi/fake"}  # excluded and unlabelled left out
    assert any("unlabelled" in n for n in ds.notes)
    counts = make_sim_dataset(
        64, classes=["kiwi/real", "kiwi/fake"], trials_per_class=1, counts=True, seed=1
    )
    cal, _ = sim_calibration(seed=1)
    with Session.create(tmp_path / "cal.sgsession") as s:
        s.register_stream("spectrometer", "spectrum", wavelengths=counts.wavelengths)
        cid = s.add_calibration(cal.to_dict(), t_ns=0)
        t = s.begin_trial(t_ns=0, label="kiwi/real", calibration_id=cid)
        s.insert_spectra(
            [("spectrometer", t, i, i, i, None, 10.0, 1, None, counts.X[i]) for i in range(5)]
        )
        s.commit()
    ds = load_dataset([tmp_path / "cal.sgsession"])
    np.testing.assert_allclose(ds.X, cal.reflectance(counts.X[:5]))


def test_slurp_loads_container_material():
    root = shared_data("slurp")
    from spectrogui.core.model import load_slurp

    ds = load_slurp(root)
    assert len(ds) == 8280 and len(ds.classes) == 11 and len(set(ds.groups)) == 276
    usable = np.isfinite(ds.X).all(axis=0)
    assert 200 < usable.sum() < ds.X.shape[1]  # edge pixels masked
    assert np.nanmax(np.abs(ds.X[:, usable])) < 10
    # The dark level is the data's own floor: almost no reflectance below zero. The shipped
    # black reference reads ~80 counts above the darkest data, so with it half the values
    # fall below zero (what kept the plain NMF(10) + RBF-SVM at 0.61 instead of 0.80).
    assert (ds.X[:, usable] < 0).mean() < 0.01
    with_reference = load_slurp(root, dark="reference")
    assert (with_reference.X[:, usable] < 0).mean() > 0.3
    with pytest.raises(ValueError, match="dark"):
        load_slurp(root, dark="nonsense")


def test_chain_fast_path_equals_batch_and_round_trips():
    ds = make_sim_dataset(200, classes=["kiwi/real", "plum/fake"], trials_per_class=2)
    cfg = ChainConfig(crop_nm=(400, 1100), n_bins=128, smooth_window=7, normalise="mean")
    assert ChainConfig.from_dict(cfg.to_dict()) == cfg
    chain = cfg.fit(ds.X, ds.wavelengths)
    assert chain.n_out == 128 and 400 <= chain.out_wavelengths[0] < chain.out_wavelengths[-1]
    Z = chain.transform(ds.X)
    np.testing.assert_allclose(Z.mean(axis=1), 1.0)
    for x, z in zip(ds.X[::20], Z[::20]):
        np.testing.assert_allclose(chain.transform_one(x), z, atol=1e-12)
    with pytest.raises(ChainError, match="odd"):
        ChainConfig(smooth_window=4)
    with pytest.raises(ChainError, match="values but the model expects"):
        chain.transform(ds.X[:, :100])
