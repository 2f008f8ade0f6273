"""The trial timeline: trials and grasp phases as intervals on the hub's clock, looked up by
a sample's own arrival time."""

from __future__ import annotations

import bisect
import threading
import time

import pytest

from spectrogui.core.session.timeline import PhaseLookup, TrialTimeline


@pytest.fixture
def timeline():
    """A grasp on an explicit clock: phases from 100 ns, a trial over [300, 700)."""
    tl = TrialTimeline()
    tl.set_phase("HOME", 100)
    tl.set_phase("GRASP", 200)
    trial = tl.start_trial(300)
    tl.set_phase("CLOSE", 400)
    tl.set_phase("RELEASE", 600)
    assert tl.stop_trial(700) is trial
    tl.set_phase("HOME", 800)
    tl.set_phase(None, 900)
    return tl


def test_nothing_is_in_force_before_the_first_boundary_and_after_everything_is_cleared(
    timeline,
):
    assert timeline.at(99) is None
    assert timeline.phase_at(-(2**62)) is None and timeline.trial_at(0) is None
    assert timeline.at(900) is None and timeline.at(10**18) is None
    assert timeline.current is None and timeline.phase is None


def test_a_boundary_belongs_to_the_interval_it_starts(timeline):
    assert timeline.phase_at(199) == "HOME" and timeline.phase_at(200) == "GRASP"
    assert timeline.trial_at(299) is None
    (trial,) = timeline.trials()
    assert timeline.trial_at(300) is trial and timeline.trial_at(699) is trial
    assert timeline.trial_at(700) is None  # a trial holds start <= t < stop
    assert (trial.start_ns, trial.stop_ns) == (300, 700)
    assert timeline.trial_start_at(450) == 300 and timeline.trial_start_at(750) is None


def test_the_phase_in_force_runs_on_into_the_trial_and_after_its_stop(timeline):
    (trial,) = timeline.trials()
    start = timeline.at(300)
    assert start.trial is trial and start.phase == "GRASP"  # set before, still in force
    assert timeline.phase_at(650) == "RELEASE" and timeline.at(650).trial is trial
    after = timeline.at(750)
    assert after.trial is None and after.phase == "RELEASE"  # the stop keeps the phase
    assert timeline.phase_at(850) == "HOME" and timeline.trial_at(850) is None
    assert timeline.phases(trial) == [("GRASP", 300), ("CLOSE", 400), ("RELEASE", 600)]


def test_an_open_trial_reaches_up_to_now_and_its_id_shows_once_written():
    tl = TrialTimeline()
    trial = tl.start_trial(1_000)
    assert tl.open_trial is trial and trial.stop_ns is None
    assert tl.trial_at(10**15) is trial and tl.phase_at(10**15) is None
    assert tl.at(2_000).trial_id is None  # not in a file yet
    trial.id = 7
    assert tl.at(2_000).trial_id == 7
    with pytest.raises(ValueError, match="already open"):
        tl.start_trial(3_000)
    tl.stop_trial(4_000)
    with pytest.raises(ValueError, match="no trial is open"):
        tl.stop_trial(5_000)
    second = tl.start_trial(6_000)
    assert tl.trials() == [trial, second] and tl.last_trial_start_ns == 6_000
    assert tl.trial_at(5_000) is None and tl.trial_at(3_999) is trial


def test_boundaries_must_come_in_time_order_and_one_instant_keeps_the_later():
    tl = TrialTimeline()
    tl.set_phase("CLOSE", 500)
    with pytest.raises(ValueError, match="time order"):
        tl.set_phase("LIFT", 499)
    tl.set_phase("LIFT", 500)  # same instant: the later call holds
    assert tl.phase_at(500) == "LIFT" and tl.phase_at(499) is None


def test_stamps_taken_by_the_timeline_are_strictly_increasing_on_a_coarse_clock():
    tl = TrialTimeline(clock=lambda: 42)  # a clock that never moves
    t1 = tl.set_phase("GRASP")
    trial = tl.start_trial()
    t3 = tl.set_phase("CLOSE")
    assert t1 == 42 and t1 < trial.start_ns < t3
    assert tl.phase_at(t1) == "GRASP" and tl.at(trial.start_ns).phase == "GRASP"
    assert tl.phase_at(t3) == "CLOSE"


def test_a_lookup_of_the_past_sees_every_boundary_stamped_before_it():
    """Written on one thread while another looks up the instant it just took: the phase it
    finds is never older than the newest boundary stamped before that instant."""
    tl = TrialTimeline()
    stop = threading.Event()
    stamps: list[tuple[int, str]] = []

    def writer() -> None:
        i = 0
        while not stop.is_set():
            name = f"P{i}"
            stamps.append((tl.set_phase(name), name))
            i += 1

    thread = threading.Thread(target=writer)
    thread.start()
    try:
        seen = []
        for _ in range(2000):
            t = time.monotonic_ns()
            seen.append((t, tl.phase_at(t)))
    finally:
        stop.set()
        thread.join()
    times = [t for t, _ in stamps]
    assert len(times) > 10 and times == sorted(set(times))
    for t, name in seen:
        i = bisect.bisect_right(times, t) - 1
        assert name == (None if i < 0 else stamps[i][1]), (t, name)


def test_the_timeline_is_a_phase_lookup():
    assert isinstance(TrialTimeline(), PhaseLookup)
