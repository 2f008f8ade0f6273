"""Exporters: HDF5 a MATLAB/h5py user can read from its attributes alone, spectra CSV that
``import csv`` reads back, the lab layout; exact numbers, and the session left untouched."""

from __future__ import annotations

import csv
import sqlite3

import cv2
import h5py
import numpy as np
import pytest

from spectrogui.core.session import Session, SessionError
from spectrogui.core.session.exporters import export_csv, export_hdf5, export_labcsv
from spectrogui.core.session.importers import import_labcsv, import_spectra_csv
from spectrogui.core.spectra.calibration import Calibration, Reference

T0 = 5_000_000_123  # ns on the monotonic clock
WL = 338.35 + 0.34120505 * np.arange(64) + 3.1205e-5 * np.arange(64) ** 2


def jpeg(seed: int) -> bytes:
    img = np.full((24, 32, 3), 40 * seed % 255, np.uint8)
    img[4:10, 5 + seed : 15 + seed] = 250
    return cv2.imencode(".jpg", img)[1].tobytes()


def build_session(path):
    """A recorded-looking session through the Session API; returns what went in."""
    rng = np.random.default_rng(7)
    s = Session.create(path, metadata={"rig": "sim", "devices": {"spectrometer": "BW-1"}})
    s.register_stream("spectrometer", "spectrum", identity={"serial": "BW-1"}, wavelengths=WL)
    for cam in ("scene", "endoscope"):
        s.register_stream(cam, "frame")
    dark = Reference.from_scans(
        "dark", rng.normal(1000, 5, (5, 64)), integration_time_ms=10, acquired_at=1.7e9
    )
    white = Reference.from_scans(
        "white", rng.normal(40000, 50, (5, 64)), integration_time_ms=10, acquired_at=1.7e9
    )
    cid = s.add_calibration(Calibration(dark, white).to_dict(), t_ns=T0 - 10)
    want = {"counts": [], "t_ns": [], "trial": [], "frames": [], "dark": dark, "white": white}

    def spectra(trial, n, t0, dtype):
        rows = []
        for i in range(n):
            c = rng.uniform(0, 65535, 64)
            c = c.astype(dtype) if dtype != np.float64 else c
            t = t0 + i * 10_000_017
            rows.append(
                ("spectrometer", trial, len(want["t_ns"]), t, i, t - 5, 10.0, 1, "CLOSE", c)
            )
            want["counts"].append(c.astype(np.float64))
            want["t_ns"].append(t)
            want["trial"].append(-1 if trial is None else trial)
        s.insert_spectra(rows)

    t1 = s.begin_trial(
        t_ns=T0,
        label="kiwi/real",
        object_id="kiwi-1",
        rotation_deg=20.0,
        calibration_id=cid,
        author="tech",
    )
    s.add_phase(t1, "CLOSE", T0)
    spectra(t1, 6, T0, np.float64)
    for k, cam in enumerate(("scene", "endoscope")):
        s.insert_frames([(cam, t1, 0, T0 + k, None, 32, 24, jpeg(k))])
        want["frames"].append((cam, jpeg(k)))
    s.insert_gripper_states(
        [
            (t1, i, T0 + i * 20_000_000, 85.0 - i * 1.25, 0.0, i * 0.5, 10.0, 0, 1, 1, 0)
            for i in range(4)
        ]
    )
    s.insert_arm_states(
        [
            (
                t1,
                i,
                T0 + i * 8_000_000,
                0.1,
                -0.2,
                0.3 - i * 0.001,
                0.0,
                3.14,
                0.0,
                np.arange(6) * 0.1 + i,
                1,
                0,
            )
            for i in range(3)
        ]
    )
    s.add_event("info", "object placed", t_ns=T0 + 1, trial_id=t1)
    s.end_trial(t1, t_ns=T0 + 100_000_000, status="completed")
    spectra(None, 2, T0 + 150_000_000, np.uint16)  # between trials
    t2 = s.begin_trial(t_ns=T0 + 200_000_000, label="kiwi/fake", author="tech")
    spectra(t2, 4, T0 + 200_000_000, np.uint16)
    s.commit()  # t2 never stops: interrupted
    s.set_label(t2, "pear/fake", reason="wrong fruit", author="ana")
    s.set_label(
        t1,
        "kiwi/bruised",
        start_ns=T0 + 20_000_034,
        end_ns=T0 + 30_000_051,
        reason="bruise in view",
        author="ana",
    )
    s.exclude(t1, start_ns=T0 + 40_000_068, end_ns=T0 + 50_000_085, reason="bump")
    s.add_note("lamp flickered", trial_id=t1, t_ns=T0 + 3)
    s.close()
    want["labels"] = (
        ["kiwi/real"] * 2 + ["kiwi/bruised"] * 2 + ["kiwi/real"] * 2 + [""] * 2 + ["pear/fake"] * 4
    )
    want["excluded"] = [0] * 4 + [1] * 2 + [0] * 6
    want["t1"], want["t2"] = t1, t2
    return want


