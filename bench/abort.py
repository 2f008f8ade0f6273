"""Stop to standstill: how long after ``GraspSequence.abort()`` the simulated arm stands still.

For each of N runs (default 20) a grasp starts on the simulated rig (hub and recorder
running, spectrometer at 150 spectra/s, arm at ``--speed`` m/s so the move to HOME lasts a
few seconds), Stop (``abort()``) is pressed at a random moment 0.1-0.5 s into the first move,
and the time from the call to the first ``arm.state()`` that reports ``moving = False`` is
measured. Also measured: the time until the sequence's worker has ended the run ("aborted"),
i.e. until ``join()`` returns. Prints median, p90 and max in milliseconds.

    python bench/abort.py [-n N] [--speed M/S] [--json]

The simulated arm halts at once inside ``arm.stop()``; this measures the sequence's own
overhead (and host stalls), not a real arm's braking distance. The RTDE emulator is not
measured here yet.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import statistics
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from spectrogui.core.acquisition import AcquisitionHub  # noqa: E402
from spectrogui.core.sequence import GraspSequence, SequenceConfig  # noqa: E402
from spectrogui.core.session import Session  # noqa: E402
from spectrogui.core.session.recorder import Recorder  # noqa: E402
from spectrogui.devices.sim import build_sim_rig  # noqa: E402


def measure(n: int, speed: float, seed: int = 0) -> tuple[list[float], list[float]]:
    """``n`` aborts; returns (Stop-to-standstill ms, Stop-to-sequence-ended ms) per run."""
    rng = random.Random(seed)
    standstill, ended = [], []
    rig = build_sim_rig(seed=seed, spectrometer_rate_hz=150.0, camera_fps=10.0,
                        gripper_activation_s=0.05)
    hub = AcquisitionHub(rig)
    hub.configure_spectrometer(integration_time_ms=5.0)
    with tempfile.TemporaryDirectory() as tmp:
        session = Session.create(Path(tmp) / "abort.sgsession")
        recorder = Recorder(hub, session)
        seq = GraspSequence(rig.arm, rig.gripper, recorder=recorder, hub=hub,
                            config=SequenceConfig(speed_m_s=speed, grip_speed=1.0))
        try:
            recorder.start()
            hub.start()
            for _ in range(n):
                rig.arm.move_linear(rig.world.GRASP, speed=1.0)  # start away from HOME
                while rig.arm.state().moving:
                    time.sleep(0.005)
                seq.start("kiwi/real")
                while not rig.arm.state().moving:
                    time.sleep(0.001)
                time.sleep(rng.uniform(0.1, 0.5))
                t0 = time.perf_counter_ns()
                seq.abort()
                while rig.arm.state().moving:
                    pass
                t1 = time.perf_counter_ns()
                seq.join(10.0)
                t2 = time.perf_counter_ns()
                standstill.append((t1 - t0) / 1e6)
                ended.append((t2 - t0) / 1e6)
                seq.confirm_after_abort()
        finally:
            seq.close()
            hub.stop()
            recorder.stop()
            session.close()
    return standstill, ended


def _summary(values: list[float]) -> dict[str, float]:
    v = sorted(values)
    return {"median_ms": statistics.median(v), "p90_ms": v[min(len(v) - 1, int(0.9 * len(v)))],
            "max_ms": v[-1]}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("-n", type=int, default=20, help="number of aborts (default 20)")
    p.add_argument("--speed", type=float, default=0.1, help="arm speed in m/s (default 0.1)")
    p.add_argument("--json", action="store_true", help="also print one JSON line")
    a = p.parse_args(argv)
    standstill, ended = measure(a.n, a.speed)
    s, e = _summary(standstill), _summary(ended)
    print(f"simulated rig, {a.n} aborts during the move to HOME at {a.speed:g} m/s")
    print(f"{'':28}{'median':>10}{'p90':>10}{'max':>10}  (ms)")
    print(f"{'Stop -> arm standstill':28}{s['median_ms']:10.3f}{s['p90_ms']:10.3f}"
          f"{s['max_ms']:10.3f}")
    print(f"{'Stop -> sequence ended':28}{e['median_ms']:10.3f}{e['p90_ms']:10.3f}"
          f"{e['max_ms']:10.3f}")
    if a.json:
        print(json.dumps({"n": a.n, "standstill": s, "sequence_ended": e}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
