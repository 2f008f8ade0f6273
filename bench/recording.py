"""Recording throughput: the recorder on the simulated rig at its maximum, against SQLite alone.

Measures, and prints as a table:

1. **Recording** - the simulated rig with the spectrometer at R spectra/s (default 2,000, at
   0.4 ms integration) and both cameras at 30 fps, every stream recorded by
   :class:`~spectrogui.core.session.recorder.Recorder` into a fresh session for S seconds
   (after a 1 s warm-up): spectra committed per second, MB/s written to the file, commit
   latency (duration of one commit transaction) p50/p99, the recorder's largest queue depth,
   samples the device lost, and whether everything received was committed at the end.
   Frames are stored at ``--frame-rate`` per camera (default 30: every frame).
2. **Recorder capacity** - the same recorder fed pre-made spectra of the same size as fast as
   its writer drains them (no simulator in the loop): the most it can sustain on this machine
   (median of 3).
3. **Baseline** - a plain ``executemany`` of the same rows (same columns, 2,048 float64 counts
   = 16 KiB blob per spectrum) into a fresh SQLite file in WAL mode (synchronous=NORMAL, as
   the session uses), in transactions of 2,000 rows, as fast as it goes (median of 3,
   interleaved with the capacity runs so both see the same disk).
4. **Open** - the time to open a 160-trial session (10,000 spectra, 320 JPEG frames, built
   with the Session API) read-only and list its trials (``Session.open`` + ``trials()``),
   median of 5. The review window's own time has a hook below (not measured here).

    python bench/recording.py [--seconds S] [--rate R] [--frame-rate HZ] [--json]

With --json the last line is one JSON object with keys spectra_per_s,
baseline_spectra_per_s, mb_per_s, commit_p99_ms, open_seconds (and a few more).
"""

from __future__ import annotations

import argparse
import json
import os
import sqlite3
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

import spectrogui.core.acquisition.hub as acquisition  # noqa: E402
from spectrogui.core.session import Session  # noqa: E402
from spectrogui.core.session.recorder import Recorder  # noqa: E402
from spectrogui.devices.base import SpectrumReading  # noqa: E402
from spectrogui.devices.sim import build_sim_rig  # noqa: E402

AcquisitionHub, Sample = acquisition.AcquisitionHub, acquisition.Sample
SPECTRUM, SCENE, ENDOSCOPE = acquisition.SPECTRUM, acquisition.SCENE, acquisition.ENDOSCOPE
WARMUP_S = 1.0
N_PIXELS = 2048
BASELINE_BATCH = 2000


def integration_for(rate_hz: float) -> float:
    """An integration time (ms) short enough for the simulated device to reach ``rate_hz``."""
    return round(min(10.0, 0.8 * 1000.0 / rate_hz), 2)


# -- 1. the recorder on the simulated rig --------------------------------------------------------
def bench_recording(seconds: float, rate: float, frame_rate: float, folder: Path) -> dict:
    """Record the sim rig at ``rate`` spectra/s for ``seconds`` after a warm-up."""
    rig = build_sim_rig(seed=0, spectrometer_rate_hz=rate, camera_fps=30.0)
    hub = AcquisitionHub(rig)
    hub.configure_spectrometer(integration_time_ms=integration_for(rate))
    session = Session.create(folder / "recording.sgsession")
    rec = Recorder(hub, session, frame_rate_hz=frame_rate or None)
    max_depth = 0
    try:
        rec.start()
        rec.start_trial("green apple/real")
        hub.start()
        time.sleep(WARMUP_S)
        c0, b0, t0 = rec.committed, rec.bytes_written(), time.monotonic()
        lost0 = {s: st.lost for s, st in hub.stats().items()}
        while time.monotonic() - t0 < seconds:
            time.sleep(0.05)
            max_depth = max(max_depth, rec.queue_depth)
        c1, b1, t1 = rec.committed, rec.bytes_written(), time.monotonic()
        lost = {s: st.lost - lost0[s] for s, st in hub.stats().items()}
        p50, p99 = rec.commit_latency
        hub.stop()
        rec.stop_trial()
        complete = rec.stop(timeout_s=60.0)
    finally:
        hub.stop()
        rec.stop()
        session.close()
    dt = t1 - t0
    return {
        "spectra_per_s": (c1[SPECTRUM] - c0[SPECTRUM]) / dt,
        "frames_per_s": {s: (c1[s] - c0[s]) / dt for s in (SCENE, ENDOSCOPE)},
        "mb_per_s": (b1 - b0) / dt / 1e6,
        "commit_p50_ms": p50,
        "commit_p99_ms": p99,
        "max_queue_depth": max_depth,
        "lost": lost,
        "complete": complete,
        "duration_s": dt,
    }


