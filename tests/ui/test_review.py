"""The review window, driven like a researcher would: click rows, type, drag, press keys."""

from __future__ import annotations

import threading

import numpy as np
import pytest
from PySide6 import QtCore, QtGui, QtWidgets

from spectrogui.core.session import Session

from ..core.test_review import T0, add_trial, make_session, spectrum_rows

Qt = QtCore.Qt


@pytest.fixture
def open_review(qtbot, tmp_path):
    """Factory: ``open_review(path)`` shows a ReviewWindow and waits for its trial list."""
    from spectrogui.ui.review import ReviewWindow

    windows = []

    def factory(path, *, wait=True, **kw):
        kw.setdefault("settings_path", tmp_path / "review.ini")
        kw.setdefault("author", "tester")
        win = ReviewWindow(path, **kw)
        qtbot.addWidget(win)
        win.show()
        windows.append(win)
        if wait:
            win.activateWindow()  # keyboard shortcuts reach the active window only
            qtbot.waitUntil(lambda: QtWidgets.QApplication.activeWindow() is win, timeout=3000)
            qtbot.waitUntil(lambda: win.trial_list.model.rowCount() > 0, timeout=10000)
            qtbot.waitUntil(lambda: win.trial_view.data is not None, timeout=10000)
        return win

    yield factory
    for win in windows:
        win.close()


@pytest.fixture
def session_path(tmp_path):
    path = tmp_path / "review.sgsession"
    make_session(path, calibration=True).close()
    return path


def table_cell_center(win, row: int, col: int = 1) -> QtCore.QPoint:
    view = win.trial_list.table
    return view.visualRect(view.model().index(row, col)).center()


def click_row(qtbot, win, row: int, modifier=Qt.KeyboardModifier.NoModifier) -> None:
    qtbot.mouseClick(
        win.trial_list.table.viewport(),
        Qt.MouseButton.LeftButton,
        modifier,
        table_cell_center(win, row),
    )


def cell_text(win, row: int, col: int) -> str:
    proxy = win.trial_list.proxy
    return proxy.data(proxy.index(row, col))


def plot_point(win, plot, t_s: float, y: float | None = None) -> QtCore.QPoint:
    """Where data point (t_s, y) of ``plot`` is in the timeline's viewport."""
    vb = plot.getViewBox()
    if y is None:
        lo, hi = vb.viewRange()[1]
        y = (lo + hi) / 2
    scene = vb.mapViewToScene(QtCore.QPointF(t_s, y))
    return win.trial_view.timeline.mapFromScene(scene)


def send_mouse(widget, kind, pos: QtCore.QPoint, buttons, modifiers) -> None:
    """A real mouse event as the window system delivers it (press, move with buttons held,
    release)."""
    button = (
        Qt.MouseButton.LeftButton
        if kind != QtCore.QEvent.Type.MouseMove
        else Qt.MouseButton.NoButton
    )
    local = QtCore.QPointF(pos)
    ev = QtGui.QMouseEvent(
        kind, local, QtCore.QPointF(widget.mapToGlobal(pos)), button, buttons, modifiers
    )
    QtWidgets.QApplication.sendEvent(widget, ev)


def drag(qtbot, widget, start: QtCore.QPoint, end: QtCore.QPoint, modifiers, steps=8):
    left = Qt.MouseButton.LeftButton
    none = Qt.MouseButton.NoButton
    send_mouse(widget, QtCore.QEvent.Type.MouseButtonPress, start, left, modifiers)
    for k in range(1, steps + 1):
        qtbot.wait(15)  # pyqtgraph drops mouse moves closer than its rate limit
        p = start + (end - start) * (k / steps)
        send_mouse(widget, QtCore.QEvent.Type.MouseMove, p, left, modifiers)
    qtbot.wait(15)
    send_mouse(widget, QtCore.QEvent.Type.MouseButtonRelease, end, none, modifiers)


