"""Spectra CSV in the dialects labs really write (``;`` and decimal commas, tabs, quoted
cells, formula-like labels): read back exactly, or one clear error; the input is never
modified; exports are spreadsheet-safe."""

from __future__ import annotations

import csv
import hashlib

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from spectrogui.core.session import Session, SessionError
from spectrogui.core.session.exporters import export_csv
from spectrogui.core.session.importers import import_spectra_csv

FUZZ = settings(
    max_examples=30, suppress_health_check=[HealthCheck.function_scoped_fixture], deadline=None
)

# A leading ' before = + - @ is the spreadsheet's "this is text" mark, removed on import
# (as a spreadsheet does): such a label cannot round-trip, by that convention.
LABEL = st.text(alphabet="abcxyz =+-@'|!/,;\"", min_size=1, max_size=12).filter(
    lambda s: s.strip() == s and s.strip() and not (s[0] == "'" and s[1:2] in "=+-@")
)
VALUE = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False).map(lambda v: round(v, 4))


def _number(v: float, decimal: str) -> str:
    text = repr(float(v))
    return text.replace(".", ",") if decimal == "," else text


@FUZZ
@given(
    data=st.data(),
    dialect=st.sampled_from([(",", "."), (";", "."), (";", ","), ("\t", "."), ("\t", ",")]),
    n_rows=st.integers(1, 5),
    n_wl=st.integers(1, 4),
)
def test_a_spectra_csv_in_any_common_dialect_reads_back_exactly(
    tmp_path, data, dialect, n_rows, n_wl
):
    sep, decimal = dialect
    labels = data.draw(st.lists(LABEL, min_size=n_rows, max_size=n_rows))
    values = np.array(
        data.draw(st.lists(VALUE, min_size=n_rows * n_wl, max_size=n_rows * n_wl))
    ).reshape(n_rows, n_wl)
    wl = [400.5 + 10 * k for k in range(n_wl)]
    src = tmp_path / "lab.csv"
    with open(src, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh, delimiter=sep)
        w.writerow(["label", *(_number(x, decimal) for x in wl)])
        for lab, row in zip(labels, values):
            w.writerow([lab, *(_number(v, decimal) for v in row)])
    before = hashlib.sha256(src.read_bytes()).hexdigest()
    out = tmp_path / "lab.sgsession"
    out.unlink(missing_ok=True)
    import_spectra_csv(src, out, label_column="label")
    assert hashlib.sha256(src.read_bytes()).hexdigest() == before
    with Session.open(out, read_only=True) as s:
        table = s.spectra()
        np.testing.assert_array_equal(table.counts, values)
        np.testing.assert_array_equal(s.wavelengths(), wl)
        assert [t.label for t in s.trials()] == labels


CSV_GARBAGE = st.text(alphabet='label,;\t"\n\r 0123456789.,e-+nNaI=', max_size=120)


@FUZZ
@given(text=CSV_GARBAGE)
def test_any_csv_text_imports_or_is_one_session_error(tmp_path, text):
    src = tmp_path / "g.csv"
    src.write_text(text, encoding="utf-8", newline="")
    before = src.read_bytes()
    out = tmp_path / "g.sgsession"
    try:
        import_spectra_csv(src, out, label_column="label")
    except SessionError as err:
        assert str(err).startswith(str(src)) or str(err).startswith(str(out)), err
        assert not out.exists()
    else:
        Session.open(out, read_only=True).close()
        out.unlink()
    assert src.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["g.csv"]


def test_a_semicolon_file_with_decimal_commas_is_detected_and_said(tmp_path):
    src = tmp_path / "eu.csv"
    src.write_text("label;trial;400;401,5\nkiwi;1;0,25;1,5\nplum;2;2,0;3,75\n", encoding="utf-8")
    res = import_spectra_csv(src, tmp_path / "eu.sgsession", label_column="label")
    assert any("';' separated, decimal comma" in n for n in res.notes)
    with Session.open(tmp_path / "eu.sgsession", read_only=True) as s:
        np.testing.assert_array_equal(s.spectra().counts, [[0.25, 1.5], [2.0, 3.75]])
        np.testing.assert_array_equal(s.wavelengths(), [400.0, 401.5])


def test_a_wrong_separator_error_names_the_option_that_fixes_it(tmp_path):
    src = tmp_path / "x.csv"
    src.write_text("label|400|500\nkiwi|1|2\n", encoding="utf-8")
    with pytest.raises(SessionError, match=r"--sep"):
        import_spectra_csv(src, tmp_path / "x.sgsession", label_column="label", sep=",")


def test_formula_like_labels_are_exported_spreadsheet_safe_and_read_back(tmp_path):
    src = tmp_path / "f.csv"
    src.write_text("label,400\n=cmd|'/c calc'!A1,1\n@SUM(A1),2\n-1.5,3\nkiwi,4\n")
    import_spectra_csv(src, tmp_path / "f.sgsession", label_column="label")
    (path,) = export_csv(tmp_path / "f.sgsession", tmp_path / "out").paths
    cells = [row[1] for row in csv.reader(open(path, encoding="utf-8"))][1:]
    assert cells == ["'=cmd|'/c calc'!A1", "'@SUM(A1)", "-1.5", "kiwi"]
    import_spectra_csv(path, tmp_path / "back.sgsession", label_column="label")
    with Session.open(tmp_path / "back.sgsession", read_only=True) as s:
        assert [t.label for t in s.trials()] == ["=cmd|'/c calc'!A1", "@SUM(A1)", "-1.5", "kiwi"]


def test_a_lab_folder_whose_spectral_is_a_file_is_refused_not_imported_empty(tmp_path):
    from spectrogui.core.session.importers import import_labcsv

    src = tmp_path / "lab"
    (src / "finger_pos").mkdir(parents=True)
    (src / "finger_pos" / "1.csv").write_text("time,pos,force\n0,1,2\n")
    (src / "spectral").write_text("not a folder")
    with pytest.raises(SessionError, match="spectral.*is a file"):
        import_labcsv(src, tmp_path / "lab.sgsession")
    assert not (tmp_path / "lab.sgsession").exists()
