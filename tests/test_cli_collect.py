"""``spectrogui collect``: a plan run headless on the simulated rig, killed and resumed."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from spectrogui.core.grasp.plan import load_plan, next_entry
from spectrogui.core.session import Session

# Simulated grasps faster than real time in the collect processes (they stop in HOLD or
# at a phase's start, never in the middle of a move): tests/conftest.py::fast_sim.
pytestmark = pytest.mark.usefixtures("fast_sim")

FAST = ["--speed", "1.0", "--hold", "0.1", "--grip-speed", "1.0", "--rate", "150"]


def _env() -> dict[str, str]:
    """This process's environment (as the test's fixtures left it), offscreen."""
    return dict(os.environ, QT_QPA_PLATFORM="offscreen")


def write_plan(path, classes='["kiwi/real", "banana/fake"]', extra=""):
    path.write_text(
        f'format = "spectrogui-plan"\nrepeats = 2\nrotation_step_deg = 20\n'
        f"{extra}classes = {classes}\n"
    )
    return path


def collect(*args, timeout=90):
    return subprocess.run(
        [sys.executable, "-m", "spectrogui", "collect", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=_env(),
    )


def test_killed_during_trial_3_a_second_run_resumes_and_finishes_the_plan(tmp_path):
    plan_path = write_plan(tmp_path / "plan.toml")
    out = tmp_path / "c.sgsession"
    args = [
        sys.executable,
        "-m",
        "spectrogui",
        "collect",
        "--rig",
        "sim",
        "--plan",
        str(plan_path),
        "--out",
        str(out),
        "--yes",
        *FAST,
        "--hold",
        "1.5",
    ]
    with open(tmp_path / "stderr.txt", "w") as err:
        proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=err, text=True, env=_env())
        seen = []
        try:
            deadline = time.monotonic() + 60
            for line in proc.stdout:
                seen.append(line.rstrip())
                if line.startswith("trial 3/4") and line.rstrip().endswith(": HOLD"):
                    time.sleep(0.3)  # let a commit land inside the trial
                    proc.send_signal(signal.SIGKILL)
                    break
                assert time.monotonic() < deadline, "trial 3 never reached HOLD"
            proc.wait(10)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait(10)
            proc.stdout.close()
    assert proc.returncode == -signal.SIGKILL, seen
    assert any("Place Kiwi (real), rotated 20°" in s for s in seen)
    plan = load_plan(plan_path)
    with Session.open(out, read_only=True) as s:
        assert next_entry(s, plan).index == 2, "resume offers trial 3"

    res = collect("--rig", "sim", "--plan", str(plan_path), "--out", str(out), "--yes", *FAST)
    assert res.returncode == 0, res.stderr
    assert "resuming" in res.stdout and "at trial 3 of 4" in res.stdout
    assert "trial 1/4" not in res.stdout
    assert "4 of 4 trials done" in res.stdout
    with Session.open(out, read_only=True) as s:
        trials = s.trials()
        done = [t for t in trials if t.status == "completed"]
        assert [(t.plan_index, t.label, t.rotation_deg) for t in done] == [
            (0, "kiwi/real", 0.0),
            (1, "kiwi/real", 20.0),
            (2, "banana/fake", 0.0),
            (3, "banana/fake", 20.0),
        ]
        assert [(t.status, t.plan_index) for t in trials if t.status != "completed"] == [
            ("interrupted", 2)
        ]
        assert len(trials) == 5
        assert all(t.counts.get("spectrometer", 0) > 0 for t in done)
        assert next_entry(s, plan) is None

    again = collect("--plan", str(plan_path), "--out", str(out), "--yes")
    assert again.returncode == 0 and "already complete" in again.stdout


def test_bad_plans_and_rigs_are_usage_errors_with_one_line(tmp_path):
    out = tmp_path / "x.sgsession"
    bad = write_plan(tmp_path / "bad.toml", classes='["kiwi/rael"]')
    res = collect("--plan", str(bad), "--out", str(out), "--yes")
    assert res.returncode == 2
    assert "classes[0].id" in res.stderr and "Traceback" not in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
    assert not out.exists(), "a bad call leaves no file"
    good = write_plan(tmp_path / "good.toml")
    res = collect("--rig", "lab.toml", "--plan", str(good), "--out", str(out), "--yes")
    assert res.returncode == 2 and "simulated rig" in res.stderr
    res = collect("--plan", str(good), "--out", str(out), "--speed", "9", "--yes")
    assert res.returncode == 2 and "speed" in res.stderr
    res = collect("--out", str(out))
    assert res.returncode == 2 and "--plan" in res.stderr


def test_without_yes_the_prompts_wait_for_the_operator_and_q_quits(tmp_path):
    plan = write_plan(tmp_path / "plan.toml")
    out = tmp_path / "q.sgsession"
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "spectrogui",
            "collect",
            "--plan",
            str(plan),
            "--out",
            str(out),
            *FAST,
        ],
        input="\nq\n",
        capture_output=True,
        text=True,
        timeout=60,
        env=_env(),
    )
    assert res.returncode == 0, res.stderr
    assert "trial 1/4 kiwi/real rotated 0°: completed" in res.stdout
    assert "trial 2/4" not in res.stdout
    with Session.open(out, read_only=True) as s:
        assert [t.status for t in s.trials()] == ["completed"]


def test_ctrl_c_aborts_the_trial_in_progress_and_keeps_its_data(tmp_path):
    plan = write_plan(tmp_path / "plan.toml")
    out = tmp_path / "i.sgsession"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "spectrogui",
            "collect",
            "--plan",
            str(plan),
            "--out",
            str(out),
            "--yes",
            *FAST,
            "--hold",
            "1.0",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=_env(),
    )
    try:
        for line in proc.stdout:
            if line.rstrip().endswith(": LIFT"):
                proc.send_signal(signal.SIGINT)
                break
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)
    assert proc.returncode == 130, err
    assert "aborted" in err
    with Session.open(out, read_only=True) as s:
        (trial,) = s.trials()
        assert trial.status == "aborted" and "Ctrl+C" in trial.reason
        assert trial.counts.get("spectrometer", 0) > 0


def test_a_plan_records_its_trials_and_their_roll_not_the_idle_time_between_them(tmp_path):
    """A 2x2 plan answered at an operator's pace (1.5 s idle before every trial, the
    recording still open): the spectrometer stream holds at most 1.5x the trials'
    spectra (a 0.25 s pre/post roll included), and ``info --json`` lists exactly 4 trials."""
    import json

    plan = write_plan(tmp_path / "plan.toml")
    out = tmp_path / "idle.sgsession"
    proc = subprocess.Popen(
        [sys.executable, "-m", "spectrogui", "collect", "--plan", str(plan), "--out", str(out)]
        + [*FAST, "--hold", "1.5", "--roll", "0.25"],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=_env(),
    )
    try:
        seen, answered = "", 0
        while chunk := os.read(proc.stdout.fileno(), 4096):  # the prompt has no newline
            seen += chunk.decode(errors="replace")
            while seen.count("press Enter") > answered:
                time.sleep(1.5)  # the operator places the object: idle, recording open
                proc.stdin.write("\n")
                proc.stdin.flush()
                answered += 1
        proc.wait(timeout=60)
        assert answered == 4, seen
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, proc.stderr.read()
    with Session.open(out, read_only=True) as s:
        trials = s.trials()
        in_trials = sum(s.counts(t.id).get("spectrometer", 0) for t in trials)
        total = s.counts().get("spectrometer", 0)
    assert in_trials > 0 and total > in_trials, "the pre/post roll is stored too"
    assert total <= 1.5 * in_trials, f"{total} spectra stored for {in_trials} in trials"
    info = subprocess.run(
        [sys.executable, "-m", "spectrogui", "info", str(out), "--json"],
        capture_output=True,
        text=True,
        timeout=60,
        env=_env(),
    )
    assert info.returncode == 0, info.stderr
    assert len(json.loads(info.stdout)["trials"]) == 4