# -- opening ---------------------------------------------------------------------------------
def test_opening_shows_the_trial_list_and_the_first_trial(qtbot, open_review, session_path):
    win = open_review(session_path)
    assert [cell_text(win, r, 1) for r in range(3)] == [
        "Kiwi (real)",
        "Kiwi (fake)",
        "Banana (real)",
    ]
    assert [cell_text(win, r, 2) for r in range(3)] == ["completed", "completed", "aborted"]
    assert cell_text(win, 0, 3) == "40" and cell_text(win, 0, 4) == "4"
    assert cell_text(win, 0, 6) == "2.4 s"
    tv = win.trial_view
    assert "Trial 1" in tv.header.text() and "Kiwi (real)" in tv.header.text()
    assert tv.timeline.image.image.shape == (40, 256)
    assert tv.kind_combo.currentText() == "Reflectance"  # the session has a calibration
    assert "Spectrum 1 of 40" in tv.spectrum.caption.text()
    qtbot.waitUntil(
        lambda: (
            tv.frame_views["scene"].frame_id is not None
            and tv.frame_views["endoscope"].frame_id is not None
        ),
        timeout=5000,
    )
    assert tv.frame_views["scene"].frame_shape == (120, 160, 3)
    bands = tv.timeline._phase_key
    assert [b[0] for b in bands] == ["CLOSE", "LIFT", "HOLD", "RELEASE"]
    assert "Opened review.sgsession: 3 trials" in win.last_message


def test_a_bad_file_gives_a_clear_message_and_no_traceback(qtbot, open_review, tmp_path, capsys):
    bad = tmp_path / "notes.sgsession"
    bad.write_text("this is not a session\n" * 10)
    win = open_review(bad, wait=False)
    qtbot.waitUntil(lambda: win.error_box is not None and win.error_box.isVisible(), timeout=5000)
    text = win.error_box.text()
    assert "notes.sgsession" in text and "not an SQLite file" in text
    assert "Traceback" not in text and "Could not open the session" in win.placeholder.text()
    close = win.error_box.button(QtWidgets.QMessageBox.StandardButton.Close)
    qtbot.mouseClick(close, Qt.MouseButton.LeftButton)
    qtbot.waitUntil(lambda: not win.isVisible(), timeout=3000)
    assert "Traceback" not in capsys.readouterr().err
    assert bad.read_text().startswith("this is not a session")  # untouched


# -- relabel -----------------------------------------------------------------------------------
def test_relabel_a_trial_then_revert_it(qtbot, open_review, session_path):
    win = open_review(session_path)
    click_row(qtbot, win, 1)  # Kiwi (fake)
    qtbot.waitUntil(lambda: win.trial_view.data.trial_id == 2, timeout=5000)
    qtbot.mouseClick(win.trial_list.relabel_button, Qt.MouseButton.LeftButton)
    dialog = win.relabel_dialog
    assert dialog is not None and dialog.isVisible()
    assert "trial 2" in dialog.heading.text() and "Kiwi (fake)" in dialog.heading.text()
    qtbot.keyClicks(dialog.search, "pear")
    assert [dialog.list.item(i).text() for i in range(dialog.list.count())] == [
        "Pear (real)",
        "Pear (fake)",
    ]
    qtbot.keyClick(dialog.search, Qt.Key.Key_Down)
    assert dialog.chosen_label == "pear/fake"
    qtbot.keyClick(dialog.search, Qt.Key.Key_Up)
    assert dialog.chosen_label == "pear/real"
    assert not dialog.ok_button.isEnabled()  # no reason yet
    qtbot.keyClick(dialog.search, Qt.Key.Key_Return)
    assert dialog.focusWidget() is dialog.reason  # Enter moved on to the reason
    qtbot.keyClicks(dialog.reason, "a pear was on the table")
    qtbot.keyClick(dialog.reason, Qt.Key.Key_Return)
    qtbot.waitUntil(lambda: cell_text(win, 1, 1) == "Pear (real)", timeout=5000)
    qtbot.waitUntil(
        lambda: any("Kiwi (fake) \u2192 Pear (real)" in r.change for r in win.history_panel.rows),
        timeout=5000,
    )
    row = next(r for r in win.history_panel.rows if "Pear (real)" in r.change)
    assert row.author == "tester" and row.reason == "a pear was on the table" and row.active
    assert "Pear (real)" in win.trial_view.header.text()
    with Session.open(session_path, read_only=True) as s:
        assert s.trial(2).label == "pear/real"

    # revert: pick the entry in the history list, press Revert
    item = win.history_panel.item_for(row.event_id)
    tree = win.history_panel.tree
    qtbot.mouseClick(
        tree.viewport(), Qt.MouseButton.LeftButton, pos=tree.visualItemRect(item).center()
    )
    assert win.history_panel.revert_button.isEnabled()
    qtbot.mouseClick(win.history_panel.revert_button, Qt.MouseButton.LeftButton)
    qtbot.waitUntil(lambda: cell_text(win, 1, 1) == "Kiwi (fake)", timeout=5000)
    qtbot.waitUntil(
        lambda: any(f"(reverts #{row.event_id})" in r.change for r in win.history_panel.rows),
        timeout=5000,
    )
    reverted = win.history_panel.item_for(row.event_id)
    assert reverted.font(2).strikeOut()  # shown struck through
    qtbot.mouseClick(
        tree.viewport(), Qt.MouseButton.LeftButton, pos=tree.visualItemRect(reverted).center()
    )
    assert not win.history_panel.revert_button.isEnabled()  # undone already
    assert not next(r for r in win.history_panel.rows if r.event_id == row.event_id).active
    with Session.open(session_path, read_only=True) as s:
        assert s.trial(2).label == "kiwi/fake"


