"""Importers: the lab's CSV layout, generic spectra CSV and the SLURP dataset.

What a user would notice: the right trials, labels, spectra (to the float) and times; one
clear message naming the file for every bad input, with the input untouched and no output
file left behind; lab layout import -> export -> import gives the same session.
"""

from __future__ import annotations

import csv
import io
import json
import tempfile
from decimal import Decimal
from pathlib import Path

import cv2
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from spectrogui.core.session import Session, SessionError
from spectrogui.core.session.exporters import export_labcsv
from spectrogui.core.session.importers import (
    import_labcsv,
    import_slurp,
    import_spectra_csv,
    seconds_to_ns,
    trial_attributes,
)
from spectrogui.core.spectra.calibration import Calibration, Reference
from tests.conftest import shared_data


# ------------------------------------------------------------------------------- helpers
def snapshot(root: Path) -> dict[str, bytes]:
    """Every file under ``root`` (or the file itself) with its bytes."""
    if root.is_file():
        return {root.name: root.read_bytes()}
    return {
        str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()
    }


def leftovers(folder: Path) -> list[str]:
    """Files in ``folder``, without the -wal/-shm files a read-only SQLite open leaves."""
    return sorted(p.name for p in folder.iterdir() if not p.name.endswith(("-wal", "-shm")))


def write_csv(path: Path, header, rows) -> Path:
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(header)
        w.writerows(rows)
    return path


def make_image(h=48, w=64, seed=0) -> np.ndarray:
    """A smooth BGR test picture (JPEG keeps smooth pictures within a few grey levels)."""
    yy, xx = np.mgrid[0:h, 0:w]
    img = np.stack([xx * 255 / w, yy * 255 / h, 128 + 60 * np.sin((xx + yy + seed) / 9)], -1)
    return img.astype(np.uint8)


LAB_IDS = ("1", "2", "10")
LAB_WL = [338.35 + 0.34120505 * p + 3.1205e-5 * p * p for p in range(0, 400, 10)]


def make_lab_dataset(root: Path, *, labels=True, seed=0) -> dict:
    """A small dataset in the lab's layout; returns what was written, per sample id."""
    rng = np.random.default_rng(seed)
    for folder in ("spectral", "finger_pos", "torque", "img_close", "img_full"):
        (root / folder).mkdir(parents=True, exist_ok=True)
    truth = {}
    for k, sid in enumerate(LAB_IDS):
        n = 4 + k
        counts = rng.uniform(0, 65535, (n, len(LAB_WL)))
        times = [f"{1650000000 + 100 * k}.{rng.integers(0, 10**9):09d}" for _ in range(n)]
        times.sort()
        index = [100 * k + i for i in range(n)]
        write_csv(
            root / "spectral" / f"{sid}.csv",
            ["", "time", *map(repr, LAB_WL)],
            [[index[i], times[i], *map(repr, counts[i].tolist())] for i in range(n)],
        )
        fin_t = [f"{1650000000 + 100 * k - 1}.{i:03d}5" for i in range(6)]
        pos = rng.uniform(0, 85, 6)
        force = rng.uniform(0, 20, 6)
        write_csv(
            root / "finger_pos" / f"{sid}.csv",
            ["time", "pos", "force"],
            [[fin_t[i], repr(float(pos[i])), repr(float(force[i]))] for i in range(6)],
        )
        torque = None
        if sid != "10":
            torque = rng.normal(0, 1, (3, 3))
            tor_t = [f"{1650000000 + 100 * k}.{i}25" for i in range(3)]
            write_csv(
                root / "torque" / f"{sid}.csv",
                ["time", "x", "y", "z"],
                [[tor_t[i], *map(repr, torque[i].tolist())] for i in range(3)],
            )
        close, full = make_image(seed=k), make_image(60, 80, seed=10 + k)
        (root / "img_close" / f"{sid}.png").write_bytes(cv2.imencode(".png", close)[1])
        if sid != "10":
            (root / "img_full" / f"{sid}.png").write_bytes(cv2.imencode(".png", full)[1])
        truth[sid] = dict(
            counts=counts,
            times=times,
            index=index,
            pos=pos,
            force=force,
            fin_t=fin_t,
            torque=torque,
            close=close,
            full=full if sid != "10" else None,
        )
    if labels:
        write_csv(
            root / "labels.csv",
            ["id", "label", "object_id", "rotation_deg"],
            [["1", "apple/real", "apple-1", "0"], ["2", "apple/fake", "apple-f", "20"]],
        )
    return truth


