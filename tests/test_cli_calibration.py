"""Calibration in the headless commands: ``collect``, ``record`` and ``calibrate`` take (or
reuse) dark/white references the way the GUI does, so a headless dataset trains."""

from __future__ import annotations

import io
import json

import pytest

from spectrogui import cli
from spectrogui.core.grasp.plan import Plan, PlanError
from spectrogui.core.session import Session

FAST = ["--speed", "1.0", "--hold", "0.1", "--grip-speed", "1.0", "--rate", "150"]


@pytest.fixture(autouse=True)
def app_home(tmp_path, monkeypatch):
    """The app's home (settings, stored calibration) in a temporary folder."""
    home = tmp_path / "home"
    monkeypatch.setenv("SPECTROGUI_HOME", str(home))
    return home


def main(capsys, *argv) -> tuple[int, str, str]:
    """Run ``spectrogui ARGV`` in this process: (exit code, stdout, stderr)."""
    code = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def info(capsys, path) -> dict:
    code, out, err = main(capsys, "info", path, "--json")
    assert code == 0, err
    return json.loads(out)


def write_plan(path, extra=""):
    path.write_text(
        f'format = "spectrogui-plan"\nrepeats = 1\n{extra}classes = ["kiwi/real", "banana/fake"]\n'
    )
    return path


def test_collect_on_the_sim_rig_calibrates_by_itself_and_the_session_trains(
    tmp_path, capsys, fast_sim
):
    plan = write_plan(tmp_path / "plan.toml", extra='recalibrate_every = "1 trial"\n')
    out = tmp_path / "c.sgsession"
    code, stdout, err = main(
        capsys, "collect", "--rig", "sim", "--plan", plan, "--out", out, "--yes", *FAST
    )
    assert code == 0, err
    assert "the simulated table holds the probe cap" in stdout
    assert "calibrated: " in stdout and "pixels usable" in stdout
    assert "calibrating again: the plan re-takes them every 1 trial" in stdout
    assert "2 of 2 trials done" in stdout

    summary = info(capsys, out)
    assert summary["raw_counts"] is False
    refs = summary["references"]
    assert [r["trials"] for r in refs] == [[1], [2]]  # re-taken before the second trial
    assert [t["calibration_id"] for t in summary["trials"]] == [r["id"] for r in refs]
    assert all(r["n_pixels"] == 2048 and r["scans_to_average"] == 1 for r in refs)
    code, text, _ = main(capsys, "info", out)
    assert "calibration 1: " in text and "used by trial(s) 1" in text

    model = tmp_path / "m.sgmodel"
    code, stdout, err = main(
        capsys,
        *("train", out, "--out", model, "--models", "logistic", "--components", "2-3"),
        *("--folds", "2", "--split", "spectrum"),
    )
    assert code == 0, err
    assert model.exists() and "saved" in stdout


def test_a_saturated_white_reference_on_the_emulated_rig_is_refused_with_the_guis_message(
    tmp_path, capsys, monkeypatch
):
    pytest.importorskip("rtde_control")
    plan = write_plan(tmp_path / "plan.toml")
    out = tmp_path / "e.sgsession"
    # The operator presses Enter for the cap and for the tile, then gives up.
    monkeypatch.setattr("sys.stdin", io.StringIO("\n\n"))
    code, stdout, err = main(
        capsys,
        *("collect", "--rig", "emulated", "--plan", plan, "--out", out),
        *("--prompt-calibration", "--integration-time", "40", *FAST),
    )
    assert code == 1, stdout + err
    assert stdout.count("Cover the probe with its cap") == 1
    assert stdout.count("Hold the white tile against the probe, then press Enter") == 2
    refused = [ln for ln in stdout.splitlines() if "white reference refused" in ln]
    assert len(refused) == 1
    # The message of the calibration procedure, which the GUI's calibration panel shows.
    assert "White reference is saturated in" in refused[0]
    assert "Lower the integration time and record the references again." in refused[0]
    assert "no answer" in err and "Traceback" not in err
    with Session.open(out, read_only=True) as s:
        assert s.calibration() is None and s.trials() == []