def test_relabel_a_selection_of_trials(qtbot, open_review, session_path):
    win = open_review(session_path)
    click_row(qtbot, win, 0)
    click_row(qtbot, win, 2, Qt.KeyboardModifier.ControlModifier)
    assert win.trial_list.selected_trial_ids() == [1, 3]
    qtbot.keyClick(win.trial_list.table, Qt.Key.Key_L, Qt.KeyboardModifier.ControlModifier)
    dialog = win.relabel_dialog
    assert dialog is not None and "2 trials" in dialog.windowTitle()
    qtbot.keyClicks(dialog.search, "lime fa")
    assert dialog.chosen_label == "lime/fake"
    qtbot.keyClick(dialog.search, Qt.Key.Key_Return)
    qtbot.keyClicks(dialog.reason, "batch fix")
    qtbot.mouseClick(dialog.ok_button, Qt.MouseButton.LeftButton)
    qtbot.waitUntil(
        lambda: (
            [cell_text(win, r, 1) for r in range(3)]
            == ["Lime (fake)", "Kiwi (fake)", "Lime (fake)"]
        ),
        timeout=5000,
    )


def test_a_read_only_review_scrubs_but_never_writes(qtbot, open_review, session_path):
    before = session_path.read_bytes()
    win = open_review(session_path, read_only=True)
    assert win.mode_label.text().startswith("read-only")
    click_row(qtbot, win, 0)
    assert not win.trial_list.relabel_button.isEnabled()
    qtbot.keyClick(win.trial_list.table, Qt.Key.Key_L, Qt.KeyboardModifier.ControlModifier)
    assert win.relabel_dialog is None
    assert not win.notes_panel.edit.isEnabled() and not win.trial_view.select_button.isEnabled()
    timeline = win.trial_view.timeline
    plot = timeline.spectra_plot
    drag(
        qtbot,
        timeline.viewport(),
        plot_point(win, plot, 1.0),
        plot_point(win, plot, 1.5),
        Qt.KeyboardModifier.ShiftModifier,
    )
    assert not win.trial_view.exclude_bar.isVisible() and timeline.selection() is None
    index = win.trial_view.cursor_index
    qtbot.keyClick(timeline, Qt.Key.Key_Right)
    assert win.trial_view.cursor_index == index + 1
    win.close()
    assert session_path.read_bytes() == before


def test_a_trial_without_spectra_or_frames_says_so(qtbot, open_review, tmp_path):
    path = tmp_path / "empty.sgsession"
    s = Session.create(path)
    s.register_stream("spectrometer", "spectrum", wavelengths=np.linspace(400, 1000, 64))
    s.begin_trial(t_ns=T0, label="plum/real")
    s.commit()
    s.close()
    win = open_review(path)
    tv = win.trial_view
    assert cell_text(win, 0, 2) == "interrupted" and cell_text(win, 0, 6) == "\u2014"
    assert tv.timeline.message.toPlainText() == "No spectra in this trial"
    assert tv.spectrum.caption.text().startswith("No spectrum")
    assert tv.frame_views["scene"].message == "No frames"
    qtbot.keyClick(tv.timeline, Qt.Key.Key_Right)
    qtbot.keyClick(tv.timeline, Qt.Key.Key_End)
    assert tv.cursor_index is None


