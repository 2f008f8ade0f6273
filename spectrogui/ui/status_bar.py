"""Status bar: each device's state, rate, samples lost and latency."""

from __future__ import annotations

from PySide6 import QtWidgets

from spectrogui.core.acquisition.hub import StreamStats
from spectrogui.devices.base import DeviceIdentity

__all__ = ["DeviceStatusBar"]

STATE_COLOURS = {
    "running": "#2a9d2a",
    "starting": "#c9a000",
    "reconnecting": "#d97a00",
    "error": "#c62828",
    "stopped": "#777777",
}
TITLES = {
    "spectrometer": "Spectrometer",
    "scene": "Scene cam",
    "endoscope": "Endoscope",
    "gripper": "Gripper",
    "arm": "Arm",
}


def format_stats(stats: StreamStats) -> str:
    """One short line for a stream, e.g. ``Spectrometer ● 100/s lost 0 0.4 ms``."""
    title = TITLES.get(stats.stream, stats.stream)
    if stats.state != "running":
        return f"{title}: {stats.state}"
    rate = f"{stats.rate_hz:,.0f}/s" if stats.rate_hz >= 10 else f"{stats.rate_hz:.1f}/s"
    lat = stats.latency_p50_ms
    lat_text = f" {lat:.1f} ms" if lat == lat else ""
    lost = f" lost {stats.lost:,}" if stats.lost else ""
    return f"{title} {rate}{lost}{lat_text}"


class DeviceStatusBar(QtWidgets.QStatusBar):
    """One coloured label per stream, with identity and last error in the tooltip."""

    def __init__(self, streams: list[str], parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.labels: dict[str, QtWidgets.QLabel] = {}
        for name in streams:
            label = QtWidgets.QLabel(TITLES.get(name, name))
            label.setObjectName(f"status_{name}")
            label.setContentsMargins(6, 0, 6, 0)
            self.addPermanentWidget(label)
            self.labels[name] = label

    def update_stats(
        self, stats: dict[str, StreamStats], identities: dict[str, DeviceIdentity | None]
    ) -> None:
        """Refresh every label from the hub's statistics."""
        for name, st in stats.items():
            label = self.labels.get(name)
            if label is None:
                continue
            colour = STATE_COLOURS.get(st.state, "#777777")
            text = f"<span style='color:{colour}'>&#9679;</span> {format_stats(st)}"
            if label.text() != text:
                label.setText(text)
            ident = identities.get(name)
            tip = [
                ident.describe() if ident else f"{st.device} (not open)",
                f"state: {st.state}",
                f"samples: {st.count:,}",
                f"lost: {st.lost:,}",
            ]
            if st.latency_p99_ms == st.latency_p99_ms:
                tip.append(f"latency p50/p99: {st.latency_p50_ms:.2f} / {st.latency_p99_ms:.2f} ms")
            if st.error:
                tip.append(f"last error: {st.error}")
            tip_text = "\n".join(tip)
            if label.toolTip() != tip_text:
                label.setToolTip(tip_text)
