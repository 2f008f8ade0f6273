"""The grasp wizard on the simulated rig, clicked through like a technician would."""

from __future__ import annotations

import sqlite3

import numpy as np
from PySide6 import QtCore, QtWidgets

from spectrogui.core.grasp.sequence import PHASES, phase_name
from spectrogui.core.session import Session, SessionError

from ..grasp_checks import check_grasp_trials
from .test_main_window import type_value

LEFT = QtCore.Qt.MouseButton.LeftButton


def click(qtbot, button) -> None:
    assert button.isVisible() and button.isEnabled(), f"{button.text()!r} is not clickable"
    qtbot.mouseClick(button, LEFT)


def plan_by_clicks(qtbot, wiz, classes, repeats: int, session_path) -> None:
    """Tick ``classes``, type the repeats, a fast arm speed and a short hold, the session."""
    editor = wiz.editor
    for cid in classes:
        editor.filter.setFocus()
        editor.filter.selectAll()
        qtbot.keyClicks(editor.filter, cid.split("/")[0])
        items = [editor.classes.item(i) for i in range(editor.classes.count())]
        item = next(i for i in items if i.data(QtCore.Qt.ItemDataRole.UserRole) == cid)
        assert not item.isHidden()
        rect = editor.classes.visualItemRect(item)
        # a click on the check box at the left of the row ticks it
        qtbot.mouseClick(
            editor.classes.viewport(), LEFT, pos=QtCore.QPoint(rect.left() + 10, rect.center().y())
        )
        if item.checkState() != QtCore.Qt.CheckState.Checked:  # style puts it elsewhere
            item.setCheckState(QtCore.Qt.CheckState.Checked)
    editor.filter.clear()
    type_value(qtbot, editor.repeats, str(repeats))
    type_value(qtbot, wiz.speed, "0.5")
    type_value(qtbot, wiz.hold, "0.2")
    type_value(qtbot, wiz.grip_speed, "1")
    wiz.session_path.setFocus()
    wiz.session_path.selectAll()
    qtbot.keyClicks(wiz.session_path, str(session_path))
    assert editor.checked_classes() == list(classes)
    n = len(classes) * repeats
    assert f"= {n} trial{'s' if n != 1 else ''}" in editor.summary.text()


def run_trial(qtbot, wiz, *, confirm: bool = False) -> str:
    """Click Start (and confirm the first motion); wait for the trial to end."""
    ended = []
    wiz.trialEnded.connect(ended.append)
    try:
        click(qtbot, wiz.start_button)
        if confirm:
            assert wiz.confirm_box.isVisible(), "no confirmation before the first motion"
            assert "workspace" in wiz.confirm_text.text()
            assert not wiz.run.running, "the arm moved before the operator confirmed"
            click(qtbot, wiz.confirm_yes)
        qtbot.waitUntil(lambda: wiz.run.running or ended, timeout=5000)
        qtbot.waitUntil(lambda: bool(ended), timeout=30000)
    finally:
        wiz.trialEnded.disconnect(ended.append)
    return ended[0]


def begin_and_start(qtbot, wiz):
    """Begin the plan on screen, start its first trial, confirm the first motion; returns
    the grasp sequence."""
    click(qtbot, wiz.begin_button)
    click(qtbot, wiz.start_button)
    click(qtbot, wiz.confirm_yes)
    return wiz.run.sequence


def close_plan_and_open(qtbot, win, path) -> Session:
    """Click *Close plan*, wait until the recording is flushed, open the session read-only."""
    click(qtbot, win.wizard.close_button)
    qtbot.waitUntil(
        lambda: not win.ctx.recording.recording and not win.ctx.recording.stopping, timeout=20000
    )
    return Session.open(path, read_only=True)


def fail_during_hold(qtbot, wiz, seq, inject) -> str:
    """Wait for HOLD, call ``inject()`` (a device fault), wait for the trial to end and
    return what the wizard's attention box says."""
    qtbot.waitUntil(lambda: seq.phase == "HOLD", timeout=20000)
    inject()
    qtbot.waitUntil(lambda: seq.result is not None, timeout=5000)
    wiz.refresh()
    assert wiz.attention_box.isVisible()
    return wiz.attention_text.text()


def trial_statuses(qtbot, win, path) -> list[str]:
    """Close the plan and return the status of each trial in the session, in order."""
    s = close_plan_and_open(qtbot, win, path)
    try:
        return [t.status for t in s.trials()]
    finally:
        s.close()