# -- filters --------------------------------------------------------------------------------------
def test_filter_by_class_and_status_hides_other_trials(qtbot, open_review, session_path):
    win = open_review(session_path)
    panel = win.trial_list
    combo = panel.class_combo
    assert [combo.itemText(i) for i in range(combo.count())] == [
        "All classes",
        "Kiwi (real)",
        "Kiwi (fake)",
        "Banana (real)",
    ]
    combo.setFocus()
    qtbot.keyClick(combo, Qt.Key.Key_Down)
    qtbot.keyClick(combo, Qt.Key.Key_Down)
    assert combo.currentText() == "Kiwi (fake)"
    assert panel.visible_trial_ids() == [2]
    assert panel.shown_label.text() == "1 of 3 trials"
    qtbot.keyClick(combo, Qt.Key.Key_Home)
    assert panel.visible_trial_ids() == [1, 2, 3]
    status = panel.status_combo
    status.setFocus()
    while status.currentText() != "aborted":
        qtbot.keyClick(status, Qt.Key.Key_Down)
    assert panel.visible_trial_ids() == [3]
    assert [cell_text(win, 0, 1)] == ["Banana (real)"]


# -- the timeline ------------------------------------------------------------------------------------
def test_arrow_keys_and_clicks_move_the_cursor_and_the_spectrum_under_it(
    qtbot, open_review, session_path
):
    win = open_review(session_path)
    tv = win.trial_view
    timeline = tv.timeline
    # a click at 1.0 s on the heatmap puts the cursor on the nearest spectrum
    qtbot.mouseClick(
        timeline.viewport(),
        Qt.MouseButton.LeftButton,
        pos=plot_point(win, timeline.spectra_plot, 1.0),
    )
    assert abs(tv.cursor_s - 1.0) <= 0.03
    index = tv.cursor_index
    assert index == 16 and timeline.cursor_s == pytest.approx(tv.data.t_s[16])
    before = tv.spectrum.shown.copy()
    assert f"Spectrum {index + 1} of 40" in tv.spectrum.caption.text()
    qtbot.keyClick(timeline, Qt.Key.Key_Right)
    assert tv.cursor_index == index + 1
    assert f"Spectrum {index + 2} of 40" in tv.spectrum.caption.text()
    after = tv.spectrum.shown
    assert after.shape == before.shape and not np.allclose(after, before, equal_nan=True)
    assert np.allclose(after, tv.data.values[index + 1], equal_nan=True)
    qtbot.keyClick(timeline, Qt.Key.Key_Left)
    qtbot.keyClick(timeline, Qt.Key.Key_Left)
    assert tv.cursor_index == index - 1
    qtbot.keyClick(timeline, Qt.Key.Key_End)
    assert tv.cursor_index == 39 and "Spectrum 40 of 40" in tv.spectrum.caption.text()
    qtbot.keyClick(timeline, Qt.Key.Key_Right)
    assert tv.cursor_index == 39
    # the endoscope pane follows the cursor to the frame nearest it
    qtbot.waitUntil(
        lambda: tv.frame_views["endoscope"].frame_id == int(tv.data.frames["endoscope"][0][-1]),
        timeout=5000,
    )
    qtbot.keyClick(timeline, Qt.Key.Key_Home)
    assert tv.cursor_index == 0
    qtbot.waitUntil(
        lambda: tv.frame_views["endoscope"].frame_id == int(tv.data.frames["endoscope"][0][0]),
        timeout=5000,
    )
    # dragging the cursor line scrubs too
    line = timeline.cursors[1]
    start = plot_point(win, timeline.opening_plot, line.value())
    drag(
        qtbot,
        timeline.viewport(),
        start,
        plot_point(win, timeline.opening_plot, 2.0),
        Qt.KeyboardModifier.NoModifier,
    )
    assert abs(tv.cursor_s - 2.0) <= 0.03


