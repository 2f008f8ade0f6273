"""The review's Qt-free logic: timelines, waterfall resampling, filters, class statistics,
annotation rows, trial snapshots and following a growing session."""

from __future__ import annotations

import time

import cv2
import numpy as np
import pytest

from spectrogui.core.review import (
    RAW,
    REFLECTANCE,
    SessionFollower,
    TrialFilter,
    class_overview,
    count_in_range,
    display_values,
    excluded_intervals,
    exclusion_rows,
    label_choices,
    label_rows,
    load_trial,
    mean_and_spread,
    nearest_index,
    nearest_indices,
    note_rows,
    phase_bands,
    session_calibration,
    step_index,
    summarize,
    to_seconds,
    waterfall,
)
from spectrogui.core.session import Session
from spectrogui.core.session.models import Exclusion
from spectrogui.core.spectra.calibration import Calibration, Reference
from spectrogui.core.taxonomy.classes import default_taxonomy

PHASES = ("CLOSE", "LIFT", "HOLD", "RELEASE")
T0 = 5_000_000_000  # trials start at 5 s on the monotonic clock, then every 10 s
DT_NS = 50_000_000  # one spectrum every 50 ms
INTEGRATION_MS = 10.0


def class_curve(label: str, wl: np.ndarray) -> np.ndarray:
    """A smooth reflectance-like curve per class (real and fake differ in the NIR)."""
    variety, kind = label.split("/")
    seed = sum(map(ord, variety))
    vis = 0.3 + 0.2 * np.sin(wl / 60.0 + seed)
    nir = 0.7 if kind == "real" else 0.45
    step = 1 / (1 + np.exp(-(wl - 720) / 20))
    return vis * (1 - step) + nir * step


def white_counts(wl: np.ndarray) -> np.ndarray:
    return 30000 * np.exp(-0.5 * ((wl - 650) / 250) ** 2) + 2000


DARK = 1000.0


def spectrum_rows(trial_id, label, t_start, n, wl, *, first_seq=0, phase="CLOSE", rng=None):
    """``n`` spectra whose brightness rises with time (so each one differs)."""
    rng = rng or np.random.default_rng(trial_id)
    curve = class_curve(label, wl) if "/" in label else np.full(wl.size, 0.5)
    rows = []
    for i in range(n):
        k = first_seq + i
        scale = 0.4 + 0.6 * (k + 1) / (k + 10)
        counts = DARK + scale * curve * (white_counts(wl) - DARK) + rng.normal(0, 20, wl.size)
        rows.append(
            (
                "spectrometer",
                trial_id,
                k,
                t_start + k * DT_NS,
                k,
                None,
                INTEGRATION_MS,
                1,
                phase,
                counts.astype(np.float64),
            )
        )
    return rows