@pytest.fixture
def recorded(tmp_path):
    path = tmp_path / "rec.sgsession"
    return path, build_session(path)


def all_datasets(f: h5py.File) -> dict[str, h5py.Dataset]:
    out = {}
    f.visititems(
        lambda name, obj: out.__setitem__(name, obj) if isinstance(obj, h5py.Dataset) else None
    )
    return out


def text(ds) -> list[str]:
    return [x.decode() if isinstance(x, bytes) else x for x in ds[...].tolist()]


def test_hdf5_round_trip_gives_identical_spectra_labels_and_times(recorded, tmp_path):
    path, want = recorded
    before = path.read_bytes()
    res = export_hdf5(path, tmp_path / "out")
    assert path.read_bytes() == before
    (h5,) = res.paths
    assert h5 == tmp_path / "out" / "rec.h5"
    with h5py.File(h5, "r") as f:
        sp = f["spectra"]
        assert sp["counts"].dtype == np.float64 and sp["counts"].attrs["units"] == "counts"
        assert np.array_equal(sp["counts"][...], np.array(want["counts"]))
        assert sp["t_ns"].dtype == np.int64 and sp["t_ns"][...].tolist() == want["t_ns"]
        assert sp["trial_id"][...].tolist() == want["trial"]
        assert text(sp["label"]) == want["labels"]
        assert sp["excluded"][...].tolist() == want["excluded"]
        assert np.array_equal(sp["wavelengths_nm"][...], WL)
        assert sp["wavelengths_nm"].attrs["units"] == "nm"
        tr = f["trials"]
        assert tr["id"][...].tolist() == [want["t1"], want["t2"]]
        assert text(tr["label"]) == ["kiwi/real", "pear/fake"]
        assert text(tr["status"]) == ["completed", "interrupted"]
        assert tr["stop_ns"][...].tolist() == [T0 + 100_000_000, -1]
        assert tr["rotation_deg"][0] == 20.0 and np.isnan(tr["rotation_deg"][1])
        assert text(tr["object_id"]) == ["kiwi-1", ""]
        assert tr["n_spectrometer"][...].tolist() == [6, 4]
        for cam, data in want["frames"]:
            assert bytes(f[f"frames/{cam}/jpeg"][0]) == data
            assert f[f"frames/{cam}/trial_id"][...].tolist() == [want["t1"]]
        assert np.array_equal(f["gripper/position_mm"][...], 85.0 - np.arange(4) * 1.25)
        assert f["gripper/force_n"].attrs["units"] == "N"
        assert np.array_equal(f["arm/joints"][...], [np.arange(6) * 0.1 + i for i in range(3)])
        assert np.array_equal(f["calibration/dark"][...], want["dark"].counts)
        assert np.array_equal(f["calibration/white"][...], want["white"].counts)
        assert f["calibration/mask"][...].all()
        ev = f["annotations/label_events"]
        assert ("pear/fake", "wrong fruit", "ana") in zip(
            text(ev["new"]), text(ev["reason"]), text(ev["author"])
        )
        assert text(f["annotations/notes/text"]) == ["lamp flickered"]
        assert text(f["phases/name"]) == ["CLOSE"]
        assert f["metadata"].attrs["rig"] == "sim"
        assert f.attrs["format"] == "spectrogui-session"
        # a user needs no documentation beyond the file: every dataset says what it is
        datasets = all_datasets(f)
        assert len(datasets) > 60
        undocumented = [n for n, d in datasets.items() if not d.attrs.get("description")]
        assert not undocumented
        assert "monotonic" in f.attrs["description"]


