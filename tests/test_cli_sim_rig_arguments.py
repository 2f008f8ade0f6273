"""``record``, ``collect`` and ``calibrate`` check ``--seed``, ``--rate`` and ``--time-scale``
the same way: a bad value is one line naming the option, exit 2, and nothing is written."""

from __future__ import annotations

import pytest

#: The arguments each command needs besides the one under test.
COMMANDS = {
    "record": ["record", "--sim", "--seconds", "0.2", "--out", "{tmp}/r.sgsession"],
    "collect": ["collect", "--plan", "{tmp}/plan.toml", "--out", "{tmp}/c.sgsession", "--yes"],
    "calibrate": ["calibrate", "--out", "{tmp}/k.sgsession"],
}

BAD = [
    (["--seed", "-5"], "--seed", "must be 0 or more, not -5"),
    (["--seed", "1.5"], "--seed", "must be a whole number"),
    (["--rate", "20000"], "--rate", "must be at most 8000 spectra/s"),
    (["--rate", "0"], "--rate", "must be a positive number"),
    (["--rate", "nan"], "--rate", "must be a positive number"),
    (["--time-scale", "-1"], "--time-scale", "must be a positive number"),
    (["--time-scale", "1e6"], "--time-scale", "must be at most 100"),
]


def _argv(command: str, extra: list[str], tmp_path) -> list[str]:
    (tmp_path / "plan.toml").write_text('format = "spectrogui-plan"\nclasses = ["kiwi/real"]\n')
    return [a.replace("{tmp}", str(tmp_path)) for a in COMMANDS[command]] + extra


def _written(tmp_path) -> list[str]:
    return sorted(p.name for p in tmp_path.iterdir() if p.name != "plan.toml")


@pytest.mark.parametrize("command", sorted(COMMANDS))
@pytest.mark.parametrize("extra, option, words", BAD, ids=[" ".join(b[0]) for b in BAD])
def test_a_bad_seed_rate_or_time_scale_is_one_line_with_exit_2_in_every_command(
    run_cli, tmp_path, command, extra, option, words
):
    res = run_cli(*_argv(command, extra, tmp_path))
    assert res.returncode == 2, res.stderr
    assert "Traceback" not in res.stderr
    error = [ln for ln in res.stderr.splitlines() if "error" in ln]
    assert len(error) == 1, res.stderr
    assert f"argument {option}: {words}" in error[0], error[0]
    assert _written(tmp_path) == []


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_a_top_level_rate_the_simulated_spectrometer_cannot_reach_is_refused_alike(
    run_cli, tmp_path, command
):
    res = run_cli("--rate", "20000", *_argv(command, [], tmp_path))
    assert res.returncode == 2, res.stderr
    assert f"spectrogui {command}: --rate must be at most 8000 spectra/s" in res.stderr
    assert _written(tmp_path) == []


@pytest.mark.parametrize("command", ["collect", "calibrate"])
def test_a_time_scale_on_the_emulated_rig_is_refused_because_real_devices_keep_real_time(
    run_cli, tmp_path, command
):
    argv = _argv(command, ["--rig", "emulated", "--time-scale", "4"], tmp_path)
    if command == "collect":
        argv.remove("--yes")
    res = run_cli(*argv)
    assert res.returncode == 2, res.stderr
    assert "--time-scale applies to the simulated rig and to replays" in res.stderr
    assert _written(tmp_path) == []


def test_the_time_scale_makes_the_simulated_fingers_that_many_times_faster():
    from spectrogui.composition import build_station

    normal = build_station("sim")
    fast = build_station("sim", time_scale=4.0)
    try:
        base = normal.rig.gripper._speed_mm_s(0.5)
        assert fast.rig.gripper._speed_mm_s(0.5) == pytest.approx(4.0 * base)
    finally:
        normal.close()
        fast.close()