def test_a_2x2_plan_through_the_wizard_gives_4_labelled_trials(
    qtbot, open_window, tmp_path, fast_sim
):
    win = open_window()
    wiz = win.wizard
    path = tmp_path / "plan.sgsession"
    plan_by_clicks(qtbot, wiz, ["kiwi/real", "banana/fake"], 2, path)
    click(qtbot, wiz.begin_button)
    assert "4 trials" in wiz.message.text()
    # It says where the plan runs, without a second "Dry run" beside the Dry run button.
    assert "simulated rig" in wiz.message.text() and "Dry run" not in wiz.message.text()
    assert wiz.place_label.text() == "Place: Kiwi (real)"
    assert "Trial 1 of 4" in wiz.detail_label.text()
    assert win.labelling_panel.current.text() == "Kiwi (real)"
    assert wiz.plan_table.row_texts() == [
        ("Kiwi (real)  ◀ now", "0 / 2"),
        ("Banana (fake)", "0 / 2"),
    ]

    type_value(qtbot, wiz.hold, "1")  # the first trial: HOLD long enough to be drawn
    seq, entered = wiz.run.sequence, []
    remove = seq.add_listener(lambda *_: seq.running and entered.append(seq.phase))
    seen_phases = []
    timer = QtCore.QTimer()
    timer.timeout.connect(lambda: seen_phases.append(wiz.phases.lit_text()))
    timer.start(10)
    assert run_trial(qtbot, wiz, confirm=True) == "completed"
    timer.stop()
    remove()
    type_value(qtbot, wiz.hold, "0.2")
    # The grasp went through every phase in order; the strip lit them in that order (a
    # phase shorter than a redraw may pass unseen; HOLD lasts 1 s: 30 redraws).
    entered = [p for p in entered if p is not None]
    assert [p for i, p in enumerate(entered) if i == 0 or p != entered[i - 1]] == list(PHASES)
    lit = [p for i, p in enumerate(seen_phases) if p and (i == 0 or p != seen_phases[i - 1])]
    strip = [p.replace("_", "-") for p in PHASES]
    positions = [strip.index(p, 1 if i and p == "HOME" else 0) for i, p in enumerate(lit)]
    assert lit[0] == "HOME" and "HOLD" in lit and positions == sorted(positions), lit
    wiz.refresh()
    assert "Rotate the Kiwi (real) by 20° (to 20°)" in wiz.prompt_label.text()
    assert "Trial 2 of 4" in wiz.detail_label.text()
    assert wiz.plan_table.row_texts()[0][1] == "1 / 2"
    assert "left" in wiz.plan_table.eta.text()

    assert run_trial(qtbot, wiz) == "completed"
    wiz.refresh()
    assert "Swap the object" in wiz.prompt_label.text()
    assert "Banana (fake)" in wiz.prompt_label.text()
    assert wiz.place_label.text() == "Place: Banana (fake)"
    assert win.labelling_panel.current.text() == "Banana (fake)"
    assert run_trial(qtbot, wiz) == "completed"
    assert run_trial(qtbot, wiz) == "completed"
    wiz.refresh()
    assert wiz.place_label.text() == "Plan complete"
    assert wiz.plan_table.overall.value() == 4
    assert not wiz.start_button.isEnabled()

    s = close_plan_and_open(qtbot, win, path)
    try:
        trials = s.trials()
        assert [(t.label, t.rotation_deg, t.plan_index, t.status) for t in trials] == [
            ("kiwi/real", 0.0, 0, "completed"),
            ("kiwi/real", 20.0, 1, "completed"),
            ("banana/fake", 0.0, 2, "completed"),
            ("banana/fake", 20.0, 3, "completed"),
        ]
        check_grasp_trials(s, trials)
    finally:
        s.close()


