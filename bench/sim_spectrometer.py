"""CPU cost of one simulated spectrometer reading, next to a plain 2048-sample RNG draw.

Generates readings from the simulated BLUE-Wave as fast as it can (its schedule is bypassed,
so the figure is CPU per reading, not pacing) for a static object and for fingers in motion,
and prints the median microseconds per reading beside the baseline of
``numpy.random.default_rng().normal(size=2048)``. Also times one scene and one endoscope frame.

    python bench/sim_spectrometer.py [--n N] [--json]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from spectrogui.devices.sim import SimCamera, SimSpectrometer, SimWorld  # noqa: E402
from spectrogui.devices.sim.motion import Motion  # noqa: E402


def median_us(fn, n: int) -> float:
    """Median wall time of ``fn()`` over ``n`` calls, microseconds."""
    times = np.empty(n)
    for i in range(n):
        t0 = time.perf_counter_ns()
        fn()
        times[i] = time.perf_counter_ns() - t0
    return float(np.median(times) / 1e3)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=20000, help="readings per measurement")
    ap.add_argument("--json", action="store_true", help="print one JSON line at the end")
    args = ap.parse_args(argv)

    world = SimWorld(seed=0, target="red apple/real")
    spec = SimSpectrometer(world, seed=0, rate_hz=20000.0, integration_time_ms=0.1)
    spec.open()

    def one_reading():
        # the device's own producer, without waiting for the schedule
        with spec._lock:
            spec._due_ns = time.monotonic_ns()
            spec._produce_locked()

    rng = np.random.default_rng()
    results = {
        "baseline_rng_normal_2048_us": median_us(lambda: rng.normal(size=2048), args.n),
        "sim_reading_static_us": median_us(one_reading, args.n),
    }
    world.set_finger_motion(Motion.linear([85.0], [72.0], 1e-3))  # closing very slowly
    results["sim_reading_fingers_moving_us"] = median_us(one_reading, args.n)
    spec.close()

    frames = max(50, args.n // 100)
    for role in ("scene", "endoscope"):
        cam = SimCamera(world, role)
        snap = world.snapshot()
        results[f"{role}_frame_us"] = median_us(lambda: cam.render(snap, 1), frames)

    rows = [
        ("numpy default_rng().normal(2048)", "baseline_rng_normal_2048_us"),
        ("sim reading, static object", "sim_reading_static_us"),
        ("sim reading, fingers moving", "sim_reading_fingers_moving_us"),
        ("scene frame 640x480", "scene_frame_us"),
        ("endoscope frame 640x480", "endoscope_frame_us"),
    ]
    print(f"{'what':<34}{'median us':>12}")
    for label, key in rows:
        print(f"{label:<34}{results[key]:>12.1f}")
    if args.json:
        print(json.dumps(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
