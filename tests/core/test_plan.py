"""Dataset plans: parsing and validation, order and rotations, progress and resume."""

from __future__ import annotations

import pytest

from spectrogui.core.grasp.plan import (
    Plan,
    PlanError,
    attach_plan,
    entry_status,
    load_plan,
    next_entry,
    skip_entry,
    stored_plan,
)
from spectrogui.core.session import Session
from spectrogui.resources import resource_path


def test_the_example_plan_loads_with_the_papers_repeats_and_rotation():
    plan = load_plan(resource_path("example_plan.toml"))
    assert plan.repeats == 5 and plan.rotation_step_deg == 20.0
    entries = plan.entries
    assert len(entries) == len(plan) == 5 * len(plan.classes)
    assert [e.rotation_deg for e in entries[:5]] == [0, 20, 40, 60, 80]
    assert {e.label for e in entries[:5]} == {plan.classes[0]}
    assert entries[0].object_id == "kiwi-real-01"


def test_interleaved_order_takes_one_of_each_class_per_round():
    plan = Plan.from_dict(
        {
            "repeats": 2,
            "order": "interleaved",
            "rotation_step_deg": 15,
            "classes": ["kiwi/real", "kiwi/fake"],
        }
    )
    assert [(e.index, e.label, e.rotation_deg) for e in plan.entries] == [
        (0, "kiwi/real", 0.0),
        (1, "kiwi/fake", 0.0),
        (2, "kiwi/real", 15.0),
        (3, "kiwi/fake", 15.0),
    ]
    assert plan.entries[1].describe() == "kiwi/fake, rotated 0°"


@pytest.mark.parametrize(
    "data, words",
    [
        ({"classes": ["kiwi/rael"]}, ["classes[0].id", "kiwi/rael", "kiwi/real"]),
        ({"classes": [{"id": "durian/real"}]}, ["classes[0].id", "durian/real"]),
        ({"classes": []}, ["classes"]),
        ({"classes": ["kiwi/real", "kiwi/real"]}, ["classes[1].id", "twice"]),
        ({"classes": ["kiwi/real"], "repeats": 0}, ["repeats"]),
        ({"classes": ["kiwi/real"], "order": "random"}, ["order", "random"]),
        ({"classes": ["kiwi/real"], "repeat": 3}, ["unknown key", "repeat"]),
        ({"classes": [{"id": "kiwi/real", "object": "x"}]}, ["classes[0]", "object"]),
        ({"classes": ["kiwi/real"], "format": "spectrogui-taxonomy"}, ["format"]),
    ],
)
def test_invalid_plans_are_refused_naming_the_key(data, words):
    with pytest.raises(PlanError) as info:
        Plan.from_dict(data, "plan.toml")
    text = str(info.value)
    assert text.startswith("plan.toml: ")
    for w in words:
        assert w in text


def test_plan_files_with_problems_say_so_in_one_line(tmp_path):
    missing = tmp_path / "nope.toml"
    with pytest.raises(PlanError, match="does not exist"):
        load_plan(missing)
    bad = tmp_path / "bad.toml"
    bad.write_text("classes = [\n")
    with pytest.raises(PlanError, match="not valid TOML"):
        load_plan(bad)


def _trial(s, index, status=None, reason=""):
    tid = s.begin_trial(t_ns=1000 + index, label="x", plan_index=index)
    if status is not None:
        s.end_trial(tid, t_ns=2000 + index, status=status, reason=reason)
    s.commit()
    return tid


def test_progress_is_in_the_session_and_resumes_at_the_first_unfinished_entry(tmp_path):
    plan = Plan.from_dict({"repeats": 2, "classes": ["kiwi/real", "banana/fake"]})
    path = tmp_path / "p.sgsession"
    with Session.create(path) as s:
        attach_plan(s, plan)
        assert next_entry(s, plan).index == 0
        _trial(s, 0, "completed")
        _trial(s, 1, "completed")
        _trial(s, 2)  # killed during trial 3: no stop, reads "interrupted"
    with Session.open(path) as s:  # a restart
        assert stored_plan(s) == plan
        attach_plan(s, plan)  # the same plan again is fine
        assert entry_status(s, plan) == {
            0: "completed",
            1: "completed",
            2: "interrupted",
            3: "pending",
        }
        entry = plan.next_trial(s)
        assert (entry.index, entry.label, entry.rotation_deg) == (2, "banana/fake", 0.0)
        _trial(s, 2, "failed", "gripper fault")
        assert next_entry(s, plan).index == 2, "a failed entry is offered again"
        skip_entry(s, 2, "banana split")
        assert plan.status(s)[2] == "skipped"
        assert next_entry(s, plan).index == 3
        _trial(s, 3, "completed")
        assert next_entry(s, plan) is None
        with pytest.raises(ValueError):
            skip_entry(s, 3, "  ")
        other = Plan.from_dict({"repeats": 3, "classes": ["kiwi/real"]})
        with pytest.raises(PlanError, match="different plan"):
            attach_plan(s, other)