# -- 2. the recorder alone, fed as fast as it drains -----------------------------------------------
class _FeedHub:
    """Just enough of an AcquisitionHub for a Recorder: one spectrum stream fed by hand."""

    streams = [SPECTRUM]
    wavelengths = np.linspace(340.0, 1100.0, N_PIXELS)

    def __init__(self) -> None:
        self.callback = None

    def subscribe(self, callback, streams=None):
        self.callback = callback
        hub = self

        class _Sub:
            def close(self_inner):
                hub.callback = None

        return _Sub()

    def identities(self):
        return {SPECTRUM: None}

    def stats(self):
        return {}


def bench_capacity(seconds: float, folder: Path) -> dict:
    """Feed ready-made spectra to a recorder, keeping its queue about one batch deep."""
    hub = _FeedHub()
    session = Session.create(folder / "capacity.sgsession")
    rec = Recorder(hub, session)
    counts = np.random.default_rng(0).uniform(1000, 40000, N_PIXELS)
    reading = SpectrumReading(counts, 0.4, 1)
    stop = threading.Event()

    def feed() -> None:
        seq = 0
        while not stop.is_set():
            if rec.queue_depth > 4000:  # writer behind: let it drain
                time.sleep(0.002)
                continue
            cb = hub.callback
            if cb is None:
                return
            for _ in range(200):
                cb(Sample(SPECTRUM, seq, time.monotonic_ns(), reading, seq, None))
                seq += 1

    feeder = threading.Thread(target=feed, name="bench-feeder")
    try:
        rec.start()
        rec.start_trial("feed")
        feeder.start()
        time.sleep(WARMUP_S)
        c0, t0 = rec.committed[SPECTRUM], time.monotonic()
        time.sleep(seconds)
        c1, t1 = rec.committed[SPECTRUM], time.monotonic()
        p50, p99 = rec.commit_latency
    finally:
        stop.set()
        if feeder.is_alive():
            feeder.join()
        rec.stop(timeout_s=60.0)
        session.close()
    return {"spectra_per_s": (c1 - c0) / (t1 - t0), "commit_p99_ms": p99}


# -- 3. baseline: plain executemany ---------------------------------------------------------------
def bench_baseline(seconds: float, folder: Path, index: int) -> float:
    """Spectra/s of a plain executemany of spectrum-shaped rows into a fresh WAL file."""
    path = folder / f"baseline{index}.db"
    conn = sqlite3.connect(path)
    conn.execute("PRAGMA journal_mode=WAL")
    conn.execute("PRAGMA synchronous=NORMAL")
    conn.execute(
        "CREATE TABLE spectra (id INTEGER PRIMARY KEY, stream TEXT, trial_id INTEGER, "
        "seq INTEGER, t_ns INTEGER, device_seq INTEGER, device_t_ns INTEGER, "
        "integration_ms REAL, scans INTEGER, phase TEXT, dtype TEXT, "
        "n_pixels INTEGER, counts BLOB)"
    )
    rng = np.random.default_rng(index)
    blobs = [rng.uniform(1000, 40000, N_PIXELS).tobytes() for _ in range(BASELINE_BATCH)]
    n = 0
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        now = time.monotonic_ns()
        conn.executemany(
            "INSERT INTO spectra(stream, trial_id, seq, t_ns, device_seq, device_t_ns, "
            "integration_ms, scans, phase, dtype, n_pixels, counts) "
            "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
            [
                (
                    "spectrometer",
                    1,
                    n + i,
                    now + i,
                    n + i,
                    now + i,
                    0.4,
                    1,
                    "CLOSE",
                    "<f8",
                    N_PIXELS,
                    b,
                )
                for i, b in enumerate(blobs)
            ],
        )
        conn.commit()
        n += BASELINE_BATCH
    rate = n / (time.perf_counter() - t0)
    conn.close()
    return rate


