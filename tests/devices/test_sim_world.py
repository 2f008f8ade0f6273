"""The shared simulated table: what is on it, where the probe is, how much light couples."""

from __future__ import annotations

import math
import threading

import numpy as np
import pytest

from spectrogui.devices.sim import SimWorld
from spectrogui.devices.sim.motion import Motion
from spectrogui.devices.sim.world import coupling_at


def test_coupling_is_full_at_the_grasp_gap_and_fades_with_distance():
    assert coupling_at(10.0) == pytest.approx(1.0)
    assert coupling_at(100.0) < 0.05
    assert coupling_at(200.0) < 0.01
    assert coupling_at(math.inf) == 0.0
    d = np.linspace(10.0, 300.0, 400)
    c = np.array([coupling_at(x) for x in d])
    assert np.all(np.diff(c) < 0), "coupling must fall strictly with distance"
    assert np.all((c >= 0) & (c <= 1))


def test_named_poses():
    w = SimWorld()
    poses = w.poses
    assert set(poses) == {"HOME", "PRE_GRASP", "GRASP", "RELEASE"}
    for p in poses.values():
        assert p.shape == (6,) and np.all(np.isfinite(p))
    assert poses["PRE_GRASP"][2] > poses["GRASP"][2] + 0.05  # above the object
    np.testing.assert_allclose(poses["PRE_GRASP"][:2], poses["GRASP"][:2])
    np.testing.assert_array_equal(w.tcp_pose, w.GRASP)  # starts with the fingers around it


def test_place_and_target():
    w = SimWorld(seed=1)
    assert w.target is None
    assert len(w.materials) == 32
    before = w.changed
    w.place("kiwi/fake")
    assert w.target == "kiwi/fake"
    assert w.target_object.display_name == "Kiwi (fake)"
    assert w.changed > before
    w.place(None)
    assert w.target is None and w.target_object is None
    with pytest.raises(KeyError, match="white_tile"):
        w.place("no such fruit")
    assert set(w.target_ids) >= {"kiwi/real", "white_tile", "dark_cap"}


def test_probe_distance_follows_fingers_and_arm():
    w = SimWorld(target="green grape/real")  # 20 mm across
    w.finger_opening_mm = 85.0
    assert w.probe_distance_mm() == pytest.approx((85 - 20) / 2 + 10)
    w.finger_opening_mm = 20.0
    assert w.probe_distance_mm() == pytest.approx(10.0)  # the paper's 1 cm
    assert w.coupling() == pytest.approx(1.0)
    w.finger_opening_mm = 5.0  # cannot get closer than touching
    assert w.probe_distance_mm() == pytest.approx(10.0)
    w.finger_opening_mm = 85.0
    w.tcp_pose = w.PRE_GRASP
    far = w.probe_distance_mm()
    assert far == pytest.approx(math.hypot(42.5, 100.0))
    assert w.coupling() < 0.05
    w.tcp_pose = w.HOME
    assert w.coupling() < 0.01


def test_empty_table_and_calibration_targets():
    w = SimWorld()
    assert w.probe_distance_mm() == math.inf and w.coupling() == 0.0
    assert w.ambient_fraction() == 1.0  # nothing but the room light
    for tid in ("white_tile", "dark_cap"):
        w.place(tid)
        for pose in (w.HOME, w.GRASP):
            w.tcp_pose = pose
            assert w.coupling() == 1.0  # held at the probe by the technician
            assert w.ambient_fraction() == 0.0


def test_a_close_object_shadows_some_room_light():
    w = SimWorld(target="red apple/real")
    w.tcp_pose = w.HOME
    far = w.ambient_fraction()
    w.tcp_pose = w.GRASP
    w.finger_opening_mm = 75.0
    near = w.ambient_fraction()
    assert 0.3 < near < far <= 1.0


def test_held_object_travels_with_the_fingers():
    w = SimWorld(target="red apple/real")
    now = 10**15
    w.set_finger_motion(Motion.still([75.0], now), contact_ns=now)
    w.tcp_pose = w.PRE_GRASP
    assert w.is_held(now + 1)
    assert w.probe_distance_mm(now + 1) == pytest.approx(10.0)
    w.finger_opening_mm = 85.0  # let go: it is back on the table, far below
    assert not w.is_held()
    assert w.probe_distance_mm() > 90.0


def test_object_between_fingers_only_at_the_grasp_pose():
    w = SimWorld(target="lemon/real")
    assert w.contact_width_mm() == pytest.approx(60.0)
    w.tcp_pose = w.PRE_GRASP
    assert w.contact_width_mm() is None
    w.tcp_pose = w.GRASP
    w.place(None)
    assert w.contact_width_mm() is None


def test_bad_geometry_is_rejected():
    w = SimWorld()
    with pytest.raises(ValueError):
        w.finger_opening_mm = 90.0
    with pytest.raises(ValueError):
        w.tcp_pose = [0.1, 0.2]


def test_placements_vary_reproducibly_with_the_seed():
    def gains(seed):
        w = SimWorld(seed=seed)
        out = []
        for _ in range(5):
            w.place("kiwi/real")
            out.append((w.placement.gain, w.placement.tilt))
        return out

    assert gains(3) == gains(3)
    assert gains(3) != gains(4)
    assert len(set(gains(3))) == 5  # never put down exactly the same way twice


def test_concurrent_use_is_safe():
    w = SimWorld(target="kiwi/real")
    errors = []

    def reader():
        try:
            for _ in range(2000):
                s = w.snapshot()
                assert 0.0 <= s.coupling <= 1.0
        except Exception as err:  # pragma: no cover - reported below
            errors.append(err)

    threads = [threading.Thread(target=reader) for _ in range(3)]
    for t in threads:
        t.start()
    for i in range(500):
        w.finger_opening_mm = float(i % 85)
        w.place(("kiwi/real", "white_tile", None)[i % 3])
    for t in threads:
        t.join()
    assert not errors
