"""Adaptive grasp on the simulated rig with a trained model: the fingers approach slowly
while the live filter classifies; a decision before contact closes the rest with that
class's grasp profile (the gripper's force requests show it), contact first or no
decision keeps the gentlest, a profile above the plan's cap is refused, and every trial
stores its decision as attributes that ``spectrogui info --json`` shows."""

from __future__ import annotations

import pytest

from spectrogui.commands.info import summarize
from spectrogui.core.grasp.sequence import GraspSequence, SequenceConfig
from spectrogui.core.session import Session
from spectrogui.core.taxonomy.grasp_profiles import GraspProfile, GraspProfiles

from .test_live_classification import FAST, Rig, model  # noqa: F401  (fixture)

REAL = GraspProfile(grip_force_n=25.0, finger_speed=0.3, lift_speed_m_s=0.5, hold_s=0.3)
FAKE = GraspProfile(grip_force_n=90.0, finger_speed=0.6, lift_speed_m_s=1.0, hold_s=0.2)
GENTLE = GraspProfile(grip_force_n=20.0, finger_speed=0.1, lift_speed_m_s=0.3, hold_s=0.3)
PROFILES = GraspProfiles({"banana/real": REAL, "banana/fake": FAKE}, default=GENTLE)


def _config(**kw) -> SequenceConfig:
    settings = {"adaptive": True, "approach_speed": 0.05, "profiles": PROFILES}
    settings.update({"force_cap_n": 120.0, **kw})
    return SequenceConfig(**FAST, **settings)


def _spy_moves(gripper) -> list[tuple[float, float, float]]:
    """Every move the sequence asks of the (real, simulated) gripper: (opening, speed, N)."""
    calls: list[tuple[float, float, float]] = []
    move = gripper.move

    def spy(opening_mm, *, speed=1.0, force_n=20.0):
        calls.append((float(opening_mm), float(speed), float(force_n)))
        return move(opening_mm, speed=speed, force_n=force_n)

    gripper.move = spy
    return calls


def test_an_adaptive_two_class_plan_decides_before_contact_and_grips_with_each_class_force(
    tmp_path,
    model,  # noqa: F811
    qtbot,
):
    rig = Rig(tmp_path, record=True)
    try:
        rig.calibrate()
        rig.recorder.add_calibration(rig.flow.calibration)
        rig.live.set_model(model)
        rig.world.place(None)
        rig.world.tcp_pose = rig.world.HOME
        calls = _spy_moves(rig.rig.gripper)
        rig.seq = GraspSequence(
            rig.rig.arm,
            rig.rig.gripper,
            recorder=rig.recorder,
            hub=rig.hub,
            config=_config(),
            decision=rig.live.decision_since,
        )
        plan = ["banana/real", "banana/fake"] * 2
        per_trial = []
        for label in plan:
            n = len(calls)
            rig.grasp(label)
            closes = [c for c in calls[n:] if c[0] == 0.0]  # the CLOSE requests
            per_trial.append((label, closes, dict(rig.seq.last_decision)))
        assert rig.recorder.stop(timeout_s=20)
        rig.recorder = None
    finally:
        rig.close()

    before = 0
    for label, closes, attrs in per_trial:
        # the approach always starts slow and gentle
        assert closes[0] == (0.0, 0.05, GENTLE.grip_force_n), (label, closes)
        if attrs["decided_before_contact"]:
            before += 1
            assert attrs["decided_class"] == label
            wanted = PROFILES.for_class(label)
            assert closes[-1] == (0.0, wanted.finger_speed, wanted.grip_force_n)
            assert attrs["grip_force_n"] == wanted.grip_force_n
            assert 0 < attrs["decision_opening_mm"] < 85.0
            assert attrs["decision_belief"] >= 0.95
        else:  # contact came first: the gentlest holds
            assert closes == [(0.0, 0.05, GENTLE.grip_force_n)]
            assert attrs["grip_force_n"] == GENTLE.grip_force_n
    assert before >= 3, per_trial  # most trials decide before contact

    with Session.open(rig.path, read_only=True) as s:
        summary = summarize(s)
        trials = summary["trials"]
        # the review: the decision point on the timeline, the class overview
        from spectrogui.core.review.decisions import decision_overview
        from spectrogui.core.review.trial_data import load_trial
        from spectrogui.ui.review.timeline import TimelineView

        data = load_trial(s, trials[0]["id"])
        overview = {c.label: c for c in decision_overview(s)}
    assert (
        data.decision is not None
        and data.decision["class"] == trials[0]["attributes"]["decided_class"]
    )
    assert 0 <= data.decision["t_s"] <= data.end_s
    view = TimelineView()
    qtbot.addWidget(view)
    view.set_data(data, reset_view=True)
    assert f"decided {data.decision['class']}" in view.decision_text
    for label in set(plan):
        c = overview[label]
        assert c.trials == 2 and c.decided >= 1 and c.right == c.decided
        assert c.time_s > 0 and c.distance_mm > 0  # decided with the fingers still open
        assert summary["adaptive"] and all(a["trials"] == 2 for a in summary["adaptive"])
    assert [t["label"] for t in trials] == plan
    for t, (_label, _closes, attrs) in zip(trials, per_trial):
        a = t["attributes"]
        for key in (
            "decided_class",
            "decision_belief",
            "decision_opening_mm",
            "decided_before_contact",
            "grip_force_n",
            "decision_time_s",
            "profile",
        ):
            assert a[key] == attrs[key], (key, a, attrs)


