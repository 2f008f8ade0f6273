"""Live-path latency: spectrum arrival at the hub -> belief updated, on the simulated rig.

Trains a model on simulated spectra of all 32 classes (``--model``, default RBF SVM with 10
NMF components, the paper's choice), starts the simulated rig at ``--rate`` spectra/s with a
recorder (predictions written to a temporary session, as in the app), calibrates, and runs
``-n`` grasps of random classes through the grasp sequence. Prints the engine's own figures
(the ones the live panel shows): p50/p99 of arrival-to-belief and of compute only
(reflectance + model + filter), spectra classified/dropped, decisions right, and the p50 as a
fraction of the spectrometer's sample period (the baseline: above 1.0 the engine could not
keep up).

    python bench/live_latency.py [-n N] [--rate HZ] [--model NAME] [--json]

In the app the same figures are on the live panel's bottom line (Ctrl+Shift+L).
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

from spectrogui.app import _sim_prepare_step  # noqa: E402
from spectrogui.core.acquisition.hub import AcquisitionHub  # noqa: E402
from spectrogui.core.grasp.sequence import GraspSequence, SequenceConfig  # noqa: E402
from spectrogui.core.model.live_engine import LiveClassification  # noqa: E402
from spectrogui.core.model.synthetic import make_sim_dataset  # noqa: E402
from spectrogui.core.model.training import TrainingConfig, train  # noqa: E402
from spectrogui.core.session import Session  # noqa: E402
from spectrogui.core.session.recorder import Recorder  # noqa: E402
from spectrogui.core.spectra.calibration_procedure import CalibrationFlow, CalibrationStep  # noqa: E402
from spectrogui.devices.sim import build_sim_rig, material_ids  # noqa: E402


def _wait(cond, timeout: float) -> None:
    end = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > end:
            raise SystemExit("timed out")
        time.sleep(0.01)


def measure(n: int, rate: float, model_name: str, seed: int = 0) -> dict:
    """Run ``n`` grasps; returns the engine's latency figures and the decisions."""
    data = make_sim_dataset(3200, seed=seed)
    result = train(data, TrainingConfig(models=(model_name,), components=(10,), folds=3, seed=seed))
    model = result.model
    rig = build_sim_rig(
        seed=seed + 1, spectrometer_rate_hz=rate, camera_fps=10.0, gripper_activation_s=0.05
    )
    hub = AcquisitionHub(rig)
    flow = CalibrationFlow(hub, n_scans=20, prepare_step=_sim_prepare_step(rig.world))
    with tempfile.TemporaryDirectory() as tmp:
        session = Session.create(Path(tmp) / "bench.sgsession")
        recorder = Recorder(hub, session, frame_rate_hz=1.0)
        recorder.start()
        live = LiveClassification(hub, flow, phases=recorder.timeline, predictions=recorder)
        seq = GraspSequence(
            rig.arm,
            rig.gripper,
            recorder=recorder,
            hub=hub,
            config=SequenceConfig(speed_m_s=0.5, grip_speed=0.3, hold_s=0.5),
        )
        hub.start()
        live.start()
        try:
            flow.start()
            flow.record()
            _wait(lambda: flow.step is CalibrationStep.WHITE_PROMPT, 20)
            flow.record()
            _wait(lambda: flow.step is CalibrationStep.DONE, 20)
            live.set_model(model)
            rng = random.Random(seed)
            right = 0
            for _ in range(n):
                label = rng.choice(material_ids())
                rig.world.place(label)
                seq.start(label)
                seq.join(60)
                _wait(lambda: live.snapshot().decision is not None, 10)
                right += live.snapshot().decision == label
            snap = live.snapshot()
        finally:
            seq.close()
            live.stop()
            hub.stop()
            recorder.stop()
            session.close()
    lat = snap.latency
    return {
        "model": model.name,
        "rate_hz": rate,
        "grasps": n,
        "decisions_right": right,
        "latency_p50_ms": lat.p50_ms,
        "latency_p99_ms": lat.p99_ms,
        "compute_p50_ms": lat.compute_p50_ms,
        "compute_p99_ms": lat.compute_p99_ms,
        "classified": snap.processed,
        "dropped": snap.dropped,
        "p50_over_sample_period": lat.p50_ms / (1000.0 / rate),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-n", type=int, default=5, help="grasps (default 5)")
    ap.add_argument("--rate", type=float, default=100.0, help="spectra per second (100)")
    ap.add_argument(
        "--model", default="rbf_svm", choices=("logistic", "linear_svm", "rbf_svm", "mlp")
    )
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    out = measure(args.n, args.rate, args.model)
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print(
        f"{out['model']}, {out['rate_hz']:g} spectra/s, {out['grasps']} grasps "
        f"({out['decisions_right']} decided right)"
    )
    print(
        f"  arrival -> belief: p50 {out['latency_p50_ms']:.2f} ms, "
        f"p99 {out['latency_p99_ms']:.2f} ms"
    )
    print(
        f"  compute only:      p50 {out['compute_p50_ms']:.2f} ms, "
        f"p99 {out['compute_p99_ms']:.2f} ms"
    )
    print(
        f"  classified {out['classified']}, dropped {out['dropped']}; p50 / sample period "
        f"= {out['p50_over_sample_period']:.3f}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
