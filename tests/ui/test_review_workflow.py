"""The review window's small helps: the relabel dialog starts on the label now, Ctrl+Z undoes
a relabel or an exclusion, each phase's name sits inside its own band."""

from __future__ import annotations

import numpy as np
from PySide6 import QtCore, QtWidgets

from spectrogui.core.session import Session

from ..core.test_review import DT_NS, T0, make_session, spectrum_rows
from . import test_review
from .test_review import cell_text, click_row

Qt = QtCore.Qt
open_review = test_review.open_review  # the review window's fixtures
session_path = test_review.session_path


def test_the_relabel_dialog_starts_on_the_trials_current_label(qtbot, open_review, session_path):
    win = open_review(session_path)
    click_row(qtbot, win, 2)  # Banana (real)
    qtbot.waitUntil(lambda: win.trial_view.data.trial_id == 3, timeout=5000)
    qtbot.mouseClick(win.trial_list.relabel_button, Qt.MouseButton.LeftButton)
    dialog = win.relabel_dialog
    assert dialog.chosen_label == "banana/real"
    assert dialog.list.currentItem().text() == "Banana (real)"
    qtbot.keyClicks(dialog.search, "kiwi f")  # typing still moves to the best match
    assert dialog.chosen_label == "kiwi/fake"
    dialog.reject()


def test_ctrl_z_undoes_a_relabel_then_an_exclusion_newest_first(qtbot, open_review, session_path):
    win = open_review(session_path)
    assert not win.undo_action.isEnabled()
    click_row(qtbot, win, 1)  # Kiwi (fake)
    qtbot.waitUntil(lambda: win.trial_view.data.trial_id == 2, timeout=5000)
    qtbot.mouseClick(win.trial_list.relabel_button, Qt.MouseButton.LeftButton)
    dialog = win.relabel_dialog
    qtbot.keyClicks(dialog.search, "pear r")
    qtbot.keyClick(dialog.search, Qt.Key.Key_Return)
    qtbot.keyClicks(dialog.reason, "wrong fruit")
    qtbot.keyClick(dialog.reason, Qt.Key.Key_Return)
    qtbot.waitUntil(lambda: cell_text(win, 1, 1) == "Pear (real)", timeout=5000)
    qtbot.waitUntil(lambda: win.undo_action.isEnabled(), timeout=5000)
    assert "Relabelled trial 2 as Pear (real)" in win.undo_action.text()

    win.controller.exclude_trial(2, "probe slipped")  # as Edit > Exclude the whole trial
    qtbot.waitUntil(lambda: "Excluded trial 2" in win.undo_action.text(), timeout=5000)

    win.activateWindow()  # back from the dialog: the keys go to the review window
    qtbot.waitUntil(lambda: QtWidgets.QApplication.activeWindow() is win, timeout=3000)
    win.trial_view.timeline.setFocus()
    qtbot.keyClick(win, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier)
    qtbot.waitUntil(lambda: "Undone: excluded trial 2" in win.last_message, timeout=5000)
    assert "Relabelled trial 2" in win.undo_action.text()
    assert cell_text(win, 1, 1) == "Pear (real)"  # the relabel is still in force

    qtbot.keyClick(win, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier)
    qtbot.waitUntil(lambda: cell_text(win, 1, 1) == "Kiwi (fake)", timeout=5000)
    assert "Undone: relabelled trial 2" in win.last_message
    assert not win.undo_action.isEnabled()
    with Session.open(session_path, read_only=True) as s:
        assert s.trial(2).label == "kiwi/fake"
        assert not [e for e in s.exclusions() if e.active and e.reverts is None and e.excluded]
        relabel, undo = s.label_history(2)[-2:]  # the history keeps both
        assert relabel.new == "pear/real" and undo.reverts == relabel.id