def test_exclude_a_range_by_dragging_on_the_timeline(qtbot, open_review, session_path):
    win = open_review(session_path)
    tv = win.trial_view
    timeline = tv.timeline
    plot = timeline.spectra_plot
    drag(
        qtbot,
        timeline.viewport(),
        plot_point(win, plot, 0.93),
        plot_point(win, plot, 1.47),
        Qt.KeyboardModifier.ShiftModifier,
    )
    qtbot.waitUntil(lambda: tv.exclude_bar.isVisible(), timeout=3000)
    a, b = timeline.selection()
    assert a == pytest.approx(0.93, abs=0.02) and b == pytest.approx(1.47, abs=0.02)
    inside = (tv.data.t_s >= a) & (tv.data.t_s <= b)
    assert f"({int(inside.sum())} spectra)" in tv.exclude_label.text()
    assert not tv.exclude_ok.isEnabled()
    assert win.focusWidget() is tv.exclude_reason
    qtbot.keyClicks(tv.exclude_reason, "probe slipped")
    qtbot.keyClick(tv.exclude_reason, Qt.Key.Key_Return)
    qtbot.waitUntil(lambda: len(win.exclusions_panel.rows) == 1, timeout=5000)
    row = win.exclusions_panel.rows[0]
    assert row.change.startswith("excluded ") and row.reason == "probe slipped"
    assert not tv.exclude_bar.isVisible()
    qtbot.waitUntil(lambda: len(timeline.excluded_regions) == 1, timeout=5000)
    ((ra, rb),) = timeline.excluded_regions
    assert ra == pytest.approx(a, abs=1e-6) and rb == pytest.approx(b, abs=1e-6)
    with Session.open(session_path, read_only=True) as s:
        table = s.spectra(1)
        t = (table.t_ns - s.trial(1).start_ns) / 1e9
        assert np.array_equal(table.excluded, (t >= a) & (t <= b))
        assert 8 <= table.excluded.sum() <= 12
        (ex,) = s.exclusions(1)
        assert ex.author == "tester"
    # the spectrum under the cursor says it is excluded
    tv.move_to_time(1.2)
    assert "EXCLUDED" in tv.spectrum.caption.text()
    # revert it from the list
    tree = win.exclusions_panel.tree
    qtbot.mouseClick(
        tree.viewport(),
        Qt.MouseButton.LeftButton,
        pos=tree.visualItemRect(tree.topLevelItem(0)).center(),
    )
    qtbot.mouseClick(win.exclusions_panel.revert_button, Qt.MouseButton.LeftButton)
    qtbot.waitUntil(lambda: len(win.exclusions_panel.rows) == 2, timeout=5000)
    qtbot.waitUntil(lambda: timeline.excluded_regions == [], timeout=5000)
    assert win.exclusions_panel.item_for(ex.id).font(2).strikeOut()
    with Session.open(session_path, read_only=True) as s:
        assert not s.spectra(1).excluded.any()


def test_exclude_range_mode_and_escape_cancels(qtbot, open_review, session_path):
    win = open_review(session_path)
    tv = win.trial_view
    qtbot.mouseClick(tv.select_button, Qt.MouseButton.LeftButton)
    assert tv.timeline.select_mode
    plot = tv.timeline.force_plot
    drag(
        qtbot,
        tv.timeline.viewport(),
        plot_point(win, plot, 2.0),
        plot_point(win, plot, 1.5),
        Qt.KeyboardModifier.NoModifier,
    )
    qtbot.waitUntil(lambda: tv.exclude_bar.isVisible(), timeout=3000)
    a, b = tv.timeline.selection()
    assert a < b and a == pytest.approx(1.5, abs=0.03)
    qtbot.keyClick(tv.exclude_reason, Qt.Key.Key_Escape)
    assert not tv.exclude_bar.isVisible() and tv.timeline.selection() is None
    assert not tv.select_button.isChecked()
    with Session.open(session_path, read_only=True) as s:
        assert s.exclusions(1) == []


