"""What is under the timeline cursor: the spectrum at that moment and the nearest frames."""

from __future__ import annotations

import numpy as np
import pyqtgraph as pg
from PySide6 import QtCore, QtGui, QtWidgets

from spectrogui.core.review import value_label
from spectrogui.ui.camera_view import CameraView

__all__ = ["CursorSpectrumPlot", "FrameView"]

INCLUDED_PEN = pg.mkPen("#1f77b4", width=1)
EXCLUDED_PEN = pg.mkPen("#999999", width=1, style=QtCore.Qt.PenStyle.DashLine)


class CursorSpectrumPlot(QtWidgets.QWidget):
    """One spectrum against wavelength, with a caption saying when it was taken."""

    def __init__(self, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.caption = QtWidgets.QLabel("No spectrum")
        self.caption.setObjectName("cursorCaption")
        self.plot = pg.PlotWidget(background="w")
        self.plot.setLabel("bottom", "Wavelength", units="nm")
        self.plot.getAxis("bottom").enableAutoSIPrefix(False)
        self.plot.getAxis("left").enableAutoSIPrefix(False)
        self.plot.showGrid(x=True, y=True, alpha=0.25)
        self.plot.setMinimumHeight(150)
        self.curve = self.plot.plot(pen=INCLUDED_PEN, connect="finite")
        self.curve.setDownsampling(auto=True, method="peak")
        self.curve.setClipToView(True)
        layout = QtWidgets.QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.addWidget(self.caption)
        layout.addWidget(self.plot, 1)
        self._kind: str | None = None

    def show_spectrum(
        self, wavelengths: np.ndarray, values: np.ndarray, kind: str, caption: str, excluded: bool
    ) -> None:
        """Plot ``values`` (one spectrum of ``kind``) and show ``caption`` above it."""
        self.curve.setData(wavelengths, values)
        self.curve.setPen(EXCLUDED_PEN if excluded else INCLUDED_PEN)
        if kind != self._kind:
            self._kind = kind
            self.plot.setLabel("left", value_label(kind))
        self.caption.setText(caption)

    def clear(self, caption: str = "No spectrum") -> None:
        """Show nothing."""
        self.curve.setData([], [])
        self.caption.setText(caption)

    @property
    def shown(self) -> np.ndarray:
        """The y values on screen."""
        _x, y = self.curve.getData()
        return np.asarray([] if y is None else y)


class FrameView(CameraView):
    """A camera frame from the session, captioned with its time (no live frame rate)."""

    def __init__(self, title: str, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(title, parent)
        self.caption = title
        self.frame_id: int | None = None
        self.message = "No frames"
        self.setMinimumSize(160, 120)

    def show_session_frame(self, image: np.ndarray, frame_id: int, caption: str) -> None:
        """Show a decoded RGB frame and its caption."""
        self.caption = caption
        self.frame_id = frame_id
        self.show_frame(image, 0, frame_id)

    def show_message(self, text: str) -> None:
        """Show ``text`` instead of a frame."""
        self.frame_id = None
        self.last_seq = None
        super().show_message(text)

    def paintEvent(self, event) -> None:  # noqa: N802 (Qt API)
        p = QtGui.QPainter(self)
        p.fillRect(self.rect(), QtGui.QColor("#202020"))
        if self._image is not None and not self.message:
            size = QtCore.QSize(self._image.width(), self._image.height())
            size.scale(self.size(), QtCore.Qt.AspectRatioMode.KeepAspectRatio)
            x = (self.width() - size.width()) // 2
            y = (self.height() - size.height()) // 2
            p.drawImage(QtCore.QRect(x, y, size.width(), size.height()), self._image)
        p.setPen(QtGui.QColor("#f0f0f0"))
        text = self.caption if self._image is not None and not self.message else self.title
        p.drawText(
            self.rect().adjusted(6, 4, -6, -4),
            QtCore.Qt.AlignmentFlag.AlignTop | QtCore.Qt.AlignmentFlag.AlignLeft,
            text,
        )
        if self.message:
            p.drawText(self.rect(), QtCore.Qt.AlignmentFlag.AlignCenter, self.message)
        p.end()
