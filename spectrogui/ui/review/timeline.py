"""One timeline for a trial: the spectra as a heatmap (time x wavelength), gripper opening,
gripper force and arm height, stacked with linked time axes and one cursor across them.

Mouse: click or drag the cursor line to scrub; Shift+drag (or drag in *select* mode) marks a
time range; the wheel zooms time. Keys: Left/Right step one spectrum, Home/End jump.
"""

from __future__ import annotations

import pyqtgraph as pg
from PySide6 import QtCore, QtGui

from spectrogui.core.review import TrialData, value_label

__all__ = ["TimelineView", "phase_colour"]

CURSOR_PEN = pg.mkPen("#d62728", width=2)
CURSOR_HOVER_PEN = pg.mkPen("#ff4d4d", width=3)
EXCLUDED_BRUSH = pg.mkBrush(200, 0, 0, 60)
SELECTION_BRUSH = pg.mkBrush(255, 165, 0, 70)
_PHASE_COLOURS = {
    "HOME": "#bdbdbd",
    "PRE-GRASP": "#9ecae1",
    "GRASP": "#6baed6",
    "CLOSE": "#fdae6b",
    "LIFT": "#a1d99b",
    "HOLD": "#74c476",
    "LOWER": "#c7e9c0",
    "RELEASE": "#dadaeb",
}
_OTHER_PHASE_COLOURS = ("#fdd0a2", "#c6dbef", "#d9d9d9", "#bcbddc", "#fcbba1")


def phase_colour(name: str) -> QtGui.QColor:
    """The band colour of a phase (fixed for the grasp sequence's phases)."""
    hexcode = _PHASE_COLOURS.get(name.upper())
    if hexcode is None:
        hexcode = _OTHER_PHASE_COLOURS[sum(map(ord, name)) % len(_OTHER_PHASE_COLOURS)]
    return QtGui.QColor(hexcode)


class _TimelineViewBox(pg.ViewBox):
    """Time-only zoom; left click moves the cursor; Shift+drag marks a range."""

    def __init__(self, timeline: TimelineView) -> None:
        super().__init__(enableMenu=True)
        self._timeline = timeline
        self.setMouseEnabled(x=True, y=False)

    def mouseClickEvent(self, ev) -> None:  # noqa: N802 (pyqtgraph API)
        if ev.button() == QtCore.Qt.MouseButton.LeftButton:
            ev.accept()
            self._timeline._user_cursor(self.mapSceneToView(ev.scenePos()).x())
        else:
            super().mouseClickEvent(ev)

    def mouseDragEvent(self, ev, axis=None) -> None:  # noqa: N802 (pyqtgraph API)
        shift = bool(ev.modifiers() & QtCore.Qt.KeyboardModifier.ShiftModifier)
        if ev.button() == QtCore.Qt.MouseButton.LeftButton and (
            shift or self._timeline.select_mode
        ):
            ev.accept()
            x0 = self.mapSceneToView(ev.buttonDownScenePos()).x()
            x1 = self.mapSceneToView(ev.scenePos()).x()
            self._timeline._user_select(x0, x1, finished=ev.isFinish())
        else:
            super().mouseDragEvent(ev, axis)


