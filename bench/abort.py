"""Stop to standstill: how long after ``GraspSequence.abort()`` the arm stands still.

For each of N runs (default 20) a grasp starts on the simulated rig (hub and recorder
running, spectrometer at 150 spectra/s, arm at ``--speed`` m/s so the move to HOME lasts a
few seconds), Stop (``abort()``) is pressed at a random moment 0.1-0.5 s into the first move,
and the time from the call to the first ``arm.state()`` that reports ``moving = False`` is
measured. Also measured: the time until the sequence's worker has ended the run ("aborted"),
i.e. until ``join()`` returns. Prints median, p90 and max in milliseconds.

    python bench/abort.py [-n N] [--speed M/S] [--arm sim|rtde|both] [--json]

``--arm sim`` (default): the simulated arm halts at once inside ``arm.stop()``, so this is
the sequence's own overhead (and host stalls). ``--arm rtde``: the real driver
(:class:`~spectrogui.devices.ur.URArm`, ur_rtde) against the RTDE emulator process, which
brakes like a controller; standstill is then the first reading after which the TCP never
moves more than 0.1 mm again (poses polled every millisecond for 0.4 s). ``both`` runs the
two side by side.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402
from _stats import summary_ms  # noqa: E402

from spectrogui.core.acquisition.hub import AcquisitionHub  # noqa: E402
from spectrogui.core.grasp.sequence import GraspSequence, SequenceConfig  # noqa: E402
from spectrogui.core.session import Session  # noqa: E402
from spectrogui.core.session.recorder import Recorder  # noqa: E402
from spectrogui.devices.sim import build_sim_rig  # noqa: E402

TOL_M = 1e-4


def _settled_ms(arm, t0: int, watch_s: float = 0.4) -> float:
    """ms from ``t0`` to the first pose after which the TCP stays within TOL_M."""
    trace = []
    end = time.perf_counter() + watch_s
    while time.perf_counter() < end:
        trace.append((time.perf_counter_ns(), arm.state().tcp_pose[:3].copy()))
        time.sleep(0.001)
    xyz = np.array([p for _, p in trace])
    for i in range(len(trace)):
        if np.all(np.linalg.norm(xyz[i:] - xyz[i], axis=1) <= TOL_M):
            return (trace[i][0] - t0) / 1e6
    return (trace[-1][0] - t0) / 1e6


def measure(
    n: int, speed: float, seed: int = 0, arm_kind: str = "sim"
) -> tuple[list[float], list[float]]:
    """``n`` aborts; returns (Stop-to-standstill ms, Stop-to-sequence-ended ms) per run."""
    rng = random.Random(seed)
    standstill, ended = [], []
    rig = build_sim_rig(
        seed=seed, spectrometer_rate_hz=150.0, camera_fps=10.0, gripper_activation_s=0.05
    )
    emulator = None
    if arm_kind == "rtde":
        from spectrogui.devices.emulators.rtde_process import RTDEEmulatorProcess, pick_free_host
        from spectrogui.devices.ur import URArm

        emulator = RTDEEmulatorProcess(pick_free_host())
        emulator.start()
        rig.arm = URArm(emulator.host, max_speed_m_s=1.0, max_acceleration_m_s2=2.0)
        rig.arm.open()
    hub = AcquisitionHub(rig)
    hub.configure_spectrometer(integration_time_ms=5.0)
    with tempfile.TemporaryDirectory() as tmp:
        session = Session.create(Path(tmp) / "abort.sgsession")
        recorder = Recorder(hub, session)
        seq = GraspSequence(
            rig.arm,
            rig.gripper,
            recorder=recorder,
            hub=hub,
            config=SequenceConfig(speed_m_s=speed, grip_speed=1.0),
        )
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
                if emulator is None:
                    while rig.arm.state().moving:
                        pass
                    t1 = time.perf_counter_ns()
                seq.join(10.0)
                t2 = time.perf_counter_ns()
                still = (t1 - t0) / 1e6 if emulator is None else _settled_ms(rig.arm, t0)
                standstill.append(still)
                ended.append((t2 - t0) / 1e6)
                seq.confirm_after_abort()
        finally:
            seq.close()
            hub.stop()
            recorder.stop()
            session.close()
            if emulator is not None:
                rig.arm.close()
                emulator.stop()
    return standstill, ended


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("-n", type=int, default=20, help="number of aborts (default 20)")
    p.add_argument("--speed", type=float, default=0.1, help="arm speed in m/s (default 0.1)")
    p.add_argument(
        "--arm",
        choices=("sim", "rtde", "both"),
        default="sim",
        help="simulated arm, URArm on the RTDE emulator, or both (default sim)",
    )
    p.add_argument("--json", action="store_true", help="also print one JSON line")
    a = p.parse_args(argv)
    kinds = ["sim", "rtde"] if a.arm == "both" else [a.arm]
    out = {"n": a.n}
    print(f"{a.n} aborts during the move to HOME at {a.speed:g} m/s")
    print(f"{'':40}{'median':>10}{'p90':>10}{'max':>10}  (ms)")
    for kind in kinds:
        standstill, ended = measure(a.n, a.speed, arm_kind=kind)
        s, e = summary_ms(standstill), summary_ms(ended)
        name = "simulated arm" if kind == "sim" else "URArm -> RTDE emulator"
        print(
            f"{name + ': Stop -> standstill':40}{s['median_ms']:10.3f}{s['p90_ms']:10.3f}"
            f"{s['max_ms']:10.3f}"
        )
        print(
            f"{name + ': Stop -> sequence ended':40}{e['median_ms']:10.3f}"
            f"{e['p90_ms']:10.3f}{e['max_ms']:10.3f}"
        )
        out[kind] = {"standstill": s, "sequence_ended": e}
    if a.json:
        print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