# -- 4. opening a 160-trial session ----------------------------------------------------------------
def build_big_session(
    path: Path, trials: int = 160, spectra: int = 10_000, frames_per_trial: int = 2
) -> None:
    """A session like a day of collection: 160 trials, 10,000 spectra, 320 JPEG frames."""
    import cv2

    rig = build_sim_rig(seed=0)
    rig.open_all()
    try:
        wavelengths = rig.spectrometer.wavelengths
        reading = rig.spectrometer.read_spectrum()
        image = rig.scene_camera.read_frame().image
    finally:
        rig.close_all()
    ok, buf = cv2.imencode(
        ".jpg", cv2.cvtColor(image, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 90]
    )
    jpeg = buf.tobytes()
    h, w = image.shape[:2]
    rng = np.random.default_rng(1)
    per_trial = np.full(trials, spectra // trials)
    per_trial[: spectra % trials] += 1
    s = Session.create(path, metadata={"rig": "bench"})
    s.register_stream(SPECTRUM, "spectrum", wavelengths=wavelengths)
    s.register_stream(SCENE, "frame")
    s.register_stream(ENDOSCOPE, "frame")
    t = time.monotonic_ns()
    seq = 0
    labels = [f"class{k}/{'real' if k % 2 else 'fake'}" for k in range(32)]
    for k in range(trials):
        tid = s.begin_trial(
            t_ns=t,
            label=labels[k % 32],
            object_id=f"obj-{k % 32}",
            rotation_deg=20.0 * (k % 5),
            plan_index=k,
            author="bench",
        )
        s.add_phase(tid, "CLOSE", t)
        rows = []
        for _ in range(per_trial[k]):
            t += 10_000_000
            rows.append(
                (
                    SPECTRUM,
                    tid,
                    seq,
                    t,
                    seq,
                    t,
                    10.0,
                    1,
                    "CLOSE",
                    reading.counts * rng.uniform(0.95, 1.05),
                )
            )
            seq += 1
        s.insert_spectra(rows)
        s.insert_frames(
            [((SCENE, ENDOSCOPE)[j % 2], tid, k, t, k, w, h, jpeg) for j in range(frames_per_trial)]
        )
        t += 1_000_000_000
        s.end_trial(tid, t_ns=t, status="completed")
        s.commit()
    s.close()


def open_and_list(path: Path) -> tuple[float, int]:
    """Seconds to open ``path`` read-only and list its trials; and the trial count."""
    t0 = time.perf_counter()
    s = Session.open(path, read_only=True)
    n = len(s.trials())
    dt = time.perf_counter() - t0
    s.close()
    return dt, n


def measure_review_window(path: Path, repeats: int = 3) -> float | None:
    """Median seconds for the review window to open ``path`` and show its trial list
    (offscreen: from constructing the window to the list model holding every trial)."""
    os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
    try:
        from PySide6 import QtCore, QtWidgets

        from spectrogui.ui.review import ReviewWindow
    except ImportError:
        return None
    app = QtWidgets.QApplication.instance() or QtWidgets.QApplication([])
    with Session.open(path, read_only=True) as s:
        n = len(s.trials())
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        win = ReviewWindow(path)
        win.show()
        deadline = t0 + 60
        while win.trial_list.model.rowCount() < n and time.perf_counter() < deadline:
            app.processEvents(QtCore.QEventLoop.ProcessEventsFlag.AllEvents, 10)
        times.append(time.perf_counter() - t0)
        win.close()
        app.processEvents()
    return statistics.median(times)


def _clear(folder: Path) -> None:
    for f in folder.iterdir():
        f.unlink()


# -- main ------------------------------------------------------------------------------------------
def main(argv=None) -> int:
    """Run the benchmarks; prints a table (and JSON with --json)."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument(
        "--seconds",
        type=float,
        default=10.0,
        help="seconds of sustained recording to measure (default 10)",
    )
    p.add_argument("--rate", type=float, default=2000.0, help="spectra per second (sim)")
    p.add_argument(
        "--frame-rate",
        type=float,
        default=30.0,
        help="frames stored per camera per second (default 30 = every frame)",
    )
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    short = max(1.0, min(3.0, args.seconds / 3))
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        # Each phase deletes its files, so the next does not pay for their write-back.
        caps, bases = [], []
        for i in range(3):
            bases.append(bench_baseline(short, folder, i))
            _clear(folder)
            caps.append(bench_capacity(short, folder))
            _clear(folder)
        base = statistics.median(bases)
        cap = {"spectra_per_s": statistics.median(c["spectra_per_s"] for c in caps)}
        rec = bench_recording(args.seconds, args.rate, args.frame_rate, folder)
        _clear(folder)
        big = folder / "160-trials.sgsession"
        t_build = time.perf_counter()
        build_big_session(big)
        t_build = time.perf_counter() - t_build
        opens = [open_and_list(big) for _ in range(5)]
        open_s = statistics.median(o[0] for o in opens)
        n_trials = opens[0][1]
        size_mb = big.stat().st_size / 1e6
        gui_s = measure_review_window(big)

    print(
        f"simulated rig: spectrometer {args.rate:g}/s at {integration_for(args.rate):g} ms, "
        f"cameras 30 fps stored at {args.frame_rate:g}/s each, {rec['duration_s']:.1f} s "
        f"measured, {os.cpu_count()} cores, SQLite {sqlite3.sqlite_version}"
    )
    rows = [
        ("recording: spectra committed /s", f"{rec['spectra_per_s']:,.0f}"),
        (
            "recording: frames committed /s (scene, endoscope)",
            f"{rec['frames_per_s'][SCENE]:.1f}, {rec['frames_per_s'][ENDOSCOPE]:.1f}",
        ),
        ("recording: written to the file MB/s", f"{rec['mb_per_s']:.1f}"),
        (
            "recording: commit latency p50 / p99 ms",
            f"{rec['commit_p50_ms']:.1f} / {rec['commit_p99_ms']:.1f}",
        ),
        ("recording: largest queue depth (samples)", f"{rec['max_queue_depth']:,}"),
        ("recording: samples lost by the devices", f"{sum(rec['lost'].values())}"),
        ("recording: everything received committed", "yes" if rec["complete"] else "NO"),
        (
            "recorder capacity, fed spectra as fast as it drains /s (median of 3)",
            f"{cap['spectra_per_s']:,.0f}",
        ),
        (
            "baseline: plain executemany, WAL, 2000-row transactions /s (median of 3)",
            f"{base:,.0f}",
        ),
        (
            f"open {n_trials}-trial session ({size_mb:.0f} MB) + list trials s (median of 5)",
            f"{open_s:.3f}",
        ),
        ("  (building it with the Session API took s)", f"{t_build:.1f}"),
        (
            "review window open + trial list s",
            "not measured (hook: measure_review_window)" if gui_s is None else f"{gui_s:.3f}",
        ),
    ]
    width = max(len(r[0]) for r in rows)
    for label, value in rows:
        print(f"{label:<{width}}  {value:>12}")
    if args.json:
        print(
            json.dumps(
                {
                    "spectra_per_s": rec["spectra_per_s"],
                    "baseline_spectra_per_s": base,
                    "mb_per_s": rec["mb_per_s"],
                    "commit_p99_ms": rec["commit_p99_ms"],
                    # "show its trial list": the review window's time where Qt is available.
                    "open_seconds": gui_s if gui_s is not None else open_s,
                    "open_headless_seconds": open_s,
                    "commit_p50_ms": rec["commit_p50_ms"],
                    "recorder_capacity_spectra_per_s": cap["spectra_per_s"],
                    "max_queue_depth": rec["max_queue_depth"],
                    "lost": sum(rec["lost"].values()),
                    "complete": rec["complete"],
                    "review_window_open_seconds": gui_s,
                }
            )
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
