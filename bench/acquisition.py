"""Acquisition throughput with the window up: achieved rates, samples lost, GUI latency.

Runs the real main window offscreen on the simulated rig with the spectrometer at R spectra/s
and both cameras at 30 fps for S seconds, and prints per stream the achieved rate and the
samples lost, and the GUI event-loop latency (time from an event posted by another thread to
its handling on the GUI thread) at p50/p99. As a baseline it first runs the same rig through
the acquisition hub alone, without any window, so the cost of the display shows side by side.

    python bench/acquisition.py [--seconds S] [--rate R] [--json] [--no-baseline]

With --json the last line is one JSON object with keys spectra_per_s, frames_per_s (per
camera), lost, gui_latency_p99_ms (and a few more).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import threading
import time
from pathlib import Path

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from spectrogui.app import build_context  # noqa: E402
from spectrogui.core.acquisition.hub import ENDOSCOPE, SCENE, SPECTRUM  # noqa: E402

WARMUP_S = 1.0


def integration_for(rate_hz: float) -> float:
    """An integration time short enough for the simulated device to reach ``rate_hz``."""
    return round(min(10.0, 0.8 * 1000.0 / rate_hz), 2)


def measure_hub(ctx, seconds: float, wait) -> dict:
    """Count samples of every stream over ``seconds`` after a warm-up; ``wait`` sleeps."""
    hub = ctx.hub
    wait(WARMUP_S)
    first = hub.stats()
    t0 = time.monotonic()
    wait(seconds)
    last = hub.stats()
    dt = time.monotonic() - t0
    rates = {s: (last[s].count - first[s].count) / dt for s in last}
    lost = {s: last[s].lost for s in last}
    return {
        "rates": rates,
        "lost": lost,
        "duration_s": dt,
        "latency_p99_ms": {s: last[s].latency_p99_ms for s in last},
    }


def run_baseline(seconds: float, rate: float, home: Path) -> dict:
    """The hub alone: readers, ring buffers, no window."""
    ctx = build_context(home=home, spectrometer_rate_hz=rate)
    ctx.settings["spectrometer.integration_time_ms"].set(integration_for(rate))
    ctx.start()
    try:
        return measure_hub(ctx, seconds, time.sleep)
    finally:
        ctx.shutdown()


def run_window(seconds: float, rate: float, home: Path) -> dict:
    """The main window offscreen, pulling at 30 Hz, with a latency probe thread."""
    from PySide6 import QtCore, QtWidgets

    from spectrogui.ui.main_window import MainWindow

    app = QtWidgets.QApplication.instance() or QtWidgets.QApplication([])  # noqa: F841 (kept alive)
    ctx = build_context(home=home, spectrometer_rate_hz=rate)
    ctx.settings["spectrometer.integration_time_ms"].set(integration_for(rate))
    window = MainWindow(ctx)
    window.resize(1400, 860)
    window.show()
    window.start()

    latencies: list[float] = []
    probe_type = QtCore.QEvent.Type(QtCore.QEvent.registerEventType())

    class ProbeEvent(QtCore.QEvent):
        def __init__(self, t_ns: int) -> None:
            super().__init__(probe_type)
            self.t_ns = t_ns

    class Receiver(QtCore.QObject):
        def event(self, ev):  # noqa: N802
            if ev.type() == probe_type:
                latencies.append((time.monotonic_ns() - ev.t_ns) / 1e6)
                return True
            return super().event(ev)

    receiver = Receiver()
    stop = threading.Event()
    measuring = threading.Event()

    def post_probes() -> None:
        while not stop.wait(0.005):
            if measuring.is_set():
                QtCore.QCoreApplication.postEvent(receiver, ProbeEvent(time.monotonic_ns()))

    poster = threading.Thread(target=post_probes, name="bench-latency-probe")
    poster.start()
    result: dict = {}

    def wait_in_loop(s: float) -> None:
        loop = QtCore.QEventLoop()
        QtCore.QTimer.singleShot(int(s * 1000), loop.quit)
        loop.exec()

    def measure() -> None:
        wait_in_loop(WARMUP_S)
        measuring.set()
        result.update(measure_hub(ctx, seconds, wait_in_loop))
        measuring.clear()

    try:
        measure()
    finally:
        stop.set()
        poster.join()
        window.close()
    lat = np.asarray(latencies) if latencies else np.asarray([np.nan])
    result["gui_latency_p50_ms"] = float(np.percentile(lat, 50))
    result["gui_latency_p99_ms"] = float(np.percentile(lat, 99))
    result["gui_latency_samples"] = int(lat.size)
    return result


def main(argv=None) -> int:
    """Run the benchmark; prints a table (and JSON with --json)."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seconds", type=float, default=30.0)
    p.add_argument("--rate", type=float, default=2000.0, help="spectra per second")
    p.add_argument("--json", action="store_true")
    p.add_argument("--no-baseline", action="store_true", help="skip the hub-only baseline run")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        base = (
            None if args.no_baseline else run_baseline(args.seconds, args.rate, Path(tmp) / "base")
        )
        gui = run_window(args.seconds, args.rate, Path(tmp) / "gui")
    print(
        f"simulated rig, spectrometer at {args.rate:g}/s "
        f"(integration {integration_for(args.rate):g} ms, device buffer 0.25 s), "
        f"{args.seconds:g} s measured, {os.cpu_count()} cores"
    )
    print(f"{'stream':<14}{'hub only /s':>12}{'lost':>7}{'with window /s':>16}{'lost':>7}")
    for s in (SPECTRUM, SCENE, ENDOSCOPE):
        b = f"{base['rates'][s]:.1f}" if base else "-"
        bl = f"{base['lost'][s]}" if base else "-"
        print(f"{s:<14}{b:>12}{bl:>7}{gui['rates'][s]:>16.1f}{gui['lost'][s]:>7}")
    print(
        f"GUI event-loop latency: p50 {gui['gui_latency_p50_ms']:.2f} ms, "
        f"p99 {gui['gui_latency_p99_ms']:.2f} ms ({gui['gui_latency_samples']} probes)"
    )
    if base:
        ratio = gui["rates"][SPECTRUM] / base["rates"][SPECTRUM]
        print(f"spectra with window / hub only: {ratio:.3f}")
    if args.json:
        print(
            json.dumps(
                {
                    "spectra_per_s": gui["rates"][SPECTRUM],
                    "frames_per_s": {
                        SCENE: gui["rates"][SCENE],
                        ENDOSCOPE: gui["rates"][ENDOSCOPE],
                    },
                    "lost": sum(gui["lost"][s] for s in (SPECTRUM, SCENE, ENDOSCOPE)),
                    "gui_latency_p50_ms": gui["gui_latency_p50_ms"],
                    "gui_latency_p99_ms": gui["gui_latency_p99_ms"],
                    "baseline_spectra_per_s": base["rates"][SPECTRUM] if base else None,
                }
            )
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