def test_stop_key_during_close_aborts_keeps_data_and_locks_motion(qtbot, open_window, tmp_path):
    win = open_window()
    wiz = win.wizard
    path = tmp_path / "abort.sgsession"
    plan_by_clicks(qtbot, wiz, ["lemon/real"], 1, path)
    type_value(qtbot, wiz.grip_speed, "0.05")  # CLOSE lasts long enough to press Esc in it
    seq = begin_and_start(qtbot, wiz)
    qtbot.waitUntil(lambda: seq.phase == "CLOSE", timeout=20000)
    qtbot.wait(150)
    qtbot.waitUntil(lambda: QtWidgets.QApplication.activeWindow() is win, timeout=3000)
    arm = win.ctx.rig.arm
    qtbot.keyClick(win, QtCore.Qt.Key.Key_Escape)
    assert seq.abort_ns is not None, "Esc did not reach the Stop"
    assert not arm.state().moving, "the arm still moves once Esc has been handled"
    qtbot.waitUntil(lambda: seq.result is not None, timeout=5000)
    pose = arm.state().tcp_pose.copy()
    wiz.refresh()
    assert wiz.attention_box.isVisible()
    assert "aborted in CLOSE: stopped by the operator" in wiz.attention_text.text()
    assert "Nothing moves until you confirm" in wiz.attention_text.text()
    assert not wiz.start_button.isEnabled()
    qtbot.wait(300)
    assert np.allclose(arm.state().tcp_pose, pose), "the arm moved after the stop"
    with qtbot.assertNotEmitted(wiz.trialEnded, wait=0):
        wiz.start_trial()  # the keyboard route to Start is refused too
    assert not wiz.run.running
    # The operator confirms, then retries: the second attempt completes.
    click(qtbot, wiz.safe_button)
    wiz.refresh()
    assert not wiz.safe_button.isEnabled() and wiz.retry_button.isEnabled()
    type_value(qtbot, wiz.grip_speed, "1")
    ended = []
    wiz.trialEnded.connect(ended.append)
    click(qtbot, wiz.retry_button)
    qtbot.waitUntil(lambda: bool(ended), timeout=30000)
    assert ended == ["completed"]
    wiz.refresh()
    assert wiz.place_label.text() == "Plan complete"
    s = close_plan_and_open(qtbot, win, path)
    try:
        statuses = [(t.status, t.reason) for t in s.trials()]
        assert statuses[0] == ("aborted", "stopped by the operator")
        assert statuses[-1][0] == "completed"
        first = s.trials()[0]
        assert len(s.spectra(first.id)) > 0, "the aborted trial keeps its spectra"
    finally:
        s.close()


def test_gripper_fault_mid_trial_fails_it_with_the_reason_then_skip_needs_one(
    qtbot, open_window, tmp_path
):
    win = open_window()
    wiz = win.wizard
    path = tmp_path / "fault.sgsession"
    plan_by_clicks(qtbot, wiz, ["plum/real", "pear/real"], 1, path)
    type_value(qtbot, wiz.grip_speed, "0.05")
    seq = begin_and_start(qtbot, wiz)
    qtbot.waitUntil(lambda: seq.phase == "CLOSE", timeout=20000)
    hub = win.ctx.hub
    at_close = hub.latest("spectrometer").seq
    # Into CLOSE (about 1 s at this finger speed) by 3 spectra: the trial has data to keep
    # (counted, not timed: on a loaded machine 300 ms of waiting outlasted CLOSE).
    qtbot.waitUntil(lambda: hub.latest("spectrometer").seq >= at_close + 3, timeout=5000)
    assert seq.phase == "CLOSE"
    win.ctx.rig.gripper.inject_fault(0x0B)  # a major fault, as the Robotiq reports it
    qtbot.waitUntil(lambda: seq.result is not None, timeout=5000)
    wiz.refresh()
    assert wiz.attention_box.isVisible()
    text = wiz.attention_text.text()
    assert "failed in CLOSE" in text and "fault" in text.lower(), text
    # Skipping needs a reason.
    click(qtbot, wiz.skip_button)
    assert "say why" in wiz.message.text()
    assert wiz.run.current.label == "plum/real"
    wiz.skip_reason.setFocus()
    qtbot.keyClicks(wiz.skip_reason, "fruit bruised")
    qtbot.keyClick(wiz.skip_reason, QtCore.Qt.Key.Key_Return)
    wiz.refresh()
    assert wiz.place_label.text() == "Place: Pear (real)"
    assert not wiz.attention_box.isVisible()
    win.ctx.rig.gripper.clear_fault()
    s = close_plan_and_open(qtbot, win, path)
    try:
        (trial,) = s.trials()
        assert trial.status == "failed" and "fault" in trial.reason.lower()
        assert len(s.spectra(trial.id)) > 0, "the failed trial keeps its data"
        from spectrogui.core.grasp.plan import skips

        assert skips(s) == {0: "fruit bruised"}
    finally:
        s.close()


