"""The live engine learns grasps and releases from the gripper's polled status, however
short a hold: the hub polls the gripper (50 Hz), and a hold between two polls is never seen
as held - the fingers are seen closing, then opening. Each test feeds the engine's hub
callbacks an exact sequence of gripper statuses and spectra (timestamps given, no devices):
the outcome depends on the timestamps only, not on thread timing."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from spectrogui.core.acquisition.hub import GRIPPER, SPECTRUM, Sample
from spectrogui.core.model.live_engine import RELEASED, LiveClassification
from spectrogui.devices.base import GripperStatus, ObjectDetection, SpectrumReading

from ..waiting import wait_for

MS = 1_000_000
CLASSES = ("banana/real", "kiwi/real", "lemon/real")
OPEN_MM = 85.0


class Subscription:
    def __init__(self, hub, callback, streams) -> None:
        self.hub, self.callback, self.streams = hub, callback, streams

    def close(self) -> None:
        self.hub.subs.remove(self)


class FakeHub:
    """Stands in for the hub: the engine subscribes to it, the test delivers the samples."""

    streams = (SPECTRUM, GRIPPER)
    wavelengths = np.linspace(400.0, 1000.0, 8)

    def __init__(self) -> None:
        self.subs: list[Subscription] = []
        self.seq = {SPECTRUM: 0, GRIPPER: 0}

    def subscribe(self, callback, streams):
        sub = Subscription(self, callback, frozenset(streams))
        self.subs.append(sub)
        return sub

    def deliver(self, stream: str, t_ns: int, data, device_time_ns: int | None = None) -> None:
        sample = Sample(stream, self.seq[stream], int(t_ns), data, None, device_time_ns)
        self.seq[stream] += 1
        for sub in list(self.subs):
            if stream in sub.streams:
                sub.callback(sample)


class Classifier:
    """Says "banana" for every spectrum (the first class), decided after a few spectra."""

    classes = CLASSES
    wavelengths = None
    last_unknown = False

    def predict_proba_one(self, x):
        return np.array([0.9, 0.05, 0.05])


class Model:
    name = "fake"
    model_id = "fake-1"
    class_prior = None
    temper = 1.0
    wavelengths = None

    def live_classifier(self):
        return Classifier()


class Calibration:
    def reflectance(self, counts, *, integration_time_ms):
        return np.asarray(counts, dtype=float)


def status(position_mm: float, requested_mm: float, obj: ObjectDetection) -> GripperStatus:
    return GripperStatus(
        activated=True,
        moving=obj is ObjectDetection.MOVING,
        object=obj,
        position_mm=position_mm,
        requested_mm=requested_mm,
        force_n=60.0 if obj is ObjectDetection.CONTACT_CLOSING else 0.0,
        current_ma=0.0,
    )


def opened(position_mm: float = OPEN_MM) -> GripperStatus:
    return status(position_mm, OPEN_MM, ObjectDetection.AT_POSITION)


def opening(position_mm: float) -> GripperStatus:
    return status(position_mm, OPEN_MM, ObjectDetection.MOVING)


def closing(position_mm: float) -> GripperStatus:
    return status(position_mm, 0.0, ObjectDetection.MOVING)


def holding(position_mm: float = 36.0) -> GripperStatus:
    return status(position_mm, 0.0, ObjectDetection.CONTACT_CLOSING)


class Bench:
    """An engine on a fake hub whose gate always sees an object; times in ms from ``t0``
    (a moment after the engine's reset, so every sample counts)."""

    def __init__(self) -> None:
        self.hub = FakeHub()
        self.live = LiveClassification(self.hub, lambda: CAL, gate=lambda wl, refl: True)
        self.live.set_model(Model())
        self.t0 = time.monotonic_ns() + 1000 * MS  # after the reset of set_model
        self.live.start()
        self.spectra = 0

    def gripper(self, t_ms: float, data: GripperStatus) -> None:
        self.hub.deliver(GRIPPER, self.t0 + int(t_ms * MS), data)

    def spectrum(self, t_ms: float) -> None:
        t = self.t0 + int(t_ms * MS)
        reading = SpectrumReading(np.full(8, 0.5), 10.0, 1, self.spectra, t)
        self.hub.deliver(SPECTRUM, t, reading, device_time_ns=t)
        self.spectra += 1

    def spectra_until(self, start_ms: float, stop_ms: float, every_ms: float = 10.0) -> None:
        for t in np.arange(start_ms, stop_ms, every_ms):
            self.spectrum(float(t))
            # one at a time: the engine's queue keeps the newest 64 only
            assert wait_for(lambda: self.processed_all(), timeout=10)

    def processed_all(self) -> bool:
        snap = self.live.snapshot()
        return snap.processed + snap.out_of_view >= self.spectra

    def close(self) -> None:
        self.live.stop()


CAL = Calibration()


@pytest.fixture
def bench():
    b = Bench()
    yield b
    b.close()


def decided_on_the_banana(bench: Bench) -> None:
    bench.gripper(0, opened())
    bench.spectra_until(0, 100)  # the banana between the open fingers: decided
    snap = bench.live.snapshot()
    assert snap.decision == "banana/real" and not snap.released, snap


def test_a_hold_shorter_than_the_gripper_poll_still_ends_the_decision_when_the_fingers_open(
    bench,
):
    """The fingers close on the object and open again between two polls 20 ms apart (the
    sequence of the flaky GUI test: held 2 ms): no status ever says held, yet the opening
    fingers end the decision, shown as the last object's."""
    decided_on_the_banana(bench)
    for i, pos in enumerate((60.0, 50.0, 40.0)):  # Home: the fingers close, ...
        bench.gripper(100 + 20 * i, closing(pos))
    # ... touch the banana at 36 mm at 155 ms, and End opens them at 157 ms: unseen.
    bench.gripper(160, opening(36.7))
    bench.gripper(180, opening(40.0))
    bench.spectra_until(100, 250)
    snap = bench.live.snapshot()
    assert snap.released and snap.decision == "banana/real", snap
    assert snap.state == "waiting" and snap.message == RELEASED


def test_a_grasp_after_a_release_starts_a_new_belief_even_if_its_hold_was_not_seen(bench):
    """Released, then another object is grasped and let go between two polls: the unseen
    hold is a grasp of its own (the banana's decision is gone) and is released too."""
    decided_on_the_banana(bench)
    bench.gripper(100, holding())
    bench.gripper(120, opening(40.0))  # a release seen by the poll
    bench.spectra_until(100, 150)
    assert bench.live.snapshot().released
    bench.gripper(200, opened())
    bench.gripper(300, closing(50.0))
    bench.gripper(320, opening(36.5))  # held and let go between 300 and 320 ms
    bench.spectra_until(150, 400)
    snap = bench.live.snapshot()
    assert snap.released and snap.decision is None, snap
    assert snap.message == RELEASED


def test_fingers_that_close_on_nothing_and_open_again_leave_the_decision_alone(bench):
    """Closing to the request without meeting anything, then opening: no grasp, no
    release, the decision is still the live one."""
    decided_on_the_banana(bench)
    for i, pos in enumerate((60.0, 30.0, 5.0)):
        bench.gripper(100 + 20 * i, closing(pos))
    bench.gripper(160, status(0.0, 0.0, ObjectDetection.AT_POSITION))  # closed on nothing
    bench.gripper(180, opening(3.0))
    bench.spectra_until(100, 250)
    snap = bench.live.snapshot()
    assert snap.decision == "banana/real" and not snap.released, snap
    assert snap.state == "decided"


def test_a_slip_then_opening_the_fingers_keeps_the_last_decision(bench):
    """Held (seen), the object slips out (a release), the fingers go on closing to their
    request and are opened: the slip was the release, and opening is no new grasp that
    would wipe the decision."""
    decided_on_the_banana(bench)
    bench.gripper(100, holding())
    bench.gripper(120, closing(30.0))  # slipped: closing on to the request
    bench.gripper(140, closing(20.0))
    bench.gripper(160, opening(21.0))
    bench.spectra_until(100, 250)
    snap = bench.live.snapshot()
    assert snap.released and snap.decision == "banana/real", snap


def test_a_hold_the_poll_saw_releases_when_the_fingers_open_as_before(bench):
    """The ordinary case: held for several polls, then opened - one grasp, one release."""
    decided_on_the_banana(bench)
    bench.gripper(100, closing(50.0))
    for i in range(5):
        bench.gripper(120 + 20 * i, holding())
    bench.spectra_until(100, 220)
    assert not bench.live.snapshot().released  # still held
    bench.gripper(220, opening(38.0))
    bench.spectra_until(220, 300)
    snap = bench.live.snapshot()
    assert snap.released and snap.decision == "banana/real", snap


def test_the_gripper_callback_never_waits_for_a_busy_worker(bench):
    """The gripper's reader thread only queues what changed: a worker holding the engine's
    lock (a slow model) does not hold up a status that changes nothing."""
    decided_on_the_banana(bench)
    done = threading.Event()
    with bench.live._lock:
        t = threading.Thread(target=lambda: (bench.gripper(100, opened()), done.set()))
        t.start()
        assert done.wait(10)
    t.join()


def test_a_release_is_shown_even_when_no_spectrum_comes_after_it(bench):
    """The spectrometer stops (unplugged) and then the fingers let go: with no spectrum to
    apply it in step, the release is applied on its own a moment later."""
    decided_on_the_banana(bench)
    bench.gripper(100, closing(50.0))
    bench.gripper(120, holding())
    bench.spectra_until(100, 140)
    bench.gripper(160, opening(38.0))  # no spectrum from here on
    assert wait_for(lambda: bench.live.snapshot().released, timeout=10)
    snap = bench.live.snapshot()
    assert snap.decision == "banana/real" and snap.message == RELEASED, snap
