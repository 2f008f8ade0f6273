"""Stop to standstill: URArm (ur_rtde -> RTDE emulator process) next to the simulated arm.

For each of N repetitions (default 20) the arm starts a linear 8 cm move at ``--speed`` m/s
(default 0.1), and ``arm.stop()`` (stopL at ``--deceleration`` m/s^2, default 2) is called
at a random moment 0.25-0.45 s into it, when the arm cruises. ``arm.state()`` is then
polled every millisecond for 0.4 s. Standstill is the first reading after which the TCP
position never moves more than 0.1 mm again (so successive RTDE samples, 8 ms apart at
125 Hz, agree within 0.1 mm). Reported per arm: time spent inside ``stop()``, time from the
call to standstill, and the braking distance, as median / p90 / max.

    python bench/arm_stop.py [-n N] [--speed M/S] [--deceleration M/S2] [--json]

The emulator brakes like a controller (constant deceleration, about v/a = 50 ms and
v^2/2a = 2.5 mm at the defaults); ur_rtde adds its command round trip and URArm the round
trip to its ur_rtde worker process (also shown: the time of one ``state()`` read, all
polls pooled); the simulated arm
halts at once inside ``stop()``, so its figures are the polling floor. With ``--json`` the
last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import random
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from spectrogui.devices.emulators.rtde_process import (
    RTDEEmulatorProcess,
    pick_free_host,
)
from spectrogui.devices.sim import build_sim_rig
from spectrogui.devices.ur import URArm

TOL_M = 1e-4
WATCH_S = 0.4


def _standstill(trace: list[tuple[float, np.ndarray]]) -> tuple[float, np.ndarray]:
    """(time, position) of the first reading after which the position stays within TOL_M."""
    times = [t for t, _ in trace]
    xyz = np.array([p for _, p in trace])
    for i in range(len(trace)):
        if np.all(np.linalg.norm(xyz[i:] - xyz[i], axis=1) <= TOL_M):
            return times[i], xyz[i]
    return times[-1], xyz[-1]


def measure(arm, n: int, speed: float, deceleration: float, seed: int = 0) -> dict:
    """``n`` stops on an open ``arm``; returns lists of ms / mm per repetition."""
    rng = random.Random(seed)
    start = arm.state().tcp_pose.copy()
    call_ms, still_ms, brake_mm, read_ms = [], [], [], []
    for _k in range(n):
        here = arm.state().tcp_pose
        direction = 1.0 if here[0] <= start[0] else -1.0
        target = here.copy()
        target[0] += direction * 0.08
        arm.move_linear(target, speed=speed, acceleration=1.0)
        time.sleep(rng.uniform(0.25, 0.45))
        before = arm.state().tcp_pose[:3].copy()
        t0 = time.monotonic()
        arm.stop(deceleration)
        t1 = time.monotonic()
        trace = []
        while time.monotonic() - t1 < WATCH_S:
            r0 = time.perf_counter()
            pose = arm.state().tcp_pose[:3].copy()
            read_ms.append((time.perf_counter() - r0) * 1e3)
            trace.append((time.monotonic(), pose))
            time.sleep(0.001)
        t_still, p_still = _standstill(trace)
        call_ms.append((t1 - t0) * 1e3)
        still_ms.append((t_still - t0) * 1e3)
        brake_mm.append(float(np.linalg.norm(p_still - before)) * 1e3)
        # back towards the start so the arm stays near it
        arm.move_linear(start, speed=0.25, acceleration=1.2)
        deadline = time.monotonic() + 5
        while arm.state().moving and time.monotonic() < deadline:
            time.sleep(0.005)
    return {
        "stop_call_ms": call_ms,
        "standstill_ms": still_ms,
        "braking_mm": brake_mm,
        "state_read_ms": read_ms,
    }


def _stats(values: list[float]) -> dict:
    v = sorted(values)
    p90 = v[min(len(v) - 1, round(0.9 * (len(v) - 1)))]
    return {"median": statistics.median(v), "p90": p90, "max": v[-1]}


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print a table (and a JSON line with ``--json``)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("-n", type=int, default=20, help="repetitions per arm (default 20)")
    ap.add_argument("--speed", type=float, default=0.1, help="move speed, m/s (default 0.1)")
    ap.add_argument(
        "--deceleration", type=float, default=2.0, help="stop deceleration, m/s^2 (default 2.0)"
    )
    ap.add_argument("--json", action="store_true", help="end with one JSON line")
    args = ap.parse_args(argv)

    results = {}
    with RTDEEmulatorProcess(pick_free_host()) as emu:
        arm = URArm(emu.host, max_speed_m_s=max(0.25, args.speed))
        arm.open()
        try:
            results["ur-rtde emulator"] = measure(arm, args.n, args.speed, args.deceleration)
        finally:
            arm.close()
    rig = build_sim_rig(seed=0)
    sim = rig.arm
    sim.open()
    try:
        results["sim"] = measure(sim, args.n, args.speed, args.deceleration)
    finally:
        sim.close()

    summary = {name: {key: _stats(vals) for key, vals in r.items()} for name, r in results.items()}
    print(
        f"stop during a {args.speed:g} m/s moveL, decel {args.deceleration:g} m/s^2, "
        f"n={args.n} (median / p90 / max)"
    )
    print(
        f"{'':18s}{'stop() call ms':>24s}{'to standstill ms':>24s}{'braking mm':>22s}"
        f"{'state() read ms':>24s}"
    )
    for name, s in summary.items():
        cells = [
            "{median:6.2f} /{p90:6.2f} /{max:6.1f}".format(**s[k])
            for k in ("stop_call_ms", "standstill_ms", "braking_mm", "state_read_ms")
        ]
        print(f"{name:18s}{cells[0]:>24s}{cells[1]:>24s}{cells[2]:>22s}{cells[3]:>24s}")
    ur, sm = summary["ur-rtde emulator"], summary["sim"]
    ratio = ur["standstill_ms"]["median"] / max(1e-9, sm["standstill_ms"]["median"])
    print(f"median standstill ratio ur-rtde/sim: {ratio:.1f}x")
    if args.json:
        print(
            json.dumps(
                {
                    "n": args.n,
                    "speed_m_s": args.speed,
                    "deceleration_m_s2": args.deceleration,
                    "summary": summary,
                    "standstill_ratio_ur_vs_sim": ratio,
                }
            )
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