def test_protective_stop_mid_trial_fails_it_and_retry_completes(
    qtbot, open_window, tmp_path, fast_sim
):
    win = open_window()
    wiz = win.wizard
    path = tmp_path / "pstop.sgsession"
    plan_by_clicks(qtbot, wiz, ["mango/fake"], 1, path)
    type_value(qtbot, wiz.hold, "2")
    seq = begin_and_start(qtbot, wiz)
    shown = fail_during_hold(qtbot, wiz, seq, win.ctx.rig.arm.inject_protective_stop)
    assert "failed in HOLD" in shown and "protective stop" in shown
    win.ctx.rig.arm.clear_protective_stop()
    type_value(qtbot, wiz.hold, "0.2")
    ended = []
    wiz.trialEnded.connect(ended.append)
    click(qtbot, wiz.retry_button)
    qtbot.waitUntil(lambda: bool(ended), timeout=30000)
    assert ended == ["completed"]
    assert trial_statuses(qtbot, win, path) == ["failed", "completed"]


def test_an_object_slipping_out_fails_the_trial_unless_the_check_is_off(
    qtbot, open_window, tmp_path, fast_sim
):
    win = open_window()
    wiz = win.wizard
    path = tmp_path / "slip.sgsession"
    plan_by_clicks(qtbot, wiz, ["peach/real"], 1, path)
    type_value(qtbot, wiz.hold, "2")
    assert wiz.check_held.isChecked()  # on by default
    seq = begin_and_start(qtbot, wiz)
    shown = fail_during_hold(qtbot, wiz, seq, win.ctx.rig.gripper.slip)
    assert "failed in HOLD" in shown and "slipped out of the fingers" in shown
    tabs = wiz.findChild(QtWidgets.QTabWidget, "wizardTabs")
    qtbot.mouseClick(
        tabs.tabBar(), QtCore.Qt.MouseButton.LeftButton, pos=tabs.tabBar().tabRect(0).center()
    )  # back to the Plan page
    click(qtbot, wiz.check_held)  # a deliberately soft object: do not check this time
    assert not win.ctx.settings["sequence.check_held"].value
    ended = []
    wiz.trialEnded.connect(ended.append)
    click(qtbot, wiz.retry_button)
    qtbot.waitUntil(lambda: seq.phase == "HOLD", timeout=20000)
    win.ctx.rig.gripper.slip()
    qtbot.waitUntil(lambda: bool(ended), timeout=30000)
    assert ended == ["completed"], seq.result
    assert trial_statuses(qtbot, win, path) == ["failed", "completed"]


def test_a_variety_renamed_during_a_plan_is_named_anew_in_the_prompts(
    qtbot, open_window, tmp_path, fast_sim
):
    win = open_window()
    wiz = win.wizard
    plan_by_clicks(qtbot, wiz, ["kiwi/real"], 2, tmp_path / "rename.sgsession")
    click(qtbot, wiz.begin_button)
    assert run_trial(qtbot, wiz, confirm=True) == "completed"
    win.ctx.taxonomy.rename("kiwi", "Gold kiwi")  # what the taxonomy editor does
    wiz.refresh()
    assert wiz.place_label.text() == "Place: Gold kiwi (real)"
    assert "Rotate the Gold kiwi (real) by 20°" in wiz.prompt_label.text()


def test_relabel_during_the_trial_becomes_a_label_event(qtbot, open_window, tmp_path, fast_sim):
    win = open_window()
    wiz = win.wizard
    panel = win.labelling_panel
    path = tmp_path / "relabel.sgsession"
    plan_by_clicks(qtbot, wiz, ["orange/real"], 1, path)
    type_value(qtbot, wiz.hold, "1.5")
    seq = begin_and_start(qtbot, wiz)
    qtbot.waitUntil(lambda: seq.phase == "HOLD", timeout=20000)
    # The technician sees it is the fake one: Alt+F on the labelling panel.
    panel.kind_buttons["fake"].click()
    assert panel.current.text() == "Orange (fake)"
    qtbot.waitUntil(lambda: "set to Orange (fake)" in wiz.message.text(), timeout=2000)
    qtbot.waitUntil(lambda: seq.result is not None, timeout=30000)
    s = close_plan_and_open(qtbot, win, path)
    try:
        (trial,) = s.trials()
        assert trial.label == "orange/fake"
        history = [(h.old, h.new) for h in s.label_history(trial.id) if h.field == "label"]
        assert history[0] == (None, "orange/real") and history[-1] == ("orange/real", "orange/fake")
    finally:
        s.close()


