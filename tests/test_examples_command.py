"""`spectrogui examples`: the example plan and rig file, out of the package, to edit."""

from __future__ import annotations

from pathlib import Path

from spectrogui.cli import main
from spectrogui.core.grasp.plan import load_plan
from spectrogui.devices.config import load_rig_config

ROOT = Path(__file__).resolve().parents[1]


def test_examples_are_written_and_read_back_as_a_plan_and_a_rig_file(tmp_path, capsys):
    assert main(["examples", str(tmp_path / "lab")]) == 0
    plan, rig = tmp_path / "lab" / "example_plan.toml", tmp_path / "lab" / "rig_example.toml"
    assert plan.read_bytes() == (ROOT / "resources" / "example_plan.toml").read_bytes()
    assert len(load_plan(plan)) > 0
    assert load_rig_config(rig).name
    assert f"wrote {plan}" in capsys.readouterr().out


def test_an_edited_file_is_never_overwritten(tmp_path, capsys):
    mine = tmp_path / "example_plan.toml"
    mine.write_text("# my plan\n")
    assert main(["examples", str(tmp_path)]) == 0
    assert mine.read_text() == "# my plan\n"
    assert "exists: left as it is" in capsys.readouterr().out
    assert (tmp_path / "rig_example.toml").exists()