def test_exclude_a_whole_trial(qtbot, open_review, session_path):
    win = open_review(session_path)
    click_row(qtbot, win, 2)
    qtbot.waitUntil(lambda: win.trial_view.data.trial_id == 3, timeout=5000)
    qtbot.mouseClick(win.trial_list.exclude_button, Qt.MouseButton.LeftButton)
    dialog = win.exclude_dialog
    assert dialog is not None and "trial 3" in dialog.labelText()
    edit = dialog.findChild(QtWidgets.QLineEdit)
    qtbot.keyClicks(edit, "aborted grasp, object fell")
    qtbot.keyClick(edit, Qt.Key.Key_Return)
    qtbot.waitUntil(lambda: cell_text(win, 2, 2) == "aborted \u00b7 excluded", timeout=5000)
    qtbot.waitUntil(lambda: "EXCLUDED" in win.trial_view.header.text(), timeout=5000)
    ((a, b),) = win.trial_view.timeline.excluded_regions
    assert a == 0.0 and b == pytest.approx(win.trial_view.data.end_s)
    assert win.trial_view.data.spectra.excluded.all()


def test_notes_at_the_cursor_and_for_the_trial(qtbot, open_review, session_path):
    win = open_review(session_path)
    win.trial_view.move_to_time(1.0)
    qtbot.keyClick(win, Qt.Key.Key_N, Qt.KeyboardModifier.ControlModifier)
    notes = win.notes_panel
    assert win.focusWidget() is notes.edit
    qtbot.keyClicks(notes.edit, "fingers slipped here")
    qtbot.keyClick(notes.edit, Qt.Key.Key_Return)
    qtbot.waitUntil(lambda: len(notes.rows) == 1, timeout=5000)
    qtbot.keyClicks(notes.edit, "nice grasp overall")
    qtbot.mouseClick(notes.trial_button, Qt.MouseButton.LeftButton)
    qtbot.waitUntil(lambda: len(notes.rows) == 2, timeout=5000)
    assert [(r.change, r.reason) for r in notes.rows] == [
        ("fingers slipped here", "at 1.00 s"),
        ("nice grasp overall", "trial"),
    ]


def test_class_overview_overlays_real_and_fake(qtbot, open_review, session_path):
    win = open_review(session_path)
    dock = win.docks["classes"]
    dock.raise_()
    panel = win.class_panel
    qtbot.waitUntil(
        lambda: panel.curve_of("kiwi/real") is not None and panel.curve_of("kiwi/fake") is not None,
        timeout=5000,
    )
    assert panel.variety_id == "kiwi"
    real, fake = panel.curve_of("kiwi/real"), panel.curve_of("kiwi/fake")
    wl = win.trial_view.data.wavelengths
    assert real[wl > 850].mean() > fake[wl > 850].mean() + 0.1  # reflectance differs in NIR
    assert np.nanmax(real) < 1.5  # reflectance, not counts
    assert "Kiwi (real): 40 spectra, 1 trial" in panel.status.text()
    assert panel.plot.getPlotItem().getAxis("left").labelText == "Reflectance"
    panel.variety_combo.setFocus()
    qtbot.keyClick(panel.variety_combo, Qt.Key.Key_Down)  # banana: only real recorded
    qtbot.waitUntil(lambda: panel.curve_of("banana/real") is not None, timeout=5000)
    assert (
        panel.curve_of("banana/fake") is None and "Banana (fake): no spectra" in panel.status.text()
    )


