"""A video pane: the newest frame of one camera, scaled to fit, with its frame rate."""

from __future__ import annotations

from collections import deque

import numpy as np
from PySide6 import QtCore, QtGui, QtWidgets

__all__ = ["CameraView"]


class CameraView(QtWidgets.QWidget):
    """Paints RGB frames (uint8, height x width x 3) handed to :meth:`show_frame`.

    The measured rate comes from the frames' arrival stamps, so it shows what the camera
    delivers, not how often the display redraws.
    """

    def __init__(self, title: str, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.title = title
        self._image: QtGui.QImage | None = None
        self._buffer: np.ndarray | None = None
        self._stamps: deque[int] = deque(maxlen=31)
        self.last_seq: int | None = None
        self.message = "No frames yet"
        self.setMinimumSize(160, 120)
        self.setSizePolicy(
            QtWidgets.QSizePolicy.Policy.Expanding, QtWidgets.QSizePolicy.Policy.Expanding
        )

    @property
    def fps(self) -> float:
        """Frames per second over the last 30 frames (0 before two frames)."""
        if len(self._stamps) < 2:
            return 0.0
        span = (self._stamps[-1] - self._stamps[0]) / 1e9
        return (len(self._stamps) - 1) / span if span > 0 else 0.0

    @property
    def frame_shape(self) -> tuple[int, ...] | None:
        """Shape of the frame shown, or None."""
        return None if self._buffer is None else self._buffer.shape

    def show_frame(self, image: np.ndarray, t_ns: int, seq: int) -> None:
        """Show ``image`` (RGB uint8) that arrived at ``t_ns``; ``seq`` dedupes repeats."""
        if seq == self.last_seq:
            return
        self.last_seq = seq
        self._stamps.append(t_ns)
        buf = np.ascontiguousarray(image)
        h, w = buf.shape[:2]
        self._buffer = buf  # QImage does not copy: keep the array alive with it
        self._image = QtGui.QImage(buf.data, w, h, 3 * w, QtGui.QImage.Format.Format_RGB888)
        self.message = ""
        self.update()

    def show_message(self, text: str) -> None:
        """Show ``text`` instead of a frame (camera missing, error)."""
        if text == self.message and self._image is None:
            return  # the status tick repeats it: nothing to repaint
        self.message = text
        self._image = None
        self.update()

    def paintEvent(self, event) -> None:  # noqa: N802 (Qt API)
        p = QtGui.QPainter(self)
        p.fillRect(self.rect(), QtGui.QColor("#202020"))
        if self._image is not None:
            scaled = QtCore.QSize(self._image.width(), self._image.height())
            scaled.scale(self.size(), QtCore.Qt.AspectRatioMode.KeepAspectRatio)
            x = (self.width() - scaled.width()) // 2
            y = (self.height() - scaled.height()) // 2
            p.drawImage(QtCore.QRect(x, y, scaled.width(), scaled.height()), self._image)
        p.setPen(QtGui.QColor("#f0f0f0"))
        label = f"{self.title}  {self.fps:4.1f} fps" if self._image is not None else self.title
        p.drawText(
            self.rect().adjusted(6, 4, -6, -4),
            QtCore.Qt.AlignmentFlag.AlignTop | QtCore.Qt.AlignmentFlag.AlignLeft,
            label,
        )
        if self.message:
            p.drawText(self.rect(), QtCore.Qt.AlignmentFlag.AlignCenter, self.message)
        p.end()
