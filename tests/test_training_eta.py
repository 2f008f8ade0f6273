"""The Training tab's time-left estimate: from the work done and the time it took."""

from __future__ import annotations

from spectrogui.ui.training.eta import Eta, format_duration
from spectrogui.ui.training.presets import components_of


class Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_the_time_left_is_the_elapsed_time_scaled_by_the_work_still_to_do():
    clock = Clock()
    eta = Eta(clock)
    eta.start()
    assert eta.remaining() is None and eta.text().startswith("estimating the time left")
    clock.now += 10.0
    eta.update(0.25)  # a quarter done in 10 s: 30 s to go
    assert eta.remaining() == 30.0
    assert eta.text() == "about 30 s left (10 s elapsed)"
    eta.update(0.1)  # a late, smaller report never moves the estimate back
    assert eta.fraction == 0.25
    clock.now += 110.0
    eta.update(0.6)  # 120 s for 60 %: 80 s to go
    assert eta.text() == "about 1 min 20 s left (2 min 00 s elapsed)"
    eta.update(1.0)
    assert eta.remaining() == 0.0


def test_durations_read_as_seconds_minutes_or_hours():
    assert format_duration(42.4) == "42 s"
    assert format_duration(185) == "3 min 05 s"
    assert format_duration(3720) == "1 h 02 min"
    assert format_duration(float("nan")) == "-"


def test_nmf_sizes_step_from_the_first_and_always_include_the_last():
    assert components_of(4, 12, 4) == (4, 8, 12)
    assert components_of(4, 10, 4) == (4, 8, 10)
    assert components_of(2, 5, 1) == (2, 3, 4, 5)
    assert components_of(6, 6, 3) == (6,)