def short_lower_session(path):
    """One trial: a long HOLD, then a LOWER of 60 ms, then RELEASE."""
    s = make_session(path, trials=())
    wl = np.linspace(350.0, 1000.0, 256)
    tid = s.begin_trial(t_ns=T0, label="lemon/real", author="tech")
    close = T0 + 100_000_000
    for name, t in (
        ("CLOSE", close),
        ("LIFT", close + 500_000_000),
        ("HOLD", close + 700_000_000),
        ("LOWER", close + 2_700_000_000),
        ("RELEASE", close + 2_760_000_000),
    ):
        s.add_phase(tid, name, t)
    n = int(3_000_000_000 // DT_NS)
    s.insert_spectra(spectrum_rows(tid, "lemon/real", close, n, wl))
    s.end_trial(tid, t_ns=close + n * DT_NS, status="completed")
    s.commit()
    s.close()
    return path


def test_each_phase_name_sits_inside_its_own_band_or_is_hidden(qtbot, open_review, tmp_path):
    win = open_review(short_lower_session(tmp_path / "lower.sgsession"))
    timeline = win.trial_view.timeline
    vb = timeline.spectra_plot.getViewBox()

    def scene_x(t_s: float) -> float:
        return vb.mapViewToScene(QtCore.QPointF(t_s, 0)).x()

    def check() -> dict:
        drawn = {}
        for name, a, b, rect in timeline.band_labels:
            if rect is not None:
                assert scene_x(a) <= rect.left() and rect.right() <= scene_x(b), name
                drawn[name] = rect
        return drawn

    qtbot.waitUntil(lambda: len(timeline.band_labels) == 5, timeout=5000)
    drawn = check()
    assert "HOLD" in drawn and "CLOSE" in drawn  # wide bands are named
    assert "LOWER" not in drawn  # 60 ms is too narrow for its name here
    hold_end = next(b for name, _a, b, _r in timeline.band_labels if name == "HOLD")
    # Zoomed in on HOLD's end, LOWER gets room for its name, right of HOLD.
    timeline.spectra_plot.setXRange(hold_end - 0.05, hold_end + 0.1, padding=0)
    qtbot.waitUntil(lambda: "LOWER" in check(), timeout=3000)
    assert check()["LOWER"].left() >= scene_x(hold_end)


def adaptive_session(path):
    """Four trials of two classes, three of them adaptive with their decisions stored."""
    s = make_session(
        path,
        trials=(
            ("kiwi/real", "completed"),
            ("kiwi/real", "completed"),
            ("kiwi/fake", "completed"),
            ("kiwi/fake", "completed"),
        ),
    )

    def decided(cls, t_s, opening, force, before=True):
        return {
            "adaptive": True,
            "decided_class": cls,
            "decision_belief": 0.97,
            "decision_time_s": t_s,
            "decision_opening_mm": opening,
            "decided_before_contact": before,
            "grip_force_n": force,
        }

    s.set_meta(
        "trial_attributes",
        {
            "1": decided("kiwi/real", 0.4, 60.0, 25.0),
            "2": decided("kiwi/real", 0.6, 50.0, 25.0),
            "3": decided("kiwi/fake", 0.3, 70.0, 90.0),
            # trial 4 was not adaptive
        },
    )
    s.commit()
    s.close()
    return path


def test_the_review_of_an_adaptive_session_shows_decisions_per_class(qtbot, open_review, tmp_path):
    win = open_review(adaptive_session(tmp_path / "adaptive.sgsession"))
    panel = win.decisions_panel
    win.docks["decisions"].raise_()
    qtbot.waitUntil(lambda: panel.table.rowCount() == 2, timeout=5000)
    assert [panel.cell(r, "Class") for r in range(2)] == ["Kiwi (fake)", "Kiwi (real)"]
    real = 1
    assert panel.cell(real, "Trials") == "2"
    assert panel.cell(real, "Decided before contact") == "2 of 2"
    assert panel.cell(real, "Right") == "2 of 2"
    assert panel.cell(real, "Decision time (s)") == "0.50"  # median of 0.4 and 0.6
    assert panel.cell(real, "Opening at decision (mm)") == "55.0"
    assert panel.cell(real, "Grip force (N)") == "25"
    assert panel.cell(0, "Grip force (N)") == "90"
    assert "3 adaptive trials" in panel.note.text()


def test_a_session_without_adaptive_trials_says_so(qtbot, open_review, session_path):
    win = open_review(session_path)
    panel = win.decisions_panel
    qtbot.waitUntil(lambda: "No adaptive trials" in panel.note.text(), timeout=5000)
    assert panel.table.rowCount() == 0
