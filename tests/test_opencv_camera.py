"""OpenCVCamera on a generated MJPG video file and a PNG image sequence."""

from __future__ import annotations

import logging
import time

import cv2
import numpy as np
import pytest

from spectrogui.devices.base import (
    DeviceConfigError,
    DeviceDisconnected,
    DeviceNotFound,
    DeviceTimeout,
)
from spectrogui.devices.opencv_camera import OpenCVCamera

W, H, FPS, N = 160, 120, 25.0, 20


def level(i: int) -> int:
    return 10 + 10 * i


@pytest.fixture
def video(tmp_path):
    """An MJPG .avi, 160x120 at 25 fps; frame i is grey level 10 + 10 i, red in one corner."""
    path = tmp_path / "scene.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), FPS, (W, H))
    assert writer.isOpened()
    for i in range(N):
        img = np.full((H, W, 3), level(i), np.uint8)
        img[:20, :20] = (0, 0, 255)  # BGR red
        writer.write(img)
    writer.release()
    return path


@pytest.fixture
def sequence(tmp_path):
    """frames/0000.png .. 0004.png, 80x60, grey levels 0, 40, .. 160."""
    folder = tmp_path / "frames"
    folder.mkdir()
    for i in range(5):
        cv2.imwrite(str(folder / f"{i:04d}.png"), np.full((60, 80, 3), 40 * i, np.uint8))
    return str(folder / "%04d.png")


def grey(frame) -> float:
    return float(frame.image[60:, 60:].mean())


def test_size_and_fps_are_read_back_and_a_difference_is_reported(video, caplog):
    cam = OpenCVCamera(str(video), width=640, height=480, fps=30.0, name="scene camera")
    with caplog.at_level(logging.WARNING):
        cam.open()
    try:
        assert cam.frame_size == (W, H)
        assert cam.fps == pytest.approx(FPS)
        assert "160x120 instead of 640x480" in cam.settings_note
        assert "25 fps instead of 30" in cam.settings_note
        assert any("160x120 instead of 640x480" in r.getMessage() for r in caplog.records)
        frame = cam.read_frame(timeout_s=2.0)
        assert frame.image.shape == (H, W, 3) and frame.image.dtype == np.uint8
        r, g, b = frame.image[5, 5]
        assert r > 200 and g < 60 and b < 60  # RGB order, not OpenCV's BGR
        assert cam.identity.backend == "opencv-file"
    finally:
        cam.close()


def test_frames_arrive_in_order_with_monotonic_stamps(video):
    cam = OpenCVCamera(str(video), width=W, height=H, fps=FPS)
    cam.open()
    try:
        assert cam.settings_note == ""
        frames = [cam.read_frame(timeout_s=2.0) for _ in range(8)]
    finally:
        cam.close()
    seqs = [f.device_seq for f in frames]
    stamps = [f.device_time_ns for f in frames]
    assert seqs == sorted(set(seqs))
    assert stamps == sorted(stamps) and len(set(stamps)) == len(stamps)
    assert stamps[-1] <= time.monotonic_ns()
    levels = [grey(f) for f in frames]
    # Grey level is 10 + 10 * frame index (JPEG keeps it within a few counts).
    for f, lv in zip(frames, levels):
        assert lv == pytest.approx(level(f.device_seq), abs=4)


def test_a_slow_consumer_gets_the_newest_frame_only(video):
    cam = OpenCVCamera(str(video), width=W, height=H, fps=FPS)
    cam.open()
    try:
        first = cam.read_frame(timeout_s=2.0)
        time.sleep(0.5)  # ~12 frames at 25 fps go by
        late = cam.read_frame(timeout_s=2.0)
        assert late.device_seq >= first.device_seq + 3  # the ones in between are gone
        nxt = cam.read_frame(timeout_s=2.0)
        assert nxt.device_seq > late.device_seq  # never an old frame again
    finally:
        cam.close()


def test_an_image_sequence_loops_or_ends(sequence):
    cam = OpenCVCamera(sequence, width=80, height=60, playback_fps=100.0)
    cam.open()
    try:
        assert cam.frame_size == (80, 60)
        assert cam.fps == 100.0
        frames = [cam.read_frame(timeout_s=2.0) for _ in range(12)]
    finally:
        cam.close()
    assert frames[-1].device_seq >= 11  # more frames than the 5 files: it looped
    for f in frames:  # frame k of the stream is file k mod 5
        assert float(f.image.mean()) == pytest.approx(40 * (f.device_seq % 5), abs=1)

    cam = OpenCVCamera(sequence, width=80, height=60, playback_fps=100.0, loop=False)
    cam.open()
    try:
        with pytest.raises(DeviceDisconnected, match="end of the video file"):
            for _ in range(20):
                cam.read_frame(timeout_s=2.0)
    finally:
        cam.close()


def test_no_new_frame_in_time_is_a_timeout(sequence):
    cam = OpenCVCamera(sequence, width=80, height=60, playback_fps=0.5)  # a frame per 2 s
    cam.open()
    try:
        cam.read_frame(timeout_s=2.0)
        with pytest.raises(DeviceTimeout, match="no frame within"):
            cam.read_frame(timeout_s=0.05)
    finally:
        cam.close()


def test_a_missing_device_path_names_the_path(tmp_path):
    path = "/dev/v4l/by-id/usb-Nobody_Endoscope_0000-video-index0"
    with pytest.raises(DeviceNotFound) as info:
        OpenCVCamera(path, name="endoscope camera").open()
    assert path in str(info.value) and str(info.value).startswith("endoscope camera:")
    with pytest.raises(DeviceNotFound, match="missing.avi"):
        OpenCVCamera(str(tmp_path / "missing.avi")).open()
    with pytest.raises(DeviceConfigError, match="fourcc"):
        OpenCVCamera(path, fourcc="MJPEG")


def test_close_stops_the_reader_thread(video):
    cam = OpenCVCamera(str(video), width=W, height=H, fps=FPS)
    cam.open()
    cam.read_frame(timeout_s=2.0)
    thread = cam._thread
    assert thread is not None and thread.is_alive()
    cam.close()
    assert not thread.is_alive()
    with pytest.raises(DeviceDisconnected, match="not open"):
        cam.read_frame(timeout_s=0.1)
    cam.close()
    cam.open()  # and it opens again
    try:
        assert cam.read_frame(timeout_s=2.0).image.shape == (H, W, 3)
    finally:
        cam.close()


class RecordingCapture:
    """The property calls a V4L2 capture gets (no camera sensor can run in a test)."""

    def __init__(self) -> None:
        self.sets: list[tuple[int, float]] = []
        self.values: dict[int, float] = {}

    def set(self, prop, value):
        self.sets.append((prop, value))
        self.values[prop] = value
        return True

    def get(self, prop):
        return self.values.get(prop, 0.0)


def test_a_device_keeps_a_few_v4l2_buffers_not_one():
    cam = OpenCVCamera("/dev/v4l/by-id/usb-cam-video-index0", width=W, height=H, fps=FPS)
    cap = RecordingCapture()
    cam._apply_settings(cap, cv2)
    sizes = [v for p, v in cap.sets if p == cv2.CAP_PROP_BUFFERSIZE]
    assert sizes and sizes[-1] >= 3  # one buffer drops frames while a MJPG frame decodes
    order = [p for p, _ in cap.sets]
    assert order.index(cv2.CAP_PROP_FOURCC) < order.index(cv2.CAP_PROP_FRAME_WIDTH)
    assert order.index(cv2.CAP_PROP_FRAME_HEIGHT) < order.index(cv2.CAP_PROP_FPS)