def test_csv_export_reads_back_through_import_csv(recorded, tmp_path):
    path, want = recorded
    (out,) = export_csv(path, tmp_path / "csv").paths
    with open(out, newline="") as fh:
        header = next(csv.reader(fh))
    assert header[:5] == ["trial", "label", "t_s", "excluded", "object_id"]
    assert np.array_equal([float(h) for h in header[5:]], WL)
    res = import_spectra_csv(
        out, tmp_path / "back.sgsession", label_column="label", group_column="trial"
    )
    assert res.trials == 2 + 2  # two trials, and each row recorded outside a trial alone
    with Session.open(tmp_path / "back.sgsession", read_only=True) as s:
        sp = s.spectra()
        order = np.argsort(sp.t_ns, kind="stable")
        assert sp.t_ns[order].tolist() == want["t_ns"]
        assert np.array_equal(sp.counts[order], np.array(want["counts"]))
        labels = s.sample_labels(sp)
        assert [labels[i] or "" for i in order] == want["labels"]
        assert np.array_equal(s.wavelengths(), WL)
        assert [t.object_id for t in s.trials()][:1] == [str(want["t1"])]


def test_labcsv_export_of_a_recording_reads_back_and_says_what_it_left_out(recorded, tmp_path):
    path, want = recorded
    res = export_labcsv(path, tmp_path / "lab")
    assert any("1 sample-range label(s) and 1 exclusion" in n for n in res.notes), res.notes
    lab = tmp_path / "lab"
    assert sorted(p.name for p in (lab / "spectral").iterdir()) == [
        f"{want['t1']}.csv",
        f"{want['t2']}.csv",
    ]
    assert (lab / "img_full" / f"{want['t1']}.png").exists()
    import_labcsv(lab, tmp_path / "back.sgsession")
    with (
        Session.open(tmp_path / "back.sgsession", read_only=True) as s,
        Session.open(path, read_only=True) as orig,
    ):
        a, b = s.trials(), orig.trials()
        assert [(t.label, t.object_id, t.rotation_deg) for t in a] == [
            (t.label, t.object_id, t.rotation_deg) for t in b
        ]
        for ta, tb in zip(a, b):
            sa, sb = s.spectra(ta.id), orig.spectra(tb.id)
            assert np.array_equal(sa.counts, sb.counts) and np.array_equal(sa.t_ns, sb.t_ns)
        ga, gb = s.gripper_states(a[0].id), orig.gripper_states(b[0].id)
        assert np.array_equal(ga["position_mm"], gb["position_mm"])
        assert np.array_equal(ga["force_n"], gb["force_n"])
    with pytest.raises(SessionError, match="is not an empty folder"):
        export_labcsv(path, lab)


def test_exports_never_overwrite_and_bad_sessions_are_one_message(recorded, tmp_path):
    path, _ = recorded
    out = tmp_path / "out"
    export_hdf5(path, out)
    first = (out / "rec.h5").read_bytes()
    with pytest.raises(SessionError, match="rec.h5: already exists"):
        export_hdf5(path, out)
    assert (out / "rec.h5").read_bytes() == first
    trunc = tmp_path / "trunc.sgsession"
    data = path.read_bytes()
    trunc.write_bytes(data[: len(data) // 2])
    for exporter in (export_hdf5, export_csv, export_labcsv):
        with pytest.raises(SessionError) as err:
            exporter(trunc, tmp_path / f"x_{exporter.__name__}")
        assert "trunc.sgsession" in str(err.value) and "damaged or truncated" in str(err.value)
    assert trunc.read_bytes() == data[: len(data) // 2]
    assert not list(tmp_path.glob("x_*/*"))


def test_hdf5_export_of_a_session_being_recorded_is_a_consistent_snapshot(tmp_path):
    path = tmp_path / "live.sgsession"
    s = Session.create(path)
    s.register_stream("spectrometer", "spectrum", wavelengths=WL)
    t = s.begin_trial(t_ns=0, label="a")
    s.insert_spectra(
        [
            ("spectrometer", t, i, i, None, None, 10.0, 1, None, np.full(64, i * 1.0))
            for i in range(5)
        ]
    )
    s.commit()
    s.insert_spectra([("spectrometer", t, 9, 9, None, None, 10.0, 1, None, np.zeros(64))])
    try:  # the writer holds an uncommitted batch while we export
        (h5,) = export_hdf5(path, tmp_path / "out").paths
    finally:
        s.close()
    with h5py.File(h5, "r") as f:
        assert f["spectra/t_ns"][...].tolist() == [0, 1, 2, 3, 4]
        assert text(f["trials/status"]) == ["interrupted"]


def test_sqlite_error_inside_export_is_a_session_error(recorded, tmp_path):
    path, _ = recorded
    with sqlite3.connect(path) as c:  # a foreign tool broke a table
        c.execute("DROP TABLE arm_states")
    with pytest.raises(SessionError, match="rec.sgsession: is damaged or truncated"):
        export_hdf5(path, tmp_path / "out")
    assert not (tmp_path / "out" / "rec.h5").exists()