def test_the_calibration_procedure_refuses_a_saturated_white_and_offers_the_step_again():
    from spectrogui.composition import build_station
    from spectrogui.core.spectra.calibration_procedure import CalibrationStep

    station = build_station("sim", spectrometer_rate_hz=100.0, n_scans=5)
    flow = station.calibration
    try:
        station.hub.configure_spectrometer(integration_time_ms=40.0)
        station.hub.start()
        flow.start()
        flow.record()

        assert flow.wait_for(CalibrationStep.WHITE_PROMPT, 10.0)  # advances by itself
        assert flow.error == ""
        flow.record()
        assert flow.wait_for(CalibrationStep.WHITE_PROMPT, 10.0)  # the tile is asked again
        assert flow.error.startswith("White reference is saturated in ")
        assert flow.calibration is None
    finally:
        station.close()


def test_no_calibration_sessions_are_labelled_raw_and_train_refuses_them(tmp_path, capsys):
    out = tmp_path / "raw.sgsession"
    code, _, err = main(
        capsys, "record", "--sim", "--seconds", "0.3", "--out", out, "--no-calibration"
    )
    assert code == 0, err
    assert "no calibration (--no-calibration)" in err and "dark reference" not in err
    summary = info(capsys, out)
    assert summary["raw_counts"] is True and summary["references"] == []
    assert summary["trials"][0]["calibration_id"] is None
    _, text, _ = main(capsys, "info", out)
    assert "calibration: none, raw counts (recorded with --no-calibration)" in text

    code, _, err = main(capsys, "train", out, "--out", tmp_path / "m.sgmodel")
    assert code == 1
    (line,) = err.strip().splitlines()[-1:]
    assert "--no-calibration" in line and "--calibration FILE" in line


def test_references_are_reused_from_a_session_or_the_apps_calibration(tmp_path, capsys):
    first = tmp_path / "first.sgsession"
    code, stdout, err = main(capsys, "calibrate", "--rig", "sim", "--out", first)
    assert code == 0, err
    assert "references stored in" in stdout
    (taken,) = info(capsys, first)["references"]

    second = tmp_path / "second.sgsession"
    code, _, err = main(
        capsys, "record", "--sim", "--seconds", "0.3", "--out", second, "--calibration", first
    )
    assert code == 0, err
    assert "calibration from" in err and "dark reference" not in err
    (reused,) = info(capsys, second)["references"]
    assert reused["acquired_at"] == taken["acquired_at"] and reused["trials"] == [1]

    # A second recording into the same session keeps its (still valid) references.
    code, _, err = main(capsys, "record", "--sim", "--seconds", "0.3", "--out", second)
    assert code == 0, err
    assert "calibration stored in the session" in err and "dark reference" not in err
    refs = info(capsys, second)["references"]
    assert {r["acquired_at"] for r in refs} == {taken["acquired_at"]}
    assert sorted(t for r in refs for t in r["trials"]) == [1, 2]

    # References taken at another integration time cannot be used.
    code, _, err = main(
        capsys,
        *("record", "--sim", "--seconds", "0.3", "--out", tmp_path / "x.sgsession"),
        *("--calibration", first, "--integration-time", "3"),
    )
    assert code == 1 and "integration time is now 3 ms" in err
    assert not (tmp_path / "x.sgsession").exists()

    # The app's stored calibration: written by `calibrate --home`, reused by `home`.
    code, stdout, err = main(capsys, "calibrate", "--rig", "sim", "--home")
    assert code == 0, err
    assert "app's calibration" in stdout
    third = tmp_path / "third.sgsession"
    code, _, err = main(
        capsys, "record", "--sim", "--seconds", "0.3", "--out", third, "--calibration", "home"
    )
    assert code == 0, err
    assert "calibration from home" in err


def test_recalibrate_every_is_read_as_trials_or_minutes_and_bad_values_name_the_key():
    def plan(value):
        return Plan.from_dict({"classes": ["kiwi/real"], "recalibrate_every": value}, "p.toml")

    assert str(plan(5).recalibrate_every) == "5 trials"
    assert str(plan("1 trial").recalibrate_every) == "1 trial"
    every_30 = plan("30 min").recalibrate_every
    assert every_30.due(99, 29 * 60.0) is False and every_30.due(0, 30 * 60.0) is True
    assert plan(3).recalibrate_every.due(3, 0.0) and not plan(3).recalibrate_every.due(2, 1e6)
    assert Plan.from_dict(plan("30 min").to_dict()).recalibrate_every == every_30
    # A plan without it is stored as before, so sessions of older plans still resume.
    assert "recalibrate_every" not in Plan.from_dict({"classes": ["kiwi/real"]}).to_dict()
    for bad in ("3 hours", 0, -2, 2.5, "x trials", True):
        with pytest.raises(PlanError, match=r"p\.toml: recalibrate_every must be"):
            plan(bad)