def jpeg(colour, text: str, w: int = 160, h: int = 120) -> bytes:
    img = np.zeros((h, w, 3), np.uint8)
    img[:] = colour
    cv2.putText(img, text, (10, h // 2), cv2.FONT_HERSHEY_SIMPLEX, 0.8, (255, 255, 255), 2)
    ok, buf = cv2.imencode(".jpg", img)
    assert ok
    return buf.tobytes()


def add_trial(
    s: Session,
    index: int,
    label: str,
    status: str | None,
    *,
    n_spectra: int,
    wl: np.ndarray,
    frames: bool = True,
) -> int:
    """A trial like the grasp sequence records: phases, spectra from CLOSE, gripper and
    arm state every 20 ms, a scene frame at the start and endoscope frames during CLOSE."""
    t0 = T0 + index * 10_000_000_000
    tid = s.begin_trial(
        t_ns=t0,
        label=label,
        object_id=f"{label.split('/')[0]}-1",
        rotation_deg=20.0 * index,
        author="tech",
    )
    close = t0 + 200_000_000
    span = n_spectra * DT_NS
    bounds = [close, close + span // 2, close + 3 * span // 4, close + span]
    for name, t in zip(PHASES, bounds):
        s.add_phase(tid, name, t)
    s.insert_spectra(spectrum_rows(tid, label, close, n_spectra, wl))
    end = close + span + 200_000_000
    grip, arm = [], []
    for k, t in enumerate(range(t0, end, 20_000_000)):
        frac = min(max((t - close) / max(span // 2, 1), 0.0), 1.0)
        grip.append(
            (
                tid,
                k,
                t,
                85.0 - 60.0 * frac,
                25.0,
                12.0 * frac,
                100.0,
                int(frac >= 1),
                1,
                int(frac < 1),
                0,
            )
        )
        lift = 0.05 if bounds[1] <= t < bounds[3] else 0.0
        arm.append((tid, k, t, 0.3, 0.0, 0.10 + lift, 0.0, 3.14, 0.0, np.zeros(6), 0, 0))
    s.insert_gripper_states(grip)
    s.insert_arm_states(arm)
    if frames:
        s.insert_frames([("scene", tid, 0, t0, 0, 160, 120, jpeg((40, 80, 160), f"S{tid}"))])
        s.insert_frames(
            [
                (
                    "endoscope",
                    tid,
                    k,
                    close + k * span // 3,
                    k,
                    160,
                    120,
                    jpeg((30 + 60 * k, 120, 40), f"E{tid}.{k}"),
                )
                for k in range(3)
            ]
        )
    if status is not None:
        s.end_trial(tid, t_ns=end, status=status)
    return tid


def make_session(
    path,
    trials=(("kiwi/real", "completed"), ("kiwi/fake", "completed"), ("banana/real", "aborted")),
    *,
    n_spectra: int = 40,
    px: int = 256,
    calibration: bool = False,
    frames: bool = True,
) -> Session:
    """A session file with a few trials of 2-3 classes; returned open for writing."""
    s = Session.create(path, metadata={"rig": "test"})
    wl = np.linspace(350.0, 1000.0, px)
    s.register_stream("spectrometer", "spectrum", wavelengths=wl)
    s.register_stream("scene", "frame")
    s.register_stream("endoscope", "frame")
    if calibration:
        dark = Reference.from_scans(
            "dark", np.full((3, px), DARK), integration_time_ms=INTEGRATION_MS
        )
        white = Reference.from_scans(
            "white", np.tile(white_counts(wl), (3, 1)), integration_time_ms=INTEGRATION_MS
        )
        s.add_calibration(Calibration(dark, white).to_dict(), t_ns=T0 - 1)
    for i, (label, status) in enumerate(trials):
        add_trial(s, i, label, status, n_spectra=n_spectra, wl=wl, frames=frames)
    s.commit()
    return s


@pytest.fixture
def session(tmp_path):
    s = make_session(tmp_path / "review.sgsession", calibration=True)
    yield s
    s.close()


# -- timeline ----------------------------------------------------------------------------------
def test_times_are_seconds_from_trial_start_and_nearest_is_exact():
    t = to_seconds(np.array([T0, T0 + 1_500_000_000], dtype=np.int64), T0)
    assert t.tolist() == [0.0, 1.5]
    times = np.array([0.0, 0.1, 0.2, 0.4])
    assert nearest_indices(times, [-1, 0.04, 0.06, 0.29, 0.31, 9]).tolist() == [0, 0, 1, 2, 3, 3]
    assert nearest_index(times, 0.15) == 1  # a tie goes to the earlier spectrum
    assert nearest_index(np.array([]), 1.0) is None


def test_step_index_stays_inside_the_trial():
    assert step_index(3, 1, 10) == 4 and step_index(9, 1, 10) == 9 and step_index(0, -1, 10) == 0
    assert step_index(None, 1, 10) == 0 and step_index(None, -1, 10) == 9
    assert step_index(2, 1, 0) is None


def test_phase_bands_last_until_the_next_phase_or_the_end():
    bands = phase_bands(
        [("CLOSE", T0 + 200_000_000), ("HOLD", T0 + 1_000_000_000)], T0, T0 + 3_000_000_000
    )
    assert [(b.name, b.start_s, b.end_s) for b in bands] == [
        ("CLOSE", 0.2, 1.0),
        ("HOLD", 1.0, 3.0),
    ]
    assert phase_bands([], T0, T0 + 1) == []


def ex(i, start, end, excluded=True, reverts=None, active=True):
    return Exclusion(i, 1, start, end, excluded, "r", "a", 0.0, reverts, active=active)


def test_excluded_intervals_apply_exclusions_and_reinclusions_in_order():
    spans = excluded_intervals(
        [ex(1, 10, 50), ex(2, 40, 80), ex(3, 20, 30, excluded=False)], 0, 100
    )
    assert spans == [(10, 20), (30, 80)]
    # a reverted exclusion and the revert itself change nothing
    assert (
        excluded_intervals(
            [ex(1, 10, 50, active=False), ex(2, 10, 50, excluded=False, reverts=1)], 0, 100
        )
        == []
    )
    assert excluded_intervals([ex(1, None, None)], 0, 100) == [(0, 100)]
    assert count_in_range(np.array([0.0, 1.0, 2.0, 3.0]), 2.5, 0.5) == 2


def test_excluded_intervals_agree_with_the_store(session):
    tid = session.trials()[0].id
    start = session.trial(tid).start_ns
    ms = 1_000_000  # boundaries between samples (every 50 ms from 200 ms)
    session.exclude(tid, start_ns=start + 410 * ms, end_ns=start + 910 * ms, reason="a")
    e2 = session.exclude(tid, start_ns=start + 1210 * ms, end_ns=start + 1510 * ms, reason="b")
    session.exclude(
        tid,
        start_ns=start + 610 * ms,
        end_ns=start + 710 * ms,
        excluded=False,
        reason="fine after all",
    )
    session.exclude(tid, start_ns=start + 1610 * ms, end_ns=start + 1710 * ms, reason="c")
    session.revert_exclusion(e2)
    table = session.spectra(tid)
    spans = excluded_intervals(session.exclusions(tid), start, session.trial(tid).stop_ns)
    inside = np.zeros(len(table), bool)
    for a, b in spans:
        inside |= (table.t_ns > a) & (table.t_ns < b)
    assert inside.any()
    assert np.array_equal(inside, table.excluded)


def test_waterfall_resamples_onto_a_uniform_grid_and_leaves_gaps_empty():
    t = np.r_[np.arange(10) * 0.1, 3.0 + np.arange(5) * 0.1]  # a 2 s gap
    wl = np.linspace(400, 1000, 64)
    values = np.tile(np.arange(t.size, dtype=float)[:, None], (1, 64))
    wf = waterfall(t, wl, values, max_cols=32)
    assert wf.image.shape[1] == 32
    assert wf.t0_s == pytest.approx(-0.05) and wf.t1_s == pytest.approx(3.45)
    rows = wf.image.shape[0]
    centres = wf.t0_s + (np.arange(rows) + 0.5) * wf.dt_s
    gap = (centres > 1.45) & (centres < 2.45)  # no spectrum within 500 ms
    assert np.isnan(wf.image[gap]).all()
    assert np.isfinite(wf.image[~gap & ((centres < 1.35) | (centres > 2.55))]).all()
    assert wf.image[0, 0] == 0 and wf.image[-1, 0] == 14
    assert wf.wl0 < 400 < 1000 < wf.wl1
    assert waterfall(np.array([]), wl, np.empty((0, 64))) is None
    # A host stall of 0.3 s (scans delivered late in a burst) is not shown as missing data.
    t = np.r_[np.arange(10) * 0.01, 0.39 + np.arange(10) * 0.01]
    wf = waterfall(t, wl, np.ones((t.size, 64)))
    assert np.isfinite(wf.image).all()


def test_waterfall_caps_its_size_for_long_trials():
    t = np.arange(20000) * 0.001
    wf = waterfall(
        t,
        np.linspace(400, 1000, 2048),
        np.random.rand(20000, 2048).astype(np.float32),
        max_rows=1000,
        max_cols=256,
    )
    assert wf.image.shape == (1000, 256)
    assert np.isfinite(wf.image).all()


# -- values --------------------------------------------------------------------------------
def test_reflectance_with_the_session_calibration_and_raw_without(session):
    cal, note = session_calibration(session.calibration())
    assert cal is not None and note == ""
    table = session.spectra(session.trials()[0].id)
    shown = display_values(table.counts, table.integration_ms, REFLECTANCE, cal)
    assert shown.kind == REFLECTANCE and shown.note == ""
    assert 0.1 < np.nanmedian(shown.values) < 1.0
    raw = display_values(
        table.counts,
        table.integration_ms,
        REFLECTANCE,
        None,
        "no calibration in this session: raw counts",
    )
    assert raw.kind == RAW and "no calibration" in raw.note
    other = display_values(table.counts, np.full(len(table), 20.0), REFLECTANCE, cal)
    assert np.isnan(other.values).all() and "another integration time" in other.note
    assert session_calibration({"format": "nope"})[0] is None


# -- filters -----------------------------------------------------------------------------------
def test_filter_by_class_and_status(session):
    trials = session.trials()
    tax = default_taxonomy()
    assert label_choices(trials, tax) == ["kiwi/real", "kiwi/fake", "banana/real"]
    assert [t.label for t in TrialFilter.of(["kiwi/fake"]).apply(trials)] == ["kiwi/fake"]
    assert [t.status for t in TrialFilter.of(statuses=["aborted"]).apply(trials)] == ["aborted"]
    assert TrialFilter.of(["kiwi/real"], ["aborted"]).apply(trials) == []
    assert TrialFilter().apply(trials) == trials
    session.set_label(trials[0].id, None, reason="unknown object")
    trials = session.trials()
    assert [t.id for t in TrialFilter.of([None]).apply(trials)] == [trials[0].id]


# -- class statistics ----------------------------------------------------------------------------
def test_mean_and_spread_ignore_nan():
    values = np.array([[1.0, np.nan, 3.0], [3.0, np.nan, 5.0]])
    mean, std = mean_and_spread(values)
    assert mean[0] == 2.0 and np.isnan(mean[1]) and mean[2] == 4.0
    assert std[0] == 1.0
    assert mean_and_spread(np.empty((0, 3)))[0].shape == (3,)


def test_class_overview_uses_included_spectra_in_reflectance(session):
    trials = session.trials()
    cal, _ = session_calibration(session.calibration())
    kiwi_real = trials[0]
    start = kiwi_real.start_ns
    session.exclude(kiwi_real.id, start_ns=start, end_ns=start + 700_000_000, reason="early")
    ov = class_overview(session, ["kiwi/real", "kiwi/fake"], calibration=cal)
    assert ov.kind == REFLECTANCE
    real, fake = ov.classes["kiwi/real"], ov.classes["kiwi/fake"]
    n_excluded = int(session.spectra(kiwi_real.id).excluded.sum())
    assert n_excluded > 0
    assert real.n_spectra == 40 - n_excluded and fake.n_spectra == 40
    assert real.n_trials == fake.n_trials == 1
    wl = ov.wavelengths
    nir = wl > 850
    # the mean follows the class curve scaled by brightness; real is brighter in the NIR
    assert real.mean[nir].mean() > fake.mean[nir].mean() + 0.1
    table = session.spectra(kiwi_real.id, include_excluded=False)
    expected = cal.reflectance(table.counts).mean(axis=0)
    assert np.allclose(real.mean, expected, equal_nan=True)
    assert np.all(real.std[np.isfinite(real.std)] >= 0)
    # a relabel moves the trial to the other class; a phase filter keeps only that phase
    session.set_label(kiwi_real.id, "kiwi/fake", reason="it was the plastic one")
    ov = class_overview(session, ["kiwi/real", "kiwi/fake"], calibration=cal)
    assert "kiwi/real" not in ov.classes and ov.classes["kiwi/fake"].n_trials == 2
    raw = class_overview(session, ["banana/real"], phases=["CLOSE"], calibration_note="x")
    assert raw.kind == RAW and raw.classes["banana/real"].n_spectra == 40


# -- annotation rows -------------------------------------------------------------------------------
def test_history_rows_name_classes_spans_and_reverts(session):
    tid = session.trials()[0].id
    start = session.trial(tid).start_ns
    ev = session.set_label(tid, "pear/real", reason="wrong fruit", author="ana")
    session.revert_label_event(ev, author="ana")
    rows = label_rows(session.label_history(tid), default_taxonomy(), start)
    labels = [
        r
        for r in rows
        if "\u2192" in r.change and "object" not in r.change and "rotation" not in r.change
    ]
    assert [r.change for r in labels] == [
        "unlabelled \u2192 Kiwi (real)",
        "Kiwi (real) \u2192 Pear (real)",
        f"Pear (real) \u2192 Kiwi (real) (reverts #{ev})",
    ]
    assert [r.active for r in labels] == [True, False, True]
    assert labels[1].reason == "wrong fruit" and labels[1].author == "ana"
    assert any(r.change == "rotation: none \u2192 0\u00b0" for r in rows)
    ex_id = session.exclude(
        tid, start_ns=start + 1_000_000_000, end_ns=start + 1_500_000_000, reason="bump"
    )
    session.revert_exclusion(ex_id)
    erows = exclusion_rows(session.exclusions(tid), start)
    assert [r.change for r in erows] == [
        "excluded 1.00\u20131.50 s",
        f"included again 1.00\u20131.50 s (reverts #{ex_id})",
    ]
    assert not erows[0].active
    session.add_note("slipped", trial_id=tid, t_ns=start + 2_500_000_000)
    session.add_note("good grasp", trial_id=tid)
    assert [(r.change, r.reason) for r in note_rows(session.notes(tid), start)] == [
        ("slipped", "at 2.50 s"),
        ("good grasp", "trial"),
    ]
    assert rows[0].when[:4] == time.strftime("%Y")


# -- trial snapshots and following ------------------------------------------------------------------
def test_load_trial_gathers_one_timeline(session):
    trial = session.trials()[0]
    cal, _ = session_calibration(session.calibration())
    data = load_trial(session, trial.id, kind=REFLECTANCE, calibration=cal)
    assert data.n_spectra == 40 and data.kind == REFLECTANCE
    assert data.t_s[0] == pytest.approx(0.2) and np.all(np.diff(data.t_s) > 0)
    assert data.waterfall.image.shape == (40, 256)
    assert [b.name for b in data.phases] == list(PHASES)
    assert data.phases[-1].end_s == pytest.approx(data.end_s)
    assert data.gripper["position_mm"][0] == 85.0 and data.arm["z_mm"].max() == pytest.approx(150)
    assert data.frames["scene"][0].size == 1 and data.frames["endoscope"][0].size == 3
    assert data.excluded_spans == []
    assert data.end_s == pytest.approx(trial.duration_s)
    raw = load_trial(session, trial.id)
    assert raw.kind == RAW and np.array_equal(raw.values, raw.spectra.counts)


def test_load_trial_reads_only_new_spectra_of_a_growing_trial(tmp_path):
    s = make_session(tmp_path / "live.sgsession", [("kiwi/real", None)], n_spectra=10)
    tid = s.trials()[0].id
    first = load_trial(s, tid)
    wl = s.wavelengths()
    s.insert_spectra(spectrum_rows(tid, "kiwi/real", T0 + 200_000_000, 5, wl, first_seq=10))
    s.commit()
    grown = load_trial(s, tid, previous=first)
    assert grown.n_spectra == 15
    assert np.array_equal(grown.spectra.counts[:10], first.spectra.counts)
    assert np.array_equal(grown.spectra.ids, s.spectra(tid).ids)
    # an exclusion since forces a full read (the old rows' flags changed)
    s.exclude(tid, reason="all bad")
    again = load_trial(s, tid, previous=grown)
    assert again.spectra.excluded.all() and again.excluded_spans
    s.close()


def test_follower_reports_new_trials_and_growth_of_the_open_one(tmp_path):
    path = tmp_path / "follow.sgsession"
    writer = make_session(path, [("kiwi/real", None)], n_spectra=5)
    reader = Session.open(path, read_only=True)
    follower = SessionFollower()
    summary = summarize(reader)
    follower.reset(summary.trials)
    tid = summary.trials[0].id
    data = load_trial(reader, tid)
    follower.watch(tid, data.annotations_key)
    assert follower.poll(reader).trials is None  # nothing new
    writer.insert_spectra(spectrum_rows(tid, "kiwi/real", T0, 3, writer.wavelengths(), first_seq=5))
    writer.commit()
    result = follower.poll(reader)
    assert result.open_trial_changed and result.trials[0].counts["spectrometer"] == 8
    data = load_trial(reader, tid, previous=data)  # what the view does on that news
    follower.watch(tid, data.annotations_key)
    add_trial(writer, 1, "lime/fake", None, n_spectra=4, wl=writer.wavelengths())
    writer.commit()
    result = follower.poll(reader)
    assert [t.label for t in result.trials] == ["kiwi/real", "lime/fake"]
    assert result.changed_ids == {tid + 1} and not result.open_trial_changed
    writer.add_note("seen", trial_id=tid)
    assert follower.poll(reader).open_trial_changed
    reader.close()
    writer.close()


def test_summary_of_a_session(session):
    summary = summarize(session)
    assert len(summary.trials) == 3 and summary.calibration is not None
    assert summary.frame_streams == {"scene", "endoscope"}
    assert summary.phase_names == list(PHASES)