def ns(text: str) -> int:
    return int(Decimal(text) * 10**9)


def device_seq(s: Session, trial_id: int) -> list:
    return [
        r[0]
        for r in s.conn.execute(
            "SELECT device_seq FROM spectra WHERE trial_id=? ORDER BY id", (trial_id,)
        )
    ]


def rgb_to_bgr(img: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(img, cv2.COLOR_RGB2BGR)


# ------------------------------------------------------------------------------- lab layout
def test_labcsv_import_keeps_every_value_of_the_layout(tmp_path):
    src = tmp_path / "lab"
    truth = make_lab_dataset(src)
    before = snapshot(src)
    res = import_labcsv(src, tmp_path / "lab.sgsession")
    assert snapshot(src) == before
    assert res.trials == 3 and res.samples["spectrometer"] == 4 + 5 + 6
    with Session.open(tmp_path / "lab.sgsession", read_only=True) as s:
        trials = s.trials()
        # natural order of sample ids, one trial each, labels from labels.csv
        assert [t.source for t in trials] == ["spectral/1.csv", "spectral/2.csv", "spectral/10.csv"]
        assert [(t.label, t.object_id, t.rotation_deg) for t in trials] == [
            ("apple/real", "apple-1", 0.0),
            ("apple/fake", "apple-f", 20.0),
            (None, None, None),
        ]
        assert all(t.status == "completed" for t in trials)
        assert np.array_equal(s.wavelengths(), np.array(LAB_WL))
        for t, sid in zip(trials, LAB_IDS):
            want = truth[sid]
            sp = s.spectra(t.id)
            assert np.array_equal(sp.counts, want["counts"])  # to the float
            assert sp.t_ns.tolist() == [ns(x) for x in want["times"]]  # to the ns
            assert device_seq(s, t.id) == want["index"]
            g = s.gripper_states(t.id)
            assert g["t_ns"].tolist() == [ns(x) for x in want["fin_t"]]
            assert np.array_equal(g["position_mm"], want["pos"])
            assert np.array_equal(g["force_n"], want["force"])
            torque = [json.loads(m) for _t, kind, _s, m in s.events(t.id) if kind == "torque"]
            if want["torque"] is None:
                assert torque == []
            else:
                assert np.array_equal([[v["x"], v["y"], v["z"]] for v in torque], want["torque"])
            # the trial spans every time in its files (finger data starts a second early)
            assert t.start_ns == ns(want["fin_t"][0])
            assert t.started_at == pytest.approx(t.start_ns / 1e9)
            ((close_id, _),) = s.frame_index(t.id, "endoscope")
            diff = np.abs(rgb_to_bgr(s.frame_image(close_id)).astype(int) - want["close"])
            assert diff.mean() < 1.5 and diff.max() < 24
            assert len(s.frame_index(t.id, "scene")) == (0 if want["full"] is None else 1)


def test_labcsv_label_option_labels_every_trial_and_wins_over_labels_csv(tmp_path):
    src = tmp_path / "lab"
    make_lab_dataset(src)
    res = import_labcsv(src, tmp_path / "a.sgsession", label="kiwi/real")
    assert any("labels.csv ignored" in n for n in res.notes)
    with Session.open(tmp_path / "a.sgsession", read_only=True) as s:
        assert [t.label for t in s.trials()] == ["kiwi/real"] * 3
    (src / "labels.csv").unlink()
    import_labcsv(src, tmp_path / "b.sgsession")
    with Session.open(tmp_path / "b.sgsession", read_only=True) as s:
        assert [t.label for t in s.trials()] == [None] * 3


def session_digest(s: Session) -> dict:
    """Everything of a lab-layout session except frame pixels (compared separately)."""
    out = {"wl": s.wavelengths().tolist(), "trials": []}
    for t in s.trials():
        sp = s.spectra(t.id)
        g = s.gripper_states(t.id)
        out["trials"].append(
            dict(
                label=t.label,
                object_id=t.object_id,
                rotation=t.rotation_deg,
                status=t.status,
                start=t.start_ns,
                stop=t.stop_ns,
                started_at=t.started_at,
                counts=t.counts,
                sid=Path(t.source).stem,
                spectra=sp.counts.tolist(),
                t_ns=sp.t_ns.tolist(),
                device_seq=device_seq(s, t.id),
                gripper={k: g[k].tolist() for k in ("t_ns", "position_mm", "force_n")},
                events=s.events(t.id),
                frames={
                    st: [ts for _i, ts in s.frame_index(t.id, st)] for st in ("scene", "endoscope")
                },
            )
        )
    return out


def frames_of(s: Session) -> list[np.ndarray]:
    return [
        s.frame_image(i)
        for t in s.trials()
        for st in ("scene", "endoscope")
        for i, _ in s.frame_index(t.id, st)
    ]


def test_labcsv_import_export_import_is_identical(tmp_path):
    src = tmp_path / "lab"
    make_lab_dataset(src)
    import_labcsv(src, tmp_path / "one.sgsession")
    export_labcsv(tmp_path / "one.sgsession", tmp_path / "exported")
    import_labcsv(tmp_path / "exported", tmp_path / "two.sgsession")
    with (
        Session.open(tmp_path / "one.sgsession", read_only=True) as one,
        Session.open(tmp_path / "two.sgsession", read_only=True) as two,
    ):
        d1, d2 = session_digest(one), session_digest(two)
        assert d1 == d2
        assert len(d1["trials"]) == 3 and d1["trials"][0]["label"] == "apple/real"
        # images: JPEG in the session, so equal within a few grey levels, not bit-exact
        f1, f2 = frames_of(one), frames_of(two)
        assert len(f1) == len(f2) == 5
        for a, b in zip(f1, f2):
            diff = np.abs(a.astype(int) - b.astype(int))
            assert a.shape == b.shape and diff.mean() < 1.0 and diff.max() < 16
    # the exported layout is the original one, and exporting again gives the same text
    exported = snapshot(tmp_path / "exported")
    assert {k for k in exported if k.endswith(".csv")} == {
        k for k in snapshot(src) if k.endswith(".csv")
    }
    export_labcsv(tmp_path / "two.sgsession", tmp_path / "again")
    again = snapshot(tmp_path / "again")
    assert {k: v for k, v in again.items() if k.endswith(".csv")} == {
        k: v for k, v in exported.items() if k.endswith(".csv")
    }
    orig = cv2.imread(str(src / "img_close" / "2.png"))
    back = cv2.imread(str(tmp_path / "exported" / "img_close" / "2.png"))
    assert np.abs(orig.astype(int) - back.astype(int)).mean() < 1.5


@pytest.mark.parametrize(
    "case, words",
    [
        ("not_layout", "not the lab's recording layout"),
        ("other_wavelengths", "other wavelengths than spectral/1.csv"),
        ("no_time", "no 'time' column"),
        ("bad_wavelength", "is not a wavelength"),
        ("nan", "line 3, column 'force'"),
        ("bad_time", "not a finite time in seconds"),
        ("finger_no_force", "no 'force' column"),
        ("bad_png", "is not a PNG image"),
        ("broken_png", "damaged PNG"),
        ("labels_twice", "listed twice"),
        ("file_not_folder", "is a file"),
    ],
)
def test_labcsv_bad_input_is_one_clear_message(tmp_path, case, words):
    src = tmp_path / "lab"
    make_lab_dataset(src)
    bad = {
        "not_layout": None,
        "file_not_folder": None,
        "other_wavelengths": "spectral/2.csv",
        "no_time": "spectral/1.csv",
        "bad_wavelength": "spectral/1.csv",
        "nan": "finger_pos/2.csv",
        "bad_time": "torque/1.csv",
        "finger_no_force": "finger_pos/1.csv",
        "bad_png": "img_close/1.png",
        "broken_png": "img_full/2.png",
        "labels_twice": "labels.csv",
    }[case]
    if case == "not_layout":
        src = tmp_path / "empty_dir"
        src.mkdir()
    elif case == "file_not_folder":
        src = src / "labels.csv"
    elif case == "other_wavelengths":
        text = (src / bad).read_text().splitlines()
        text[0] = text[0].replace(repr(LAB_WL[3]), "555.5")
        (src / bad).write_text("\n".join(text) + "\n")
    elif case == "no_time":
        (src / bad).write_text((src / bad).read_text().replace(",time,", ",t,", 1))
    elif case == "bad_wavelength":
        (src / bad).write_text((src / bad).read_text().replace(repr(LAB_WL[5]), "wl5", 1))
    elif case == "nan":
        lines = (src / bad).read_text().splitlines()
        lines[2] = ",".join(lines[2].split(",")[:2] + ["nan"])
        (src / bad).write_text("\n".join(lines) + "\n")
    elif case == "bad_time":
        (src / bad).write_text("time,x,y,z\n1e999999,1,2,3\n")
    elif case == "finger_no_force":
        (src / bad).write_text("time,pos\n1.0,2.0\n")
    elif case == "bad_png":
        (src / bad).write_bytes(b"GIF89a not a png")
    elif case == "broken_png":
        (src / bad).write_bytes((src / bad).read_bytes()[:60])
    elif case == "labels_twice":
        (src / bad).write_text("id,label\n1,a\n1,b\n")
    before = snapshot(src)
    out = tmp_path / "out" / "x.sgsession"
    with pytest.raises(SessionError) as err:
        import_labcsv(src, out)
    msg = str(err.value)
    assert words in msg, msg
    assert "\n" not in msg
    named = Path(bad).name if bad and case != "not_layout" else src.name
    assert named in msg, msg
    assert snapshot(src) == before
    assert not out.exists() and (not out.parent.exists() or leftovers(out.parent) == [])


# ----------------------------------------------------------------------- generic spectra CSV
def spectra_csv(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


def test_csv_rows_are_trials_without_a_group_column(tmp_path):
    src = spectra_csv(
        tmp_path / "s.csv",
        "sample,label,400,500.5,600 nm,operator\n"
        "a,kiwi,1.5,2.25,3e3,ann\n"
        "b,pear,4,5,6,bob\n"
        "c,,7,8,9.000000000000001,ann\n",
    )
    res = import_spectra_csv(src, tmp_path / "s.sgsession", label_column="label")
    assert any("'sample'" in n and "'operator'" in n for n in res.notes), res.notes
    with Session.open(tmp_path / "s.sgsession", read_only=True) as s:
        trials = s.trials()
        assert [(t.label, t.counts) for t in trials] == [
            ("kiwi", {"spectrometer": 1}),
            ("pear", {"spectrometer": 1}),
            (None, {"spectrometer": 1}),
        ]
        assert s.wavelengths().tolist() == [400.0, 500.5, 600.0]
        sp = s.spectra()
        assert sp.counts.tolist() == [[1.5, 2.25, 3000.0], [4, 5, 6], [7, 8, 9.000000000000001]]
        assert len(set(sp.t_ns.tolist())) == 3


def test_csv_groups_become_trials_and_each_row_keeps_its_label(tmp_path):
    src = spectra_csv(
        tmp_path / "g.csv",
        "obj,cls,t,700,600,500\n"
        "x,kiwi,0.5,1,2,3\n"
        "y,pear,0.6,4,5,6\n"
        "x,kiwi,0.7,7,8,9\n"
        "x,lime,0.8,10,11,12\n",
    )
    res = import_spectra_csv(
        src, tmp_path / "g.sgsession", label_column="cls", group_column="obj", time_column="t"
    )
    assert any("sorted" in n for n in res.notes)
    with Session.open(tmp_path / "g.sgsession", read_only=True) as s:
        tx, ty = s.trials()
        assert (tx.object_id, tx.label, tx.counts) == ("x", "kiwi", {"spectrometer": 3})
        assert (ty.object_id, ty.label) == ("y", "pear")
        assert (tx.start_ns, tx.stop_ns) == (500_000_000, 800_000_000)
        sp = s.spectra(tx.id)
        # wavelengths sorted increasing, values moved with their columns
        assert s.wavelengths().tolist() == [500.0, 600.0, 700.0]
        assert sp.counts.tolist() == [[3, 2, 1], [9, 8, 7], [12, 11, 10]]
        assert s.sample_labels(sp) == ["kiwi", "kiwi", "lime"]
        assert sp.t_ns.tolist() == [500_000_000, 700_000_000, 800_000_000]


def test_csv_same_group_same_time_two_labels_is_refused(tmp_path):
    src = spectra_csv(tmp_path / "c.csv", "g,label,t_s,400\na,x,1,1\na,y,1,2\n")
    with pytest.raises(SessionError, match="lines 2 and 3 .* same time"):
        import_spectra_csv(src, tmp_path / "c.sgsession", label_column="label", group_column="g")
    assert leftovers(tmp_path) == ["c.csv"]


BAD_CSV = {
    "ragged": ("label,400,500\na,1,2\nb,3\n", "line 3 has 2 fields but the header has 3"),
    "non_numeric_header": ("label,400,5OO,600\na,1,2,3\n", "'5OO' looks like a wavelength"),
    "word_among_wavelengths": (
        "label,400,abc,600\na,1,2,3\n",
        "'abc' sits among the wavelength columns",
    ),
    "duplicate_wavelength": (
        "label,400,500,400.0\na,1,2,3\n",
        "wavelength 400 nm twice (columns '400' and '400.0')",
    ),
    "nan": ("label,400,500\na,1,2\nb,nan,4\n", "line 3, column '400'"),
    "inf": ("label,400,500\na,1,-inf\n", "line 2, column '500': the value '-inf' is not finite"),
    "not_a_number": (
        "label,400,500\na,1,two\n",
        "line 2, column '500': the value 'two' is not a number",
    ),
    "empty_value": ("label,400,500\na,1,\n", "line 2, column '500': the value is empty"),
    "missing_label": (
        "name,kind,400,500\na,b,1,2\n",
        "no label column 'label' (--label-column); its columns are: 'name', 'kind', '400', '500'",
    ),
    "empty": ("", "is empty"),
    "blank": ("\n \n\n", "is empty"),
    "header_only": ("label,400,500\n", "has a header but no spectra"),
    "no_wavelengths": ("label,colour\na,red\n", "has no wavelength columns"),
    "zero_wavelength": ("label,0,500\na,1,2\n", "is not a wavelength"),
    "negative_wavelength": ("label,-400,500\na,1,2\n", "is not a wavelength"),
    "infinite_wavelength": ("label,1e999,500\na,1,2\n", "is not a wavelength"),
    "two_label_columns": ("label,label,400\na,b,1\n", "2 columns named 'label'"),
    "unclosed_quote": ('label,400\n"a,1\n' + "x" * 200_000 + "\n", "not a readable CSV"),
}


@pytest.mark.parametrize("case", sorted(BAD_CSV))
def test_csv_bad_input_is_one_clear_message(tmp_path, case):
    text, words = BAD_CSV[case]
    src = spectra_csv(tmp_path / f"{case}.csv", text)
    before = src.read_bytes()
    with pytest.raises(SessionError) as err:
        import_spectra_csv(src, tmp_path / "out.sgsession", label_column="label")
    msg = str(err.value)
    assert msg.startswith(str(src) + ": ") and words in msg, msg
    assert "\n" not in msg
    assert src.read_bytes() == before
    assert leftovers(tmp_path) == [src.name]


@pytest.mark.parametrize(
    "data, words",
    [
        (b"label,400\n\x00\x01\x02garbage\xff\xfe", "binary data"),
        ("label,400\ncafé,1\n".encode("latin-1"), "is not UTF-8 text (byte 0xe9"),
        (bytes(range(256)) * 4, "binary data"),
        ("\ufefflabel,400\na,1\n".encode(), None),  # a BOM is fine
    ],
)
def test_csv_binary_and_non_utf8_files(tmp_path, data, words):
    src = tmp_path / "b.csv"
    src.write_bytes(data)
    if words is None:
        import_spectra_csv(src, tmp_path / "b.sgsession", label_column="label")
        with Session.open(tmp_path / "b.sgsession", read_only=True) as s:
            assert s.trials()[0].label == "a"
        return
    with pytest.raises(SessionError) as err:
        import_spectra_csv(src, tmp_path / "b.sgsession", label_column="label")
    assert str(err.value).startswith(f"{src}: ") and words in str(err.value), str(err.value)
    assert src.read_bytes() == data and leftovers(tmp_path) == ["b.csv"]


def test_csv_missing_group_column_lists_the_columns_and_existing_output_is_kept(tmp_path):
    src = spectra_csv(tmp_path / "s.csv", "label,400\na,1\n")
    with pytest.raises(SessionError, match=r"no group column 'obj' .*'label', '400'"):
        import_spectra_csv(src, tmp_path / "o.sgsession", label_column="label", group_column="obj")
    existing = tmp_path / "o.sgsession"
    existing.write_bytes(b"precious")
    with pytest.raises(SessionError, match="already exists"):
        import_spectra_csv(src, existing, label_column="label")
    assert existing.read_bytes() == b"precious"
    with pytest.raises(SessionError, match="does not exist"):
        import_spectra_csv(tmp_path / "nope.csv", tmp_path / "n.sgsession", label_column="x")


# ---------------------------------------------------------------------------------- fuzzing
CSV_ALPHABET = st.sampled_from(
    list("0123456789.,-+eE\n\r\"' ;\tabnmlNIafiy_")
    + ["nan", "inf", "400", "label", "g", "1e999", "\x00", "é"]
)
CELLS = st.sampled_from(
    [
        "1",
        "2.5",
        "",
        "x",
        "nan",
        "-3",
        "1e5",
        "400",
        "a",
        "inf",
        " 7 ",
        "1e999",
        '"4,5"',
        "0.1",
        "é",
    ]
)


@st.composite
def tables(draw, header_tokens, required):
    """Mostly well-formed CSV text: the ``required`` columns and a few wavelengths, then
    random mutations of headers and cells (so the deep checks are reached too)."""
    wl = draw(
        st.lists(
            st.sampled_from(["400", "450.5", "500", "600 nm", "7e2", "800"]),
            min_size=1,
            max_size=4,
            unique=True,
        )
    )
    header = [*required, *wl]
    for _ in range(draw(st.sampled_from([0, 0, 0, 1, 2]))):
        i = draw(st.integers(0, len(header)))
        header.insert(i, draw(st.sampled_from(header_tokens)))
    n = len(header)
    good = st.lists(
        st.sampled_from(["1", "2.5", "-3", "1e5", "0.1", "a", "b"]), min_size=n, max_size=n
    )
    row = st.one_of(
        good, good, good, st.lists(CELLS, min_size=n, max_size=n), st.lists(CELLS, max_size=n + 1)
    )
    rows = draw(st.lists(row, min_size=draw(st.sampled_from([0, 1, 1, 1])), max_size=5))
    sep = draw(st.sampled_from([",", ",", ",", "\t", ";"]))
    eol = draw(st.sampled_from(["\n", "\r\n"]))
    return eol.join(sep.join(r) for r in [header, *rows]) + draw(st.sampled_from(["", eol]))


CSV_HEADERS = [
    "label",
    "label",
    "g",
    "g",
    "400",
    "500.5",
    "600 nm",
    "400.0",
    "5OO",
    "abc",
    "",
    "-1",
    "0",
    "1e999",
    "t_s",
    "nan",
    "700",
    "800",
]
LAB_HEADERS = [
    "",
    "time",
    "time",
    "400",
    "500.5",
    "600 nm",
    "400.0",
    "5OO",
    "abc",
    "-1",
    "1e999",
    "700",
    "800",
    "pos",
    "force",
]


def texts(header_tokens, required):
    return st.one_of(
        st.lists(CSV_ALPHABET, max_size=120).map("".join),
        st.text(max_size=200),
        tables(header_tokens, required),
        tables(header_tokens, required),
    )


def _fuzz_one(data: bytes, run) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        src = tmp / "in.csv"
        src.write_bytes(data)
        out = tmp / "out.sgsession"
        try:
            res = run(src, out)
        except SessionError as err:
            assert err.path is not None and str(err).count("\n") == 0
            assert not out.exists()
        else:
            with Session.open(out, read_only=True) as s:
                assert len(s.trials()) == res.trials
                assert s.counts().get("spectrometer", 0) == res.samples["spectrometer"]
        assert src.read_bytes() == data
        assert leftovers(tmp) in (["in.csv"], ["in.csv", "out.sgsession"])


@settings(
    deadline=None, suppress_health_check=[HealthCheck.too_slow]
)  # examples: conftest FUZZ_EXAMPLES
@given(
    st.one_of(texts(CSV_HEADERS, ["label", "g"]).map(str.encode), st.binary(max_size=300)),
    st.booleans(),
)
def test_fuzz_spectra_csv_gives_a_session_or_one_clear_error(data, grouped):
    _fuzz_one(
        data,
        lambda src, out: import_spectra_csv(
            src, out, label_column="label", group_column="g" if grouped else None
        ),
    )


@settings(
    deadline=None, suppress_health_check=[HealthCheck.too_slow]
)  # examples: conftest FUZZ_EXAMPLES
@given(
    st.one_of(texts(LAB_HEADERS, ["", "time"]).map(str.encode), st.binary(max_size=300)),
    st.one_of(
        texts(LAB_HEADERS, ["time", "pos", "force"]).map(str.encode), st.binary(max_size=100)
    ),
)
def test_fuzz_lab_layout_gives_a_session_or_one_clear_error(spectral, finger):
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        src = tmp / "lab"
        (src / "spectral").mkdir(parents=True)
        (src / "finger_pos").mkdir()
        (src / "spectral" / "1.csv").write_bytes(spectral)
        (src / "finger_pos" / "1.csv").write_bytes(finger)
        (src / "finger_pos" / "2.csv").write_bytes(b"time,pos,force\n1,2,3\n")
        before = snapshot(src)
        out = tmp / "out.sgsession"
        try:
            res = import_labcsv(src, out)
        except SessionError as err:
            assert err.path is not None and "\n" not in str(err)
            assert not out.exists()
        else:
            with Session.open(out, read_only=True) as s:
                assert [t.source for t in s.trials()] == ["spectral/1.csv", "finger_pos/2.csv"]
                assert res.trials == 2
        assert snapshot(src) == before
        assert leftovers(tmp) in (["lab"], ["lab", "out.sgsession"])


def test_seconds_to_ns_is_exact_and_refuses_nonsense():
    assert seconds_to_ns("1650000000.123456789") == 1_650_000_000_123_456_789
    assert seconds_to_ns(" -0.5 ") == -500_000_000
    assert seconds_to_ns("1e-10") == 0
    for bad in ("nan", "inf", "", "1e999999999", "0x10", "1,5"):
        assert seconds_to_ns(bad) is None, bad


# ------------------------------------------------------------------------------------ SLURP
#: The container/content table as the SLURP README states it (independent of the importer).
SLURP_MATERIAL = {
    **dict.fromkeys("ABC", "Silicone"),
    **dict.fromkeys("DEFGH", "PP"),
    "I": "HDPE",
    "J": "Acrylic",
    "K": "Styrofoam",
    "L": "PET",
    **dict.fromkeys("MN", "Glass"),
    "O": "Aluminum",
    "P": "Stainless Steel",
    "Q": "Wood",
    "R": "Paper",
}
SLURP_CONTENT = [
    "Milk",
    "Almond Milk",
    "Vinegar",
    "Orange Juice",
    "Ketchup",
    "Soy Sauce",
    "Water",
    "Sugar Water",
    "Olive oil",
    "Vegetable Oil",
    "Liquid Soap",
    "Tylenol (PM)",
    "Ibuprofen",
    "Salt",
    "Sugar",
    "Flour",
    "Coke",
]


@pytest.fixture(scope="module")
def slurp(tmp_path_factory):
    src = shared_data("slurp")
    out = tmp_path_factory.mktemp("slurp") / "slurp.sgsession"
    before = snapshot(src)
    res = import_slurp(src, out)
    assert snapshot(src) == before  # the dataset is only read
    s = Session.open(out, read_only=True)
    yield src, res, s
    s.close()


def test_slurp_gives_276_trials_8280_spectra_with_material_and_content(slurp):
    src, res, s = slurp
    files = sorted((src / "data" / "container_content").glob("*.csv"))
    assert len(files) == 276
    trials = s.trials()
    assert len(trials) == 276 and res.trials == 276
    assert s.counts() == {"spectrometer": 8280, "mantispectra": 8280}
    attrs = trial_attributes(s)
    by_id = {Path(t.source).stem: t for t in trials}
    assert set(by_id) == {f.stem for f in files}
    for f in files:
        t = by_id[f.stem]
        letter, number = f.stem[0], f.stem[1:]
        assert t.label == SLURP_MATERIAL[letter], f.stem
        assert t.object_id == letter  # the physical container
        assert attrs[t.id]["material"] == SLURP_MATERIAL[letter]
        assert attrs[t.id]["content"] == (SLURP_CONTENT[int(number)] if number else "Empty")
        assert t.source == f"data/container_content/{f.name}"
        assert t.counts == {"spectrometer": 30, "mantispectra": 30} and t.status == "completed"


def test_slurp_spectra_are_the_files_counts_on_the_readme_axis(slurp):
    src, _res, s = slurp
    by_id = {Path(t.source).stem: t.id for t in s.trials()}
    wl = s.wavelengths()
    assert wl.size == 287
    assert np.array_equal(wl, np.linspace(340, 850, 288)[1:])  # Pixel k -> axis[k - 1]
    for f in sorted((src / "data" / "container_content").glob("*.csv")):
        rows = list(csv.reader(io.StringIO(f.read_text())))
        head, body = rows[0], np.array(rows[1:], dtype=float)
        px = [i for i, h in enumerate(head) if h.startswith("Pixel ")]
        ch = [i for i, h in enumerate(head) if h.startswith("Channel_")]
        sp = s.spectra(by_id[f.stem])
        assert np.array_equal(sp.counts, body[:, px]), f.name
        assert np.array_equal(sp.integration_ms, body[:, head.index("Integration_Time")])
        assert np.array_equal(
            s.spectra(by_id[f.stem], stream="mantispectra").counts, body[:, ch]
        ), f.name
    assert s.streams()["mantispectra"]["identity"]["channels"][0] == "Channel_1"


def test_slurp_references_are_the_calibration_aligned_by_column_name(slurp):
    src, _res, s = slurp
    cal = Calibration.from_dict(s.calibration())
    black = s.meta["hamamatsu_black_reference"]
    for kind, name in (("white", "hamamatsu_white_ref.csv"), ("dark", "hamamatsu_black_ref.csv")):
        rows = list(csv.reader(io.StringIO((src / "calibration" / name).read_text())))
        head, body = rows[0], np.array(rows[1:], dtype=float)
        assert head[0] == "Pixel 1"
        want = body[:, head.index("Pixel 2") : head.index("Pixel 288") + 1].mean(axis=0)
        ref = cal.white if kind == "white" else Reference.from_dict(black)
        assert ref.counts.shape == (287,)
        assert np.allclose(ref.counts, want, rtol=0, atol=1e-9), kind
        assert ref.n_scans == body.shape[0] and ref.integration_time_ms == 15.0
    # the dark is the data's floor (as load_slurp takes it), not the black reference
    floor = np.min([s.spectra(t.id).counts.min(axis=0) for t in s.trials()], axis=0)
    assert np.array_equal(cal.dark.counts, floor)
    # every trial points at it, and it turns the data into sane reflectance where usable
    tid = s.trials()[0].id
    row = s.conn.execute("SELECT calibration_id FROM trials WHERE id=?", (tid,)).fetchone()
    assert row[0] is not None
    r = cal.reflectance(s.spectra(tid).counts, integration_time_ms=15.0)
    assert np.nanmedian(r) > 0 and np.nanmax(np.abs(r)) < 50
