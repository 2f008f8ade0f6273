"""When does the adaptive grasp decide? Decision time and finger opening at decision per
class on the simulated rig.

``python bench/adaptive_decision.py [--repeats 5] [--approach-speed 0.05] [--json]`` trains a
small model on simulated grasps (logistic on NMF), then runs an adaptive plan of a fragile
real fruit and its fake twin on the simulated rig with the live classifier deciding while
the fingers close slowly, and prints per class: trials decided before contact, median (and
range of) decision time from the start of CLOSE, median finger opening at decision, and the
grip force applied - next to the contact opening (the object's width), the baseline a
non-adaptive grasp reaches before it could know anything.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

CLASSES = ["banana/real", "banana/fake", "green apple/real", "green apple/fake"]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--approach-speed", type=float, default=0.05)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()

    from spectrogui.core.grasp.sequence import GraspSequence, SequenceConfig
    from spectrogui.core.model.synthetic import make_sim_dataset
    from spectrogui.core.model.training import TrainingConfig, train
    from spectrogui.core.taxonomy.grasp_profiles import GraspProfile, GraspProfiles
    from tests.test_live_classification import Rig

    model = train(
        make_sim_dataset(640, classes=CLASSES, trials_per_class=4, seed=3),
        TrainingConfig(models=("logistic",), components=(6,), folds=3, split="trial", seed=0),
    ).model
    plan = ["banana/real", "banana/fake"]
    profiles = GraspProfiles(
        {
            "banana/real": GraspProfile(25.0, 0.3, 0.5, 0.3),
            "banana/fake": GraspProfile(90.0, 0.6, 1.0, 0.2),
        },
        default=GraspProfile(20.0, 0.1, 0.3, 0.3),
    )
    rig = Rig(Path(tempfile.mkdtemp()), record=True)
    rows: dict[str, list[dict]] = {c: [] for c in plan}
    try:
        rig.calibrate()
        rig.recorder.add_calibration(rig.flow.calibration)
        rig.live.set_model(model)
        rig.world.place(None)
        rig.world.tcp_pose = rig.world.HOME
        rig.seq = GraspSequence(
            rig.rig.arm,
            rig.rig.gripper,
            recorder=rig.recorder,
            hub=rig.hub,
            config=SequenceConfig(
                speed_m_s=1.0,
                adaptive=True,
                approach_speed=args.approach_speed,
                profiles=profiles,
                force_cap_n=120.0,
            ),
            decision=rig.live.decision_since,
        )
        for _ in range(args.repeats):
            for label in plan:
                rig.grasp(label)
                rows[label].append(
                    {**rig.seq.last_decision, "width_mm": rig.world.target_object.width_mm}
                )
    finally:
        rig.close()
    out = {}
    print(f"adaptive grasp, simulated rig, approach speed {args.approach_speed:g}:")
    for label, trials in rows.items():
        before = [t for t in trials if t["decided_before_contact"]]
        times = [t["decision_time_s"] for t in before]
        opening = [t["decision_opening_mm"] for t in before]
        right = sum(t["decided_class"] == label for t in before)
        width = trials[0]["width_mm"]
        out[label] = {
            "trials": len(trials),
            "decided_before_contact": len(before),
            "right": right,
            "decision_time_s_median": statistics.median(times) if times else None,
            "decision_opening_mm_median": statistics.median(opening) if opening else None,
            "contact_opening_mm": width,
            "grip_force_n": sorted({t["grip_force_n"] for t in trials}),
        }
        if times:
            print(
                f"  {label:12s} decided before contact {len(before)}/{len(trials)} "
                f"({right} right): {1000 * statistics.median(times):.0f} ms after CLOSE began "
                f"({1000 * min(times):.0f}-{1000 * max(times):.0f}), fingers at "
                f"{statistics.median(opening):.1f} mm (contact at {width:.1f} mm, "
                f"{statistics.median(opening) - width:.1f} mm before it); force "
                f"{out[label]['grip_force_n']} N"
            )
        else:
            print(f"  {label:12s} never decided before contact ({len(trials)} trials)")
    if args.json:
        print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
