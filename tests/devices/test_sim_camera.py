"""The simulated scene and endoscope cameras: what the operator sees in the frames."""

from __future__ import annotations

import time

import cv2
import numpy as np
import pytest

from spectrogui.devices.base import Camera, DeviceConfigError, DeviceDisconnected
from spectrogui.devices.sim import SimCamera, SimWorld

from .sim_helpers import grasp, opened


def frame(cam: SimCamera) -> np.ndarray:
    return cam.read_frame(timeout_s=2.0).image


def sharpness(img: np.ndarray) -> float:
    """Variance of the Laplacian of the grey image: fine texture and edges."""
    grey = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)
    return float(cv2.Laplacian(grey, cv2.CV_64F).var())


@pytest.fixture
def world():
    return SimWorld(seed=0, target="red apple/real")


@pytest.mark.parametrize("role", ["scene", "endoscope"])
def test_frames_are_rgb_uint8_of_the_requested_size(world, role):
    cam = SimCamera(world, role, fps=100.0)
    assert isinstance(cam, Camera) and cam.name == f"{role} camera"
    assert cam.identity.backend == "sim" and "simulated" in cam.identity.model
    with opened(cam):
        f = cam.read_frame()
    assert f.image.shape == (480, 640, 3) and f.image.dtype == np.uint8
    assert cam.frame_size == (640, 480) and cam.fps == 100.0
    small = SimCamera(world, role, fps=100.0, size=(320, 240))
    with opened(small):
        assert frame(small).shape == (240, 320, 3)


def test_bad_camera_settings_are_refused(world):
    with pytest.raises(DeviceConfigError, match="fps"):
        SimCamera(world, fps=0)
    with pytest.raises(DeviceConfigError, match="size"):
        SimCamera(world, size=(8, 8))
    with pytest.raises(ValueError):
        SimCamera(world, role="thermal")


def test_scene_shows_the_fingers_closing(world):
    cam = SimCamera(world, "scene", fps=100.0, label=False)
    with opened(cam):
        world.finger_opening_mm = 85.0
        wide = frame(cam).astype(int)
        world.finger_opening_mm = 75.0
        closed = frame(cam).astype(int)
    diff = np.abs(wide - closed).sum(axis=2) > 60
    assert diff.sum() > 1000  # the fingers moved
    cols = np.where(diff.any(axis=0))[0]
    # the changes are at the fingers, either side of the centre, not all over the frame
    assert cols.min() < 320 < cols.max()
    assert not diff[:, 300:340].any()


def test_scene_shows_the_object_or_an_empty_table(world):
    cam = SimCamera(world, "scene", fps=100.0, label=False)
    with opened(cam):
        world.tcp_pose = world.HOME  # gripper out of the way
        apple = frame(cam)
        world.place(None)
        empty = frame(cam)
        world.place("lemon/real")
        lemon = frame(cam)
    centre = (slice(330, 370), slice(300, 340))
    red, green, blue = apple[centre].reshape(-1, 3).mean(axis=0)
    assert red > green + 60 and red > blue + 60  # a red apple
    assert empty[centre].std() < 6 and empty[centre].mean() > 200  # plain white table
    r, g, b = lemon[centre].reshape(-1, 3).mean(axis=0)
    assert r > b + 70 and g > b + 60 and abs(r - g) < 40  # yellow


def test_endoscope_tells_real_from_fake(world):
    cam = SimCamera(world, "endoscope", fps=100.0, label=False)
    with opened(cam):
        for variety in ("red apple", "orange", "kiwi", "lime"):
            grasp(world, f"{variety}/real")
            real = frame(cam)
            grasp(world, f"{variety}/fake")
            fake = frame(cam)
            assert np.abs(real.astype(int) - fake.astype(int)).mean() > 8, variety
            assert sharpness(real) > 1.5 * sharpness(fake), variety  # the fake is smoother
            # but the colour is the same paint
            assert (
                np.abs(
                    np.median(real.reshape(-1, 3), axis=0) - np.median(fake.reshape(-1, 3), axis=0)
                ).max()
                < 50
            ), variety


def test_endoscope_dims_and_blurs_with_distance_and_sees_the_references(world):
    cam = SimCamera(world, "endoscope", fps=100.0, label=False)
    with opened(cam):
        grasp(world, "strawberry/real")
        near = frame(cam)
        world.tcp_pose = world.PRE_GRASP
        far = frame(cam)
        world.place("dark_cap")
        dark = frame(cam)
        world.place("white_tile")
        white = frame(cam)
    assert far.mean() < 0.8 * near.mean()
    assert sharpness(far) < 0.2 * sharpness(near)
    assert dark.mean() < 20
    assert white.mean() > 200


def test_frames_are_paced_and_a_late_reader_loses_frames_beyond_the_queue(world):
    cam = SimCamera(world, "scene", fps=50.0, buffers=2)
    with opened(cam):
        frames = []
        for _ in range(12):
            f = cam.read_frame()
            returned_ns = time.monotonic_ns()
            assert f.device_time_ns <= returned_ns  # paced: no frame before it is due
            frames.append(f)
        seqs = np.array([f.device_seq for f in frames])
        stamps = np.array([f.device_time_ns for f in frames])
        assert np.all(np.diff(seqs) >= 1)
        # one frame every 20 ms on the camera's clock (a stalled reader skips whole frames)
        assert np.array_equal(np.diff(stamps), np.diff(seqs) * 20_000_000)
        time.sleep(0.2)  # ten frames' worth; the queue holds two
        late = cam.read_frame()
        t_late = time.monotonic()
        assert late.device_seq - seqs[-1] >= 7  # the older frames are gone
        newest = cam.read_frame()
        if time.monotonic() - t_late < 0.015:  # no host stall in between
            assert newest.device_seq == late.device_seq + 1  # the queued one comes next
        assert newest.device_seq > late.device_seq
        assert late.device_time_ns < newest.device_time_ns <= time.monotonic_ns()


def test_camera_unplug_and_reopen(world):
    cam = SimCamera(world, "endoscope", fps=100.0)
    with pytest.raises(DeviceDisconnected):
        cam.read_frame()
    cam.open()
    cam.inject_disconnect()
    with pytest.raises(DeviceDisconnected, match="cable"):
        cam.read_frame()
    cam.open()
    assert cam.read_frame().image.shape == (480, 640, 3)
    cam.close()


def test_same_seed_same_frames(world):
    def first(seed):
        w = SimWorld(seed=seed, target="kiwi/real")
        cam = SimCamera(w, "endoscope", seed=seed)
        return cam.render(w.snapshot(), frame_no=3)

    np.testing.assert_array_equal(first(1), first(1))
    assert not np.array_equal(first(1), first(2))