class TimelineView(pg.GraphicsLayoutWidget):
    """The stacked plots of one trial. Fed with :meth:`set_data`; tells what the user does:

    ``cursorDragged(t_s)`` click or drag of the cursor; ``stepRequested(+-1)`` arrow keys;
    ``jumpRequested(to_end)`` Home/End; ``selectionChanged(a, b)`` while a range is marked
    or adjusted; ``selectionFinished(a, b)`` when the drag ends.
    """

    cursorDragged = QtCore.Signal(float)
    stepRequested = QtCore.Signal(int)
    jumpRequested = QtCore.Signal(bool)
    selectionChanged = QtCore.Signal(float, float)
    selectionFinished = QtCore.Signal(float, float)

    def __init__(self, parent=None) -> None:
        super().__init__(parent=parent, show=False)
        self.setBackground("w")
        self.setFocusPolicy(QtCore.Qt.FocusPolicy.StrongFocus)
        self.select_mode = False
        self._syncing = False
        self._data: TrialData | None = None

        self.spectra_plot = self._add_plot(0, "Wavelength", "nm")
        self.opening_plot = self._add_plot(1, "Opening", "mm")
        self.force_plot = self._add_plot(2, "Force", "N")
        self.z_plot = self._add_plot(3, "Arm z", "mm")
        self.plots = [self.spectra_plot, self.opening_plot, self.force_plot, self.z_plot]
        for plot in self.plots[1:]:
            plot.setXLink(self.spectra_plot)
        self.z_plot.setLabel("bottom", "Time from trial start", units="s")
        for row, stretch in enumerate((5, 2, 2, 2)):
            self.ci.layout.setRowStretchFactor(row, stretch)

        self.image = pg.ImageItem(axisOrder="col-major")
        self.image.setColorMap(pg.colormap.get("viridis"))
        self.spectra_plot.addItem(self.image)
        self.message = pg.TextItem("", color="#555", anchor=(0.5, 0.5))
        self.spectra_plot.addItem(self.message, ignoreBounds=True)
        self.opening_curve = self.opening_plot.plot(pen=pg.mkPen("#1f77b4", width=1))
        self.force_curve = self.force_plot.plot(pen=pg.mkPen("#9467bd", width=1))
        self.z_curve = self.z_plot.plot(pen=pg.mkPen("#2ca02c", width=1))

        self.cursors: list[pg.InfiniteLine] = []
        for plot in self.plots:
            line = pg.InfiniteLine(
                0.0, angle=90, movable=True, pen=CURSOR_PEN, hoverPen=CURSOR_HOVER_PEN
            )
            line.setZValue(50)
            line.sigDragged.connect(self._line_dragged)
            plot.addItem(line, ignoreBounds=True)
            self.cursors.append(line)

        self.selections: list[pg.LinearRegionItem] = []
        for plot in self.plots:
            region = pg.LinearRegionItem(
                (0, 0), movable=True, brush=SELECTION_BRUSH, pen=pg.mkPen("#e6550d", width=1)
            )
            region.setZValue(40)
            region.hide()
            region.sigRegionChanged.connect(self._region_moved)
            plot.addItem(region, ignoreBounds=True)
            self.selections.append(region)

        self._band_items: list[pg.GraphicsObject] = []
        self._band_labels: list[tuple[pg.TextItem, float, float]] = []
        self.spectra_plot.getViewBox().sigRangeChanged.connect(self._layout_band_labels)
        self.spectra_plot.getViewBox().sigResized.connect(self._layout_band_labels)
        self._excluded_items: list[pg.GraphicsObject] = []
        self._phase_key: list = []
        self._excluded_key: list = []

    def _add_plot(self, row: int, label: str, units: str) -> pg.PlotItem:
        plot = self.addPlot(row=row, col=0, viewBox=_TimelineViewBox(self))
        plot.setLabel("left", label, units=units)
        plot.getAxis("left").setWidth(64)
        plot.getAxis("left").enableAutoSIPrefix(False)
        plot.getAxis("bottom").enableAutoSIPrefix(False)
        plot.showGrid(x=True, y=True, alpha=0.2)
        plot.hideButtons()
        return plot

    # -- data --------------------------------------------------------------------------------
    def set_data(self, data: TrialData | None, *, reset_view: bool) -> None:
        """Show ``data`` (None: empty). ``reset_view`` fits the whole trial; otherwise the
        time range is kept (and follows the end if it showed the end)."""
        old_end = self._data.end_s if self._data is not None else None
        self._data = data
        if data is None:
            self.image.clear()
            for curve in (self.opening_curve, self.force_curve, self.z_curve):
                curve.setData([], [])
            self._draw_bands([])
            self._draw_decision(None)
            self._draw_excluded([], 0.0)
            self.message.setText("No trial selected")
            return
        wf = data.waterfall
        if wf is None:
            self.image.clear()
            self.message.setText("No spectra in this trial")
            wl = data.wavelengths
            lo, hi = (float(wl[0]), float(wl[-1])) if wl.size else (0.0, 1.0)
            self.spectra_plot.setYRange(lo, hi, padding=0)
            self.message.setPos(max(data.end_s, 1e-3) / 2, (lo + hi) / 2)
        else:
            self.message.setText("")
            # NaN (gaps, masked pixels) paints transparent
            self.image.setImage(wf.image, levels=wf.levels, autoLevels=False)
            self.image.setRect(QtCore.QRectF(wf.t0_s, wf.wl0, wf.t1_s - wf.t0_s, wf.wl1 - wf.wl0))
            self.spectra_plot.setYRange(wf.wl0, wf.wl1, padding=0)
        self.spectra_plot.setLabel("left", "Wavelength", units="nm")
        self.spectra_plot.setTitle(
            f"<span style='font-size:9pt'>spectra: {value_label(data.kind).lower()}"
            f"{' &mdash; ' + data.note if data.note else ''}</span>"
        )
        grip, arm = data.gripper, data.arm
        self.opening_curve.setData(grip["t_s"], grip["position_mm"])
        self.force_curve.setData(grip["t_s"], grip["force_n"])
        self.z_curve.setData(arm["t_s"], arm["z_mm"])
        for plot in self.plots[1:]:
            plot.enableAutoRange("y", True)
        self._draw_bands(data.phases)
        self._draw_decision(data.decision)
        self._draw_excluded(data.excluded_spans, data.end_s)
        start = min(0.0, float(data.t_s[0]) if len(data.t_s) else 0.0)
        end = max(data.end_s, float(data.t_s[-1]) if len(data.t_s) else 0.0, start + 1e-3)
        if reset_view:
            self.spectra_plot.setXRange(start, end, padding=0.01)
        elif old_end is not None and end > old_end:
            lo, hi = self.spectra_plot.viewRange()[0]
            if hi >= old_end - 1e-6:  # the view showed the end: keep showing it
                self.spectra_plot.setXRange(lo, end, padding=0.01)

    def _draw_bands(self, bands) -> None:
        key = [(b.name, round(b.start_s, 6), round(b.end_s, 6)) for b in bands]
        if key == self._phase_key:
            return
        self._phase_key = key
        for item in self._band_items + [lab for lab, _a, _b in self._band_labels]:
            item.getViewBox() and item.getViewBox().removeItem(item)
        self._band_items = []
        self._band_labels = []
        for band in bands:
            colour = phase_colour(band.name)
            fill = QtGui.QColor(colour)
            fill.setAlpha(110)
            for plot in self.plots[1:]:
                region = pg.LinearRegionItem(
                    (band.start_s, band.end_s),
                    movable=False,
                    brush=pg.mkBrush(fill),
                    pen=pg.mkPen(None),
                )
                region.setZValue(-20)
                region.setToolTip(band.name)
                plot.addItem(region, ignoreBounds=True)
                self._band_items.append(region)
            edge = pg.InfiniteLine(
                band.start_s,
                angle=90,
                movable=False,
                pen=pg.mkPen(colour.darker(150), width=1, style=QtCore.Qt.PenStyle.DashLine),
            )
            edge.setZValue(10)
            self.spectra_plot.addItem(edge, ignoreBounds=True)
            label = pg.TextItem(
                band.name, color="#202020", fill=pg.mkBrush(255, 255, 255, 170), anchor=(0.5, 0)
            )
            label.setZValue(11)
            self.spectra_plot.addItem(label, ignoreBounds=True)
            self._band_items.append(edge)
            self._band_labels.append((label, band.start_s, band.end_s))
        self._layout_band_labels()

    @property
    def band_labels(self) -> list[tuple[str, float, float, QtCore.QRectF | None]]:
        """``(phase, start_s, end_s, scene rect of its label or None when hidden)`` per
        phase band, as drawn now (a label sits inside its band, or is hidden)."""
        return [
            (
                label.toPlainText(),
                a,
                b,
                label.sceneBoundingRect() if label.isVisible() else None,
            )
            for label, a, b in self._band_labels
        ]

    def _layout_band_labels(self, *_args) -> None:
        """Centre each phase's name at the top of the visible part of its band; hide it
        when the band is narrower on screen than the name (its tooltip still names it)."""
        vb = self.spectra_plot.getViewBox()
        (x0, x1), (_y0, y1) = vb.viewRange()
        px = vb.viewPixelSize()[0] or 1.0  # seconds per pixel
        for label, a, b in self._band_labels:
            lo, hi = max(a, x0), min(b, x1)
            width_px = (hi - lo) / px
            fits = width_px >= label.boundingRect().width() + 4
            label.setVisible(bool(fits))
            if fits:
                label.setPos((lo + hi) / 2, y1)

    def _draw_decision(self, decision: dict | None) -> None:
        """The adaptive grasp's decision point: a line on every plot, labelled on the
        spectra (class, belief, opening, before contact or not)."""
        for item in getattr(self, "_decision_items", []):
            item.getViewBox() and item.getViewBox().removeItem(item)
        self._decision_items = []
        #: The text of the decision marker ("" without one), for tests and tooltips.
        self.decision_text = ""
        if decision is None:
            return
        when = "before contact" if decision["before_contact"] else "after contact"
        self.decision_text = (
            f"decided {decision['class']} ({100 * (decision['belief'] or 0):.0f}%) at "
            f"{decision['opening_mm']:.1f} mm, {when}: {decision['grip_force_n']:g} N"
        )
        pen = pg.mkPen("#d81b60", width=2)
        for plot in self.plots:
            line = pg.InfiniteLine(decision["t_s"], angle=90, movable=False, pen=pen)
            line.setZValue(15)
            line.setToolTip(self.decision_text)
            plot.addItem(line, ignoreBounds=True)
            self._decision_items.append(line)
        label = pg.InfLineLabel(
            self._decision_items[0],
            self.decision_text,
            position=0.85,
            anchor=(0, 0),
            color="#d81b60",
            fill=pg.mkBrush(255, 255, 255, 200),
        )
        self._decision_items.append(label)

    def _draw_excluded(self, spans, end_s: float) -> None:
        key = [(round(a, 6), round(b, 6)) for a, b in spans]
        if key == self._excluded_key:
            return
        self._excluded_key = key
        for item in self._excluded_items:
            item.getViewBox() and item.getViewBox().removeItem(item)
        self._excluded_items = []
        for a, b in spans:
            for plot in self.plots:
                region = pg.LinearRegionItem(
                    (a, b),
                    movable=False,
                    brush=EXCLUDED_BRUSH,
                    pen=pg.mkPen(200, 0, 0, 160, width=1),
                )
                region.setZValue(20)
                region.setToolTip("excluded")
                plot.addItem(region, ignoreBounds=True)
                self._excluded_items.append(region)

    @property
    def excluded_regions(self) -> list[tuple[float, float]]:
        """Shaded excluded spans (s) on the spectra plot."""
        vb = self.spectra_plot.getViewBox()
        return [item.getRegion() for item in self._excluded_items if item.getViewBox() is vb]

    # -- cursor ------------------------------------------------------------------------------
    def set_cursor(self, t_s: float) -> None:
        """Put the cursor line at ``t_s`` on every plot (does not emit)."""
        self._syncing = True
        try:
            for line in self.cursors:
                line.setValue(t_s)
        finally:
            self._syncing = False

    @property
    def cursor_s(self) -> float:
        """Where the cursor line is."""
        return float(self.cursors[0].value())

    def _line_dragged(self, line) -> None:
        if not self._syncing:
            self._user_cursor(float(line.value()))

    def _user_cursor(self, t_s: float) -> None:
        self.setFocus(QtCore.Qt.FocusReason.MouseFocusReason)
        self.cursorDragged.emit(float(t_s))

    # -- range selection ---------------------------------------------------------------------
    def _user_select(self, x0: float, x1: float, *, finished: bool) -> None:
        self.show_selection(x0, x1)
        if finished:
            a, b = self.selection()
            self.selectionFinished.emit(a, b)

    def show_selection(self, a: float, b: float) -> None:
        """Show the marked range ``[a, b]`` on every plot."""
        self._syncing = True
        try:
            for region in self.selections:
                region.setRegion((min(a, b), max(a, b)))
                region.show()
        finally:
            self._syncing = False
        self.selectionChanged.emit(*self.selection())

    def clear_selection(self) -> None:
        """Hide the marked range."""
        for region in self.selections:
            region.hide()

    def selection(self) -> tuple[float, float] | None:
        """The marked range (s), or None."""
        region = self.selections[0]
        if not region.isVisible():
            return None
        a, b = region.getRegion()
        return float(a), float(b)

    def _region_moved(self, region) -> None:
        if self._syncing:
            return
        a, b = region.getRegion()
        self._syncing = True
        try:
            for other in self.selections:
                if other is not region:
                    other.setRegion((a, b))
        finally:
            self._syncing = False
        self.selectionChanged.emit(float(a), float(b))

    # -- keys --------------------------------------------------------------------------------
    def keyPressEvent(self, ev: QtGui.QKeyEvent) -> None:  # noqa: N802 (Qt API)
        key = ev.key()
        Key = QtCore.Qt.Key
        if key in (Key.Key_Left, Key.Key_Right):
            self.stepRequested.emit(-1 if key == Key.Key_Left else 1)
            ev.accept()
        elif key in (Key.Key_Home, Key.Key_End):
            self.jumpRequested.emit(key == Key.Key_End)
            ev.accept()
        else:
            super().keyPressEvent(ev)