# -- following a recording ------------------------------------------------------------------------
def test_review_follows_a_session_that_is_still_recording(qtbot, open_review, tmp_path):
    path = tmp_path / "live.sgsession"
    writer = make_session(path, [("kiwi/real", None)], n_spectra=5)
    writer.close()
    stop = threading.Event()
    written = {"spectra": 5, "trials": 1}
    errors = []

    def record():
        """Another writer: its own connection, appending and committing like the recorder."""
        try:
            s = Session.open(path)
            wl = s.wavelengths()
            seq = 5
            while not stop.is_set() and seq < 60:
                s.insert_spectra(
                    spectrum_rows(1, "kiwi/real", T0 + 200_000_000, 5, wl, first_seq=seq)
                )
                seq += 5
                written["spectra"] = seq
                s.commit()
                if seq == 30:
                    s.end_trial(1, t_ns=T0 + 200_000_000 + 31 * 50_000_000)
                    add_trial(s, 1, "lime/fake", None, n_spectra=3, wl=wl)
                    s.commit()
                    written["trials"] = 2
                    break
                stop.wait(0.05)
            s.close()
        except Exception as err:  # reported by the test
            errors.append(err)

    win = open_review(path, poll_interval_ms=100)
    assert win.trial_view.data.n_spectra >= 5
    assert win.trial_list.model.trial_at(0).status in ("interrupted", "completed")
    thread = threading.Thread(target=record, name="test-writer")
    thread.start()
    try:
        qtbot.waitUntil(lambda: win.trial_list.model.rowCount() == 2, timeout=10000)
        qtbot.waitUntil(lambda: cell_text(win, 0, 3) == "30", timeout=10000)
        assert cell_text(win, 0, 2) == "completed" and cell_text(win, 1, 1) == "Lime (fake)"
        # the open trial's plots grew with it
        qtbot.waitUntil(lambda: win.trial_view.data.n_spectra == 30, timeout=10000)
        assert win.trial_view.timeline.image.image.shape[0] == 30
        assert "30 spectra" in win.trial_view.header.text()
    finally:
        stop.set()
        thread.join(5)
    assert not errors


# -- a large session and the main window's menu ---------------------------------------------------
def test_a_160_trial_session_shows_its_whole_list(qtbot, open_review, tmp_path):
    path = tmp_path / "big.sgsession"
    s = Session.create(path)
    wl = np.linspace(400, 1000, 64)
    s.register_stream("spectrometer", "spectrum", wavelengths=wl)
    rng = np.random.default_rng(0)
    labels = ["kiwi/real", "kiwi/fake", "lemon/real", "lemon/fake"]
    for k in range(160):
        t0 = T0 + k * 2_000_000_000
        tid = s.begin_trial(t_ns=t0, label=labels[k % 4])
        n = 62 if k < 80 else 63
        s.insert_spectra(
            [
                (
                    "spectrometer",
                    tid,
                    i,
                    t0 + i * 10_000_000,
                    i,
                    None,
                    10.0,
                    1,
                    "CLOSE",
                    rng.uniform(0, 1000, 64),
                )
                for i in range(n)
            ]
        )
        s.end_trial(tid, t_ns=t0 + n * 10_000_000)
    s.commit()
    assert sum(s.counts().values()) == 10_000
    s.close()
    win = open_review(path)
    assert win.trial_list.model.rowCount() == 160
    assert win.trial_list.shown_label.text() == "160 trials"
    click_row(qtbot, win, 5)
    qtbot.waitUntil(lambda: win.trial_view.data.trial_id == 6, timeout=5000)


def test_layout_is_kept_between_windows(qtbot, open_review, session_path, tmp_path):
    win = open_review(session_path)
    win.docks["notes"].toggleViewAction().trigger()
    assert not win.docks["notes"].isVisible()
    win.close()
    again = open_review(session_path)
    assert not again.docks["notes"].isVisible() and again.docks["trials"].isVisible()


def test_file_open_session_in_the_main_window(qtbot, open_window, session_path, monkeypatch):
    win = open_window()
    monkeypatch.setattr(
        QtWidgets.QFileDialog,
        "getOpenFileName",
        lambda *a, **k: (str(session_path), "SpectroGUI sessions"),
    )
    action = next(
        a
        for a in win.menuBar().actions()[0].menu().actions()
        if a.text().startswith("&Open session")
    )
    assert action.shortcut() == QtGui.QKeySequence("Ctrl+O")
    action.trigger()
    review = next(
        w
        for w in QtWidgets.QApplication.topLevelWidgets()
        if type(w).__name__ == "ReviewWindow" and w.isVisible()
    )
    qtbot.waitUntil(lambda: review.trial_list.model.rowCount() == 3, timeout=10000)
    assert review.path == session_path
    review.close()
    qtbot.waitUntil(lambda: not review.isVisible())