def _has_trial(path, *, plan_index: int) -> bool:
    """True once the session being recorded at ``path`` stores a trial of ``plan_index``."""
    try:
        with Session.open(path, read_only=True) as s:
            return any(t.plan_index == plan_index for t in s.trials())
    except (SessionError, sqlite3.Error):  # not created yet, or mid-write: not yet
        return False


def test_killed_during_trial_3_the_wizard_offers_to_resume_at_trial_3(
    qtbot, open_window, app_home, tmp_path, fast_sim
):
    import os
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    path = tmp_path / "resume.sgsession"
    driver = Path(__file__).with_name("wizard_driver.py")
    env = dict(os.environ, QT_QPA_PLATFORM="offscreen")
    proc = subprocess.Popen(
        [sys.executable, str(driver), str(app_home), str(path), "kiwi/real,lime/real", "2"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    seen = []
    try:
        while True:
            line = proc.stdout.readline()
            if not line:
                break
            seen.append(line.strip())
            if line.strip() == "PHASE 3 HOLD":
                # HOLD lasts 1 s in the driver: kill once trial 3 is stored (the recorder
                # writes a trial's row behind the sequence; under load that takes a while).
                deadline = time.monotonic() + 20
                while not _has_trial(path, plan_index=2) and time.monotonic() < deadline:
                    time.sleep(0.02)
                proc.send_signal(signal.SIGKILL)
                break
    finally:
        if proc.poll() is None:
            proc.wait(20)
        err = proc.stderr.read()
        proc.stdout.close()
        proc.stderr.close()
    assert proc.returncode == -signal.SIGKILL, (seen, err)

    win = open_window()  # the same home: the wizard remembers the session
    wiz = win.wizard
    assert wiz.resume_box.isVisible()
    assert "2 of 4 trials done" in wiz.resume_text.text()
    assert wiz.resume_button.text() == "Resume at trial 3"
    assert "interrupted" in wiz.resume_text.text()
    type_value(qtbot, wiz.speed, "0.5")
    type_value(qtbot, wiz.hold, "0.2")
    type_value(qtbot, wiz.grip_speed, "1")
    click(qtbot, wiz.resume_button)
    assert "Resumed: 2 of 4" in wiz.message.text()
    assert "Trial 3 of 4" in wiz.detail_label.text()
    assert wiz.place_label.text() == "Place: Lime (real)"
    assert run_trial(qtbot, wiz, confirm=True) == "completed"
    assert run_trial(qtbot, wiz) == "completed"
    wiz.refresh()
    assert wiz.place_label.text() == "Plan complete"
    s = close_plan_and_open(qtbot, win, path)
    try:
        st = [(t.plan_index, t.status) for t in s.trials()]
        assert sorted(st) == [
            (0, "completed"),
            (1, "completed"),
            (2, "completed"),
            (2, "interrupted"),
            (3, "completed"),
        ], st
    finally:
        s.close()


def test_dry_run_runs_the_plan_on_the_simulated_rig_in_the_background(
    qtbot, open_window, tmp_path, fast_sim
):
    win = open_window()
    wiz = win.wizard
    plan_by_clicks(qtbot, wiz, ["avocado/real"], 2, tmp_path / "unused.sgsession")
    with qtbot.waitSignal(wiz.dry_run.finished, timeout=90000) as blocker:
        click(qtbot, wiz.dry_button)
        assert wiz.dry_button.text() == "Stop dry run"
        qtbot.waitUntil(lambda: "Dry run (" in wiz.dry_label.text(), timeout=30000)
        assert wiz.run is None, "a dry run opens no plan here"
    ok, summary = blocker.args
    assert ok, summary
    assert "2 of 2 trials completed" in wiz.dry_label.text()
    assert wiz.dry_button.text() == "Dry run (simulated)"
    assert not (tmp_path / "unused.sgsession").exists(), "the dry run wrote no real session"


def test_the_wizard_drives_the_real_drivers_against_the_emulators(qtbot, open_window, tmp_path):
    import pytest

    pytest.importorskip("rtde_control")
    win = open_window(rig="emulated")
    wiz = win.wizard
    path = tmp_path / "emulated.sgsession"
    plan_by_clicks(qtbot, wiz, ["peach/fake"], 1, path)
    click(qtbot, wiz.begin_button)
    assert "Dry run" not in wiz.message.text()
    assert run_trial(qtbot, wiz, confirm=True) == "completed", wiz.attention_text.text()
    s = close_plan_and_open(qtbot, win, path)
    try:
        (trial,) = s.trials()
        assert (trial.label, trial.status) == ("peach/fake", "completed")
        check_grasp_trials(s, [trial])
        grip = s.gripper_states(trial.id)
        assert (grip["object"] == 2).sum() > 5, "the Robotiq driver reported contact while closing"
    finally:
        s.close()


#: Per phase STOP is pressed in: settings that make that phase last long enough to press
#: it (arm speed m/s, hold s, finger speed) — the rest of the trial stays fast.
_SLOW_IN = {
    "HOME": ("0.2", "0.2", "1"),
    "PRE_GRASP": ("0.2", "0.2", "1"),
    "GRASP": ("0.2", "0.2", "1"),
    "CLOSE": ("0.5", "0.2", "0.05"),
    "LIFT": ("0.2", "0.2", "1"),
    "HOLD": ("0.5", "1", "1"),
    "LOWER": ("0.2", "0.2", "1"),
    "RELEASE": ("0.5", "0.2", "0.05"),
    "HOME return": ("0.2", "0.2", "1"),
}


def test_stop_in_every_phase_stores_what_the_wizard_shows_and_no_extra_trial(
    qtbot, open_window, tmp_path
):
    """STOP in each phase of one trial, retrying after each: every stop the wizard reports
    with data kept is one stored trial with the status it showed; a stop on the way back
    to HOME leaves the trial completed and the plan complete (no retry, no extra trial)."""
    win = open_window()
    wiz = win.wizard
    path = tmp_path / "stops.sgsession"
    plan_by_clicks(qtbot, wiz, ["lemon/real"], 1, path)
    assert wiz.stop_button.window() is win and wiz.stop_button.isVisible()
    click(qtbot, wiz.begin_button)
    shown: list[str] = []  # the status the wizard showed for each stored trial
    ended: list[str] = []
    wiz.trialEnded.connect(ended.append)
    first = True
    for target, (speed, hold, grip) in _SLOW_IN.items():
        type_value(qtbot, wiz.speed, speed)
        type_value(qtbot, wiz.hold, hold)
        type_value(qtbot, wiz.grip_speed, grip)
        wiz.refresh()
        if first:
            click(qtbot, wiz.start_button)
            click(qtbot, wiz.confirm_yes)
            first = False
        else:
            click(qtbot, wiz.retry_button)
        seq = wiz.run.sequence
        phase, returning = target.split()[0], target.endswith("return")
        qtbot.waitUntil(
            lambda: seq.phase == phase and (seq.phase_index > 0) == (returning or phase != "HOME"),
            timeout=30000,
        )
        n = len(ended)
        qtbot.mousePress(wiz.stop_button, LEFT)  # STOP acts on press
        qtbot.mouseRelease(wiz.stop_button, LEFT)
        qtbot.waitUntil(lambda: len(ended) > n, timeout=10000)
        wiz.refresh()
        text = wiz.attention_text.text()
        assert wiz.attention_box.isVisible(), target
        assert "Nothing moves until you confirm" in text, target
        if returning:
            assert ended[-1] == "completed", "the trial had ended at RELEASE"
            assert "stored completed" in text and "arm stopped before HOME" in text
            assert not wiz.retry_button.isEnabled(), "nothing to retry"
            shown.append("completed")
            click(qtbot, wiz.safe_button)
            wiz.refresh()
            assert wiz.place_label.text() == "Plan complete"
            assert not wiz.attention_box.isVisible()
        else:
            assert ended[-1] == "aborted" and f"aborted in {phase_name(phase)}" in text, target
            if phase in ("HOME", "PRE_GRASP", "GRASP"):
                assert "Nothing was recorded" in text, target
            else:
                assert "Its data is kept" in text, target
                shown.append("aborted")
            click(qtbot, wiz.safe_button)
            wiz.refresh()
    wiz.trialEnded.disconnect(ended.append)
    assert trial_statuses(qtbot, win, path) == shown
    assert shown == ["aborted"] * 5 + ["completed"]
