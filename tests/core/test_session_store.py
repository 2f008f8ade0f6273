"""The session file: trials, samples, annotations with history, and bad files."""

from __future__ import annotations

import sqlite3

import numpy as np
import pytest

from spectrogui.core.session import SCHEMA_VERSION, Session, SessionError


def spectrum_rows(trial_id, n, t0=0, px=16, seed=0):
    rng = np.random.default_rng(seed)
    return [
        (
            "spectrometer",
            trial_id,
            i,
            t0 + i * 10_000_000,
            i,
            t0 + i * 10_000_000 - 1000,
            10.0,
            1,
            "CLOSE",
            rng.uniform(1000, 40000, px),
        )
        for i in range(n)
    ]


@pytest.fixture
def session(tmp_path):
    s = Session.create(tmp_path / "a.sgsession", metadata={"rig": "sim"})
    s.register_stream(
        "spectrometer", "spectrum", identity={"serial": "X"}, wavelengths=np.linspace(400, 1000, 16)
    )
    t1 = s.begin_trial(
        t_ns=0, label="kiwi/real", object_id="kiwi-1", rotation_deg=0.0, author="tech"
    )
    s.insert_spectra(spectrum_rows(t1, 10))
    s.add_phase(t1, "CLOSE", 0)
    s.end_trial(t1, t_ns=100_000_000, status="completed")
    t2 = s.begin_trial(t_ns=200_000_000, label="kiwi/fake", author="tech")
    s.insert_spectra(spectrum_rows(t2, 5, t0=200_000_000, seed=1))
    s.commit()
    yield s
    s.close()


def test_trials_read_back_with_labels_status_and_counts(session):
    t1, t2 = session.trials()
    assert (t1.label, t1.object_id, t1.rotation_deg, t1.status) == (
        "kiwi/real",
        "kiwi-1",
        0.0,
        "completed",
    )
    assert t1.counts == {"spectrometer": 10} and t1.duration_s == pytest.approx(0.1)
    assert t2.status == "interrupted" and t2.duration_s is None
    sp = session.spectra(t1.id)
    assert sp.counts.shape == (10, 16) and sp.phase[0] == "CLOSE"
    assert np.array_equal(sp.counts, np.stack([r[9] for r in spectrum_rows(t1.id, 10)]))
    assert session.meta["schema_version"] == SCHEMA_VERSION and session.meta["rig"] == "sim"
    assert np.allclose(session.wavelengths(), np.linspace(400, 1000, 16))


def test_relabel_is_an_event_with_history_and_can_be_reverted(session):
    t1 = session.trials()[0].id
    ev = session.set_label(t1, "pear/real", reason="wrong fruit placed", author="ana")
    assert session.trial(t1).label == "pear/real"
    hist = session.label_history(t1)
    assert [(h.old, h.new, h.author) for h in hist if h.field == "label"] == [
        (None, "kiwi/real", "tech"),
        ("kiwi/real", "pear/real", "ana"),
    ]
    rev = session.revert_label_event(ev, author="ana")
    assert session.trial(t1).label == "kiwi/real"
    assert not [h for h in session.label_history(t1) if h.id == ev][0].active
    session.revert_label_event(rev)  # undo the undo
    assert session.trial(t1).label == "pear/real"


def test_range_labels_and_exclusions(session):
    t1 = session.trials()[0].id
    session.set_label(t1, "empty", start_ns=0, end_ns=20_000_000, reason="not yet in view")
    sp = session.spectra(t1)
    labels = session.sample_labels(sp)
    assert labels[:3] == ["empty"] * 3 and labels[3:] == ["kiwi/real"] * 7
    ex = session.exclude(t1, start_ns=50_000_000, end_ns=70_000_000, reason="cable bumped")
    sp = session.spectra(t1)
    assert sp.excluded.tolist() == [False] * 5 + [True] * 3 + [False] * 2
    assert len(session.spectra(t1, include_excluded=False)) == 7
    session.revert_exclusion(ex)
    assert not session.spectra(t1).excluded.any()
    session.exclude(t1, reason="bad trial")
    assert session.trial(t1).excluded and session.spectra(t1).excluded.all()


def test_notes(session):
    t1 = session.trials()[0].id
    session.add_note("fruit slipped", trial_id=t1, t_ns=5, author="ana")
    session.add_note("lamp replaced")
    assert [n.text for n in session.notes()] == ["fruit slipped", "lamp replaced"]
    assert [n.text for n in session.notes(t1)] == ["fruit slipped"]


def test_read_only_open_sees_committed_data_while_writer_has_a_batch_pending(session):
    session.insert_spectra(spectrum_rows(None, 3, t0=900_000_000))  # not committed
    with Session.open(session.path, read_only=True) as ro:
        assert sum(len(ro.spectra(t.id)) for t in ro.trials()) == 15
        with pytest.raises(SessionError, match="read-only"):
            ro.add_note("x")
    session.commit()
    with Session.open(session.path, read_only=True) as ro:
        assert len(ro.spectra()) == 18


def test_bad_files_give_one_clear_message_and_are_not_modified(tmp_path):
    cases = {}
    (tmp_path / "empty.sgsession").write_bytes(b"")
    cases["empty.sgsession"] = "empty"
    (tmp_path / "text.sgsession").write_text("hello, not a database\n" * 10)
    cases["text.sgsession"] = "not an SQLite file"
    other = tmp_path / "other.sgsession"
    with sqlite3.connect(other) as c:
        c.execute("CREATE TABLE x (a)")
    cases["other.sgsession"] = "not a SpectroGUI session"
    good = tmp_path / "good.sgsession"
    with Session.create(good) as s:
        t = s.begin_trial(t_ns=0, label="a")
        s.insert_spectra(spectrum_rows(t, 200, px=512))
    data = good.read_bytes()
    (tmp_path / "trunc.sgsession").write_bytes(data[: len(data) // 3])
    cases["trunc.sgsession"] = "damaged or truncated"
    newer = tmp_path / "newer.sgsession"
    newer.write_bytes(data)
    with sqlite3.connect(newer) as c:
        c.execute(f"PRAGMA user_version = {SCHEMA_VERSION + 1}")
    cases["newer.sgsession"] = "newer SpectroGUI"
    for name, words in cases.items():
        path = tmp_path / name
        before = path.read_bytes()
        for ro in (True, False):
            with pytest.raises(SessionError) as err:
                Session.open(path, read_only=ro)
            assert name in str(err.value) and words in str(err.value), str(err.value)
            assert path.read_bytes() == before
    with pytest.raises(SessionError, match="does not exist"):
        Session.open(tmp_path / "missing.sgsession")


def test_refused_files_leave_no_sqlite_side_files(tmp_path):
    good = tmp_path / "good.sgsession"
    with Session.create(good) as s:
        s.begin_trial(t_ns=0, label="a")
    newer = tmp_path / "newer.sgsession"
    newer.write_bytes(good.read_bytes())
    c = sqlite3.connect(newer)
    c.execute(f"PRAGMA user_version = {SCHEMA_VERSION + 1}")
    c.commit()
    c.close()  # the last connection checkpoints and removes -wal and -shm
    trunc = tmp_path / "trunc.sgsession"
    trunc.write_bytes(good.read_bytes()[:2000])
    for path in (newer, trunc):
        before = sorted(p.name for p in tmp_path.iterdir())
        with pytest.raises(SessionError):
            Session.open(path, read_only=True)
        assert sorted(p.name for p in tmp_path.iterdir()) == before
