"""The live spectrum plot: raw / dark-corrected / reflectance, references, saturation, crosshair."""

from __future__ import annotations

import numpy as np
import pyqtgraph as pg
from PySide6 import QtCore, QtWidgets

from spectrogui.core.settings import SettingsStore
from spectrogui.core.spectra.calibration import Calibration
from spectrogui.core.spectra.display import DisplayCurve, DisplayMode, display_curve
from spectrogui.ui.bindings import bind

__all__ = ["SpectrumPlot"]

CURVE_PEN = pg.mkPen("#1f77b4", width=1)  # width 1: Qt's fast line path
DARK_PEN = pg.mkPen("#555555", width=1, style=QtCore.Qt.PenStyle.DashLine)
WHITE_PEN = pg.mkPen("#d4a017", width=1, style=QtCore.Qt.PenStyle.DashLine)
SATURATED_BRUSH = pg.mkBrush(220, 30, 30, 200)


class SpectrumPlot(QtWidgets.QWidget):
    """Shows one spectrum at a time, pulled by the window's display timer.

    ``wavelengths``: (n_pixels,) nm. Mode, smoothing and reference overlay are bound to the
    ``display.*`` settings of ``settings``.
    """

    def __init__(
        self,
        wavelengths: np.ndarray,
        settings: SettingsStore,
        parent: QtWidgets.QWidget | None = None,
    ) -> None:
        super().__init__(parent)
        self.wavelengths = np.asarray(wavelengths, dtype=float)
        self.settings = settings
        self.calibration: Calibration | None = None
        self.curve: DisplayCurve | None = None
        self._last: tuple[np.ndarray, float] | None = None

        self.mode_combo = bind(
            settings["display.mode"],
            QtWidgets.QComboBox(),
            [(m.value, m.label) for m in DisplayMode],
        )
        self.mode_combo.setObjectName("displayMode")
        self.refs_check = bind(
            settings["display.show_references"], QtWidgets.QCheckBox("References")
        )
        self.smooth_spin = bind(settings["display.smooth_window"], QtWidgets.QSpinBox())
        self.smooth_spin.setSpecialValueText("off")
        self.smooth_spin.setSingleStep(2)
        self.readout = QtWidgets.QLabel("")
        self.readout.setObjectName("crosshairReadout")
        self.readout.setMinimumWidth(160)  # "812.3 nm  12345": leaves room at 1366 px
        self.note = QtWidgets.QLabel("")
        self.note.setObjectName("plotNote")
        self.note.setStyleSheet("color: #b35900;")
        self.saturation_label = QtWidgets.QLabel("")
        self.saturation_label.setObjectName("saturationWarning")
        self.saturation_label.setStyleSheet("color: #c00; font-weight: bold;")

        bar = QtWidgets.QHBoxLayout()
        bar.addWidget(QtWidgets.QLabel("Show"))
        bar.addWidget(self.mode_combo)
        bar.addWidget(self.refs_check)
        bar.addWidget(QtWidgets.QLabel("Smoothing"))
        bar.addWidget(self.smooth_spin)
        bar.addStretch(1)
        bar.addWidget(self.saturation_label)
        bar.addWidget(self.readout)

        self.plot = pg.PlotWidget(background="w")
        self.plot.setLabel("bottom", "Wavelength", units="nm")
        self.plot.showGrid(x=True, y=True, alpha=0.25)
        self.plot.getAxis("bottom").enableAutoSIPrefix(False)
        self.plot.addLegend(offset=(-10, 10))
        self.plot.setXRange(float(self.wavelengths[0]), float(self.wavelengths[-1]), padding=0)
        self.curve_item = self.plot.plot(pen=CURVE_PEN, name="spectrum", connect="finite")
        # Peak downsampling keeps narrow features (saturation, lines) at any zoom while the
        # curve never draws more points than the plot has pixels.
        self.curve_item.setDownsampling(auto=True, method="peak")
        self.curve_item.setClipToView(True)
        self.plot.enableAutoRange("y", False)
        self._y_range: tuple[float, float] | None = None
        self.dark_item = self.plot.plot(pen=DARK_PEN, name="dark ref", connect="finite")
        self.white_item = self.plot.plot(pen=WHITE_PEN, name="white ref", connect="finite")
        self.saturated_item = pg.ScatterPlotItem(
            size=6, brush=SATURATED_BRUSH, pen=None, name="saturated"
        )
        self.plot.addItem(self.saturated_item)
        self.vline = pg.InfiniteLine(angle=90, movable=False, pen=pg.mkPen("#888", width=0.5))
        self.hline = pg.InfiniteLine(angle=0, movable=False, pen=pg.mkPen("#888", width=0.5))
        self.plot.addItem(self.vline, ignoreBounds=True)
        self.plot.addItem(self.hline, ignoreBounds=True)
        self.plot.scene().sigMouseMoved.connect(self._mouse_moved)

        layout = QtWidgets.QVBoxLayout(self)
        layout.setContentsMargins(4, 4, 4, 4)
        layout.addLayout(bar)
        layout.addWidget(self.plot, 1)
        layout.addWidget(self.note)

        # Redraw at once on a view change, not at the next reading (which may be seconds away).
        self.mode_combo.currentIndexChanged.connect(self._redraw)
        self.refs_check.toggled.connect(self._redraw)
        self.smooth_spin.valueChanged.connect(self._redraw)
        self._apply_axis_label()

    # -- inputs ------------------------------------------------------------------------------
    def set_calibration(self, calibration: Calibration | None) -> None:
        """Use ``calibration`` for dark-corrected and reflectance views and the overlay."""
        self.calibration = calibration
        self._redraw()

    def show_spectrum(self, counts: np.ndarray, integration_time_ms: float) -> None:
        """Display one raw reading, (n_pixels,) counts, in the selected mode.

        A reading of the wrong length is not drawn; the note under the plot says so.
        """
        counts = np.asarray(counts, dtype=float)
        if counts.shape != self.wavelengths.shape:
            self.note.setText(
                f"The spectrometer sent {counts.size} pixels, expected "
                f"{self.wavelengths.size}: reading not shown."
            )
            return
        self._last = (counts, integration_time_ms)
        self._redraw()

    @property
    def mode(self) -> DisplayMode:
        """The mode the operator selected (the shown one may fall back, see ``curve.mode``)."""
        return DisplayMode(self.settings["display.mode"].value)

    # -- drawing -----------------------------------------------------------------------------
    def _apply_axis_label(self, mode: DisplayMode | None = None) -> None:
        mode = mode or self.mode
        self.plot.setLabel("left", mode.y_label)

    def _redraw(self) -> None:
        if self._last is None:
            return
        counts, integration = self._last
        curve = display_curve(
            counts,
            integration,
            self.mode,
            self.calibration,
            smooth_window=self.settings["display.smooth_window"].value,
        )
        if self.curve is None or self.curve.mode is not curve.mode:
            self._apply_axis_label(curve.mode)
            self._y_range = None
        self.curve = curve
        self.curve_item.setData(self.wavelengths, curve.y)
        self._follow_y(curve.y, self._reference_top(curve.mode))
        if curve.saturated.any():
            self.saturated_item.setData(self.wavelengths[curve.saturated], curve.y[curve.saturated])
            n = int(curve.saturated.sum())
            self.saturation_label.setText(f"SATURATED: {n} px")
        else:
            self.saturated_item.setData([], [])
            self.saturation_label.setText("")
        self._draw_references(curve.mode)
        self.note.setText(curve.note)

    def _reference_top(self, mode: DisplayMode) -> float:
        cal = self.calibration
        if cal is None or not self.settings["display.show_references"].value:
            return -np.inf
        if mode is DisplayMode.RAW:
            return float(cal.white.counts.max())
        if mode is DisplayMode.DARK_CORRECTED:
            return float((cal.white.counts - cal.dark.counts).max())
        return 1.0

    def _follow_y(self, y: np.ndarray, top: float = -np.inf) -> None:
        """Sticky y range: grow at once to fit, shrink only when the data uses < 40 % of it.

        Autoranging every frame would re-lay out the axis 30 times a second for noise.
        """
        finite = y[np.isfinite(y)]
        if finite.size == 0:
            return
        lo, hi = float(finite.min()), max(float(finite.max()), top)
        if self.curve is not None and self.curve.mode is DisplayMode.REFLECTANCE:
            lo, hi = min(lo, 0.0), max(hi, 1.05)
        else:
            lo = min(lo, 0.0)
        span = max(hi - lo, 1e-9)
        cur = self._y_range
        if cur is None or lo < cur[0] or hi > cur[1] or span < 0.4 * (cur[1] - cur[0]):
            pad = 0.05 * span
            self._y_range = (lo - pad if lo < 0 else lo, hi + pad)
            self.plot.setYRange(*self._y_range, padding=0)

    def autorange(self) -> None:
        """Fit the y axis to the curve now (the plot's context menu also offers it)."""
        self._y_range = None
        if self.curve is not None:
            self._follow_y(self.curve.y, self._reference_top(self.curve.mode))

    def _draw_references(self, mode: DisplayMode) -> None:
        cal = self.calibration
        show = self.settings["display.show_references"].value and cal is not None
        if not show or mode is DisplayMode.REFLECTANCE:
            self.dark_item.setData([], [])
            if show:  # the white tile is 1.0 by definition in reflectance
                self.white_item.setData(self.wavelengths[[0, -1]], [1.0, 1.0])
            else:
                self.white_item.setData([], [])
            return
        if mode is DisplayMode.RAW:
            self.dark_item.setData(self.wavelengths, cal.dark.counts)
            self.white_item.setData(self.wavelengths, cal.white.counts)
        else:
            self.dark_item.setData([], [])
            self.white_item.setData(self.wavelengths, cal.white.counts - cal.dark.counts)

    def _mouse_moved(self, pos) -> None:
        vb = self.plot.getPlotItem().vb
        if not self.plot.sceneBoundingRect().contains(pos):
            return
        point = vb.mapSceneToView(pos)
        self.set_crosshair(point.x())

    def set_crosshair(self, wavelength_nm: float) -> None:
        """Move the crosshair to the pixel nearest ``wavelength_nm`` and show its value."""
        i = int(
            np.clip(np.searchsorted(self.wavelengths, wavelength_nm), 0, self.wavelengths.size - 1)
        )
        wl = self.wavelengths[i]
        self.vline.setPos(wl)
        if self.curve is None:
            self.readout.setText(f"{wl:.1f} nm")
            return
        y = self.curve.y[i]
        self.hline.setPos(0 if not np.isfinite(y) else y)
        value = (
            "masked"
            if not np.isfinite(y)
            else (f"{y:.3f}" if self.curve.mode is DisplayMode.REFLECTANCE else f"{y:.0f} counts")
        )
        self.readout.setText(f"{wl:.1f} nm  (px {i}): {value}")
