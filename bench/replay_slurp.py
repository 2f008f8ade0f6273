"""Replay the whole SLURP import through the live engine (``--rig replay:`` path) and print
how the live banner went through its trials.

``python bench/replay_slurp.py [--speed 10] [--json]`` imports ``../shared/data/slurp`` into
a temporary session, trains a model on it (logistic on NMF(10), split by spectrum), replays
the session at ``--speed`` times real time (SLURP's trials are 10 s apart: 276 trials take
276 s at 10x) and prints per trial whether the banner reached a decision from a fresh
belief, how many decisions were right, the spectra dropped and the wall time against the
recorded duration divided by the speed.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


class _Log:
    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.rows: list[tuple[int, str | None]] = []

    def add_prediction(self, prediction) -> None:
        with self.lock:
            self.rows.append((int(prediction.spectrum_seq), prediction.decision))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--speed", type=float, default=10.0)
    ap.add_argument(
        "--root",
        default=str(Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "slurp"),
    )
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()

    from spectrogui.composition import build_station
    from spectrogui.core.model import TrainingConfig, load_dataset, train
    from spectrogui.core.model.live_engine import LiveClassification
    from spectrogui.core.session import Session
    from spectrogui.core.session.importers import import_slurp

    tmp = Path(tempfile.mkdtemp())
    path = tmp / "slurp.sgsession"
    import_slurp(args.root, path)
    model = train(
        load_dataset([path]),
        TrainingConfig(models=("logistic",), components=(10,), folds=3, split="spectrum"),
    ).model
    with Session.open(path, read_only=True) as s:
        labels = {t.id: t.label for t in s.trials()}
        order = [
            tid
            for (tid,) in s.conn.execute(
                "SELECT trial_id FROM spectra WHERE stream='spectrometer' ORDER BY t_ns"
            )
        ]
        span_s = (s.time_span()[1] - s.time_span()[0]) / 1e9
    station = build_station(f"replay:{path}", replay_speed=args.speed)
    log = _Log()
    live = LiveClassification(station.hub, station.calibration, predictions=log)
    live.set_model(model)
    station.follow_replayed_trials(live)
    t0 = time.perf_counter()
    live.start()
    station.hub.start()
    try:
        while not station.replay.finished:
            time.sleep(0.2)
        time.sleep(1.0)
    finally:
        wall = time.perf_counter() - t0
        snap = live.snapshot()
        live.stop()
        station.close()
    final: dict[int, str | None] = {}
    counted: dict[int, int] = {}
    for seq, decision in log.rows:
        tid = order[seq]
        final[tid] = decision
        counted[tid] = counted.get(tid, 0) + 1
    decided = sum(1 for t in labels if final.get(t) is not None)
    right = sum(1 for t in labels if final.get(t) == labels[t])
    out = {
        "trials": len(labels),
        "trials_classified": len(final),
        "trials_decided": decided,
        "decisions_right": right,
        "spectra_classified": len(log.rows),
        "dropped": snap.dropped,
        "wall_s": round(wall, 1),
        "recorded_s_over_speed": round(span_s / args.speed, 1),
    }
    print(
        f"SLURP replay at {args.speed:g}x: {out['trials_decided']}/{out['trials']} trials "
        f"reached a decision on the banner ({out['trials_classified']} classified, "
        f"{right} right, trained on these spectra), {out['spectra_classified']} spectra "
        f"classified, {snap.dropped} dropped; {wall:.0f} s wall for "
        f"{out['recorded_s_over_speed']:.0f} s of recording / speed"
    )
    if args.json:
        print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