def test_no_decision_keeps_the_gentlest_profile(tmp_path):
    rig = Rig(tmp_path, record=True)  # no model: the filter never decides
    try:
        rig.world.place(None)
        rig.world.tcp_pose = rig.world.HOME
        calls = _spy_moves(rig.rig.gripper)
        rig.seq = GraspSequence(
            rig.rig.arm,
            rig.rig.gripper,
            recorder=rig.recorder,
            hub=rig.hub,
            config=_config(),
            decision=rig.live.decision_since,
        )
        rig.grasp("banana/fake")
        attrs = rig.seq.last_decision
    finally:
        rig.close()
    assert [c for c in calls if c[0] == 0.0] == [(0.0, 0.05, GENTLE.grip_force_n)]
    assert attrs["decided_class"] is None and not attrs["decided_before_contact"]
    assert attrs["grip_force_n"] == GENTLE.grip_force_n and attrs["profile"] == "default"


def test_a_profile_above_the_plans_cap_is_refused():
    with pytest.raises(ValueError, match="banana/fake grips with 90 N, above the plan's cap"):
        _config(force_cap_n=60.0).checked()
    assert PROFILES.for_class("unknown") == GENTLE  # unknown grasps gently


def test_collect_adaptive_grips_each_class_with_its_profile_and_refuses_one_above_the_cap(
    tmp_path,
    model,  # noqa: F811
    capsys,
):
    from spectrogui.cli import main
    from spectrogui.core.model.model_file import save_model
    from spectrogui.core.taxonomy.editing import TaxonomyStore

    home = tmp_path / "home"
    store = TaxonomyStore(home / "taxonomy.toml")
    store.set_profile("banana/real", REAL)
    store.set_profile("banana/fake", FAKE)
    save_model(model, tmp_path / "m.sgmodel")
    plan = tmp_path / "plan.toml"
    plan.write_text(
        'format = "spectrogui-plan"\nversion = 1\nname = "adaptive"\nrepeats = 1\n'
        '[[classes]]\nid = "banana/real"\n[[classes]]\nid = "banana/fake"\n'
    )
    out = tmp_path / "a.sgsession"
    common = ["--home", str(home), "collect", "--rig", "sim", "--plan", str(plan), "--yes"]
    adaptive = ["--adaptive", "--model", str(tmp_path / "m.sgmodel")]
    fast = ["--speed", "1.0", "--hold", "0.3"]
    code = main([*common, "--out", str(out), *fast, *adaptive, "--force-cap", "120"])
    text = capsys.readouterr().out
    assert code == 0, text
    with Session.open(out, read_only=True) as s:
        trials = summarize(s)["trials"]
    assert [t["label"] for t in trials] == ["banana/real", "banana/fake"]
    for t in trials:
        a = t["attributes"]
        if a["decided_before_contact"]:
            assert a["grip_force_n"] == PROFILES.for_class(a["decided_class"]).grip_force_n
        else:
            assert a["grip_force_n"] == GENTLE.grip_force_n
    assert sum(t["attributes"]["decided_before_contact"] for t in trials) >= 1
    code = main([*common, "--out", str(tmp_path / "b.sgsession"), *adaptive, "--force-cap", "60"])
    err = capsys.readouterr().err
    assert code == 2 and "above the plan's cap of 60 N" in err
    code = main([*common, "--out", str(tmp_path / "c.sgsession"), "--adaptive"])
    assert code == 2 and "--adaptive needs --model" in capsys.readouterr().err
