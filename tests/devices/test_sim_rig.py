"""The whole simulated rig: built, opened, and a grasp that the spectrum follows."""

from __future__ import annotations

import time

import numpy as np
import pytest

from spectrogui.devices.base import ObjectDetection
from spectrogui.devices.rig import Rig
from spectrogui.devices.sim import SimWorld, build_sim_rig


def nir_signal(rig: Rig, n: int = 3) -> float:
    """Mean NIR counts of the next ``n`` scans taken from now on (older ones that waited in
    the device's FIFO while the test was busy elsewhere are skipped)."""
    spec = rig.spectrometer
    sel = (spec.wavelengths >= 750) & (spec.wavelengths <= 1000)
    since = time.monotonic_ns()
    levels = []
    while len(levels) < n:
        r = spec.read_spectrum()
        if r.device_time_ns >= since:
            levels.append(r.counts[sel].mean())
    return float(np.mean(levels))


def test_build_sim_rig_names_and_world():
    rig = build_sim_rig(seed=3)
    assert isinstance(rig, Rig) and rig.is_simulated and isinstance(rig.world, SimWorld)
    assert [d.name for d in rig.devices] == [
        "spectrometer",
        "scene camera",
        "endoscope camera",
        "gripper",
        "arm",
    ]
    assert {d.identity.backend for d in rig.devices} == {"sim"}
    assert rig.world.target == "green apple/real"
    assert rig.world.finger_opening_mm == 85.0
    np.testing.assert_allclose(rig.world.tcp_pose, rig.world.GRASP)
    assert build_sim_rig(initial_target=None).world.target is None


def test_rig_shows_a_signal_at_once_and_follows_a_grasp():
    rig = build_sim_rig(
        seed=1, spectrometer_rate_hz=200.0, camera_fps=50.0, gripper_activation_s=0.05
    )
    assert rig.open_all() == {}
    try:
        world = rig.world
        open_level = nir_signal(rig)
        world.place(None)
        empty_level = nir_signal(rig)
        assert open_level > 5 * empty_level  # the object is visible with the fingers open
        world.place("green apple/real")
        before_close = rig.scene_camera.read_frame().image
        rig.gripper.activate()
        rig.gripper.close_fingers(speed=1.0)
        deadline = time.monotonic() + 2.0
        while rig.gripper.status().moving and time.monotonic() < deadline:
            time.sleep(0.01)
        st = rig.gripper.status()
        assert st.object is ObjectDetection.CONTACT_CLOSING
        held_level = nir_signal(rig)
        assert held_level > open_level
        after_close = rig.scene_camera.read_frame().image
        assert np.abs(after_close.astype(int) - before_close.astype(int)).mean() > 0.5
        # lift: the held apple travels with the fingers, the signal stays
        rig.arm.move_linear(world.PRE_GRASP, speed=1.0)
        while rig.arm.state().moving and time.monotonic() < deadline + 2.0:
            time.sleep(0.01)
        assert abs(nir_signal(rig) - held_level) < 0.1 * held_level
        # let go up there: it drops back on the table, far from the probe
        rig.gripper.open_fingers()
        time.sleep(0.15)
        assert nir_signal(rig) < 0.3 * held_level
        endo = rig.endoscope_camera.read_frame().image
        assert endo.shape == (480, 640, 3)
    finally:
        rig.close_all()
    assert not any(d.is_open for d in rig.devices)


def test_the_time_scale_variable_speeds_up_every_sim_rig_and_a_bad_value_names_it(monkeypatch):
    from spectrogui.devices.sim import TIME_SCALE_ENV, default_time_scale

    monkeypatch.delenv(TIME_SCALE_ENV, raising=False)
    assert default_time_scale() == 1.0

    def closing_s(**kw) -> float:
        """How long the simulated fingers take to close fully from open at full speed."""
        rig = build_sim_rig(gripper_activation_s=0.01, initial_target=None, **kw)
        motions = []
        set_motion = rig.world.set_finger_motion
        rig.world.set_finger_motion = lambda m, **k: (motions.append(m), set_motion(m, **k))
        rig.gripper.open()
        rig.gripper.activate()
        rig.gripper.move(0.0, speed=1.0, force_n=20.0)
        rig.close_all()
        return motions[-1].duration_ns / 1e9

    real = closing_s()
    monkeypatch.setenv(TIME_SCALE_ENV, "4")
    assert closing_s() == pytest.approx(real / 4)  # every sim rig built now: 4x faster
    assert closing_s(time_scale=1.0) == pytest.approx(real)  # an explicit scale wins
    for bad in ("fast", "0", "-2", "nan"):
        monkeypatch.setenv(TIME_SCALE_ENV, bad)
        with pytest.raises(ValueError, match=f"SPECTROGUI_SIM_TIME_SCALE must be .*{bad!r}"):
            build_sim_rig()
