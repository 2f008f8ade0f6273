"""The training tab driven like a researcher: add a CSV of spectra, see the class counts,
pick a small setting, train, read the results, save and load the model, refuse a bad file,
and cancel a long training."""

from __future__ import annotations

import time

import numpy as np
import pytest
from PySide6 import QtCore, QtWidgets

from spectrogui.core.model.synthetic import make_sim_dataset
from spectrogui.core.settings import SettingsStore
from spectrogui.core.taxonomy.classes import default_taxonomy
from spectrogui.ui.training import TrainingTab

CLASSES = ["kiwi/real", "kiwi/fake", "banana/real", "lemon/fake"]
LEFT = QtCore.Qt.MouseButton.LeftButton


def write_csv(
    path, n_spectra: int, seed: int = 1, *, classes=CLASSES, trials=3, wl=None, groups=False
) -> dict[str, int]:
    """A spectra CSV (wavelength headers, label column, with ``groups`` a trial column) of
    simulated grasps; returns the spectra per class."""
    wl = np.linspace(420.0, 1100.0, 120) if wl is None else wl
    data = make_sim_dataset(
        n_spectra, classes=classes, trials_per_class=trials, seed=seed, wavelengths=wl
    )
    with open(path, "w", encoding="utf-8") as fh:
        head = ["label"] + (["trial"] if groups else [])
        fh.write(",".join(head + [f"{w:.2f}" for w in wl]) + "\n")
        for label, group, row in zip(data.y, data.groups, data.X):
            cells = [label] + ([f"t{group}"] if groups else [])
            fh.write(",".join(cells + [f"{v:.5f}" for v in row]) + "\n")
    return data.class_counts()


@pytest.fixture
def tab(qtbot, tmp_path):
    widget = TrainingTab(SettingsStore(None), default_taxonomy())
    qtbot.addWidget(widget)
    widget.resize(1200, 800)
    widget.show()
    yield widget
    widget.shutdown()
    widget.close()


def type_into(qtbot, spin, value: int) -> None:
    spin.setFocus()
    spin.selectAll()
    qtbot.keyClicks(spin.lineEdit(), str(value))
    qtbot.keyClick(spin.lineEdit(), QtCore.Qt.Key.Key_Return)


def add_file(qtbot, monkeypatch, tab, path) -> None:
    monkeypatch.setattr(
        QtWidgets.QFileDialog, "getOpenFileNames", staticmethod(lambda *a, **k: ([str(path)], ""))
    )
    qtbot.mouseClick(tab.data.add_button, LEFT)


def shown_counts(tab) -> dict[str, int]:
    t = tab.data.class_table
    return {t.item(r, 0).text(): int(t.item(r, 1).text()) for r in range(t.rowCount())}


def choose_preset(qtbot, tab, label: str) -> None:
    """Pick a preset in its combo box with the keyboard, as a person would."""
    combo = tab.preset
    combo.setFocus()
    qtbot.keyClick(combo, QtCore.Qt.Key.Key_Home)
    for _ in range(combo.count()):
        if combo.currentText() == label:
            break
        qtbot.keyClick(combo, QtCore.Qt.Key.Key_Down)
    assert combo.currentText() == label


def choose_models(qtbot, tab, wanted) -> None:
    for name, box in tab.model_checks.items():
        if box.isChecked() != (name in wanted):
            qtbot.mouseClick(box, LEFT)
        assert box.isChecked() == (name in wanted)


def test_train_save_load_and_bad_file(qtbot, monkeypatch, tmp_path, tab):
    csv = tmp_path / "spectra.csv"
    expected = write_csv(csv, 480)
    add_file(qtbot, monkeypatch, tab, csv)
    tax = default_taxonomy()
    qtbot.waitUntil(lambda: len(shown_counts(tab)) == 4, timeout=20000)
    assert shown_counts(tab) == {tax.display_name(c): n for c, n in expected.items()}
    assert "480 spectra in 4 classes" in tab.data.summary.text()
    assert tab.data.files_table.item(0, 0).text() == "spectra.csv"

    choose_models(qtbot, tab, {"logistic", "linear_svm"})
    type_into(qtbot, tab.components_max, 4)
    type_into(qtbot, tab.components_min, 2)
    type_into(qtbot, tab.components_step, 1)
    type_into(qtbot, tab.folds, 3)
    assert tab.settings["components_max"].value == 4 and tab.settings["folds"].value == 3
    qtbot.waitUntil(lambda: tab.preset.currentText() == "Custom", timeout=5000)

    progress = []
    tab.controller.progress.connect(lambda f, m: progress.append(f))
    with qtbot.waitSignal(tab.trainingFinished, timeout=90000) as done:
        qtbot.mouseClick(tab.train_button, LEFT)
        assert not tab.train_button.isEnabled() and tab.cancel_button.isEnabled()
    result = done.args[0]
    assert progress and max(progress) > 0.5
    assert tab.progress.value() == 1000 and tab.train_button.isEnabled()
    assert "Trained: best" in tab.status.text()
    # Table I: one row per model with accuracies in percent
    table = tab.results_table
    assert table.rowCount() == 2
    models = {table.cell_text(r, "Model") for r in range(2)}
    assert models == {"Logistic regression", "Linear SVM"}
    for r in range(2):
        assert 2 <= int(table.cell_text(r, "NMF")) <= 4
        assert 50.0 <= float(table.cell_text(r, "Test acc")) <= 100.0
        assert table.cell_text(r, "Size").endswith("B")
        assert table.cell_text(r, "Inference").endswith("µs")
    # accuracy vs components: one curve per model over 2..4 components
    assert set(tab.curves.curves) == {"logistic", "linear_svm"}
    for item in tab.curves.curves.values():
        xs, ys = item.getData()
        assert list(xs) == [2, 3, 4] and np.all((ys >= 0) & (ys <= 100))
    # confusion heatmap over the four classes, rows normalised
    conf = tab.confusion
    assert conf.image.image.shape == (4, 4)
    assert np.allclose(conf.normalised.sum(axis=1), 1.0)
    assert np.trace(conf.normalised) > 2.0  # mostly right
    assert "Confusion matrix" in conf.title
    # every non-empty cell is labelled with its count, and a colour bar gives the scale
    counts = np.asarray(result.confusion)
    assert counts.sum() == result.n_test
    for (r, c), n in np.ndenumerate(counts):
        assert conf.cell_text(r, c) == (str(n) if n else "")
    assert conf.colour_bar.isVisible() and tuple(conf.colour_bar.levels()) == (0.0, 1.0)
    assert conf.colour_bar.axis.labelText == "share of the true class"
    # calibration: ECE in the reliability plot's title, one point per confidence bin used
    assert f"ECE {100 * result.ece:.1f} %" in tab.reliability.title
    xs, _ys = tab.reliability.points.getData()
    assert len(xs) == len(result.reliability) >= 1
    assert tab.model_box.model is result.model
    assert "(best)" in tab.model_box.choice.currentText()

    # save
    saved = tmp_path / "models" / "best"
    monkeypatch.setattr(
        QtWidgets.QFileDialog, "getSaveFileName", staticmethod(lambda *a, **k: (str(saved), ""))
    )
    qtbot.mouseClick(tab.model_box.save_button, LEFT)
    path = saved.with_suffix(".sgmodel")
    assert path.is_file() and path.stat().st_size > 100
    assert "saved" in tab.messages.label.text() and not tab.messages.is_error

    # load it back
    monkeypatch.setattr(
        QtWidgets.QFileDialog, "getOpenFileName", staticmethod(lambda *a, **k: (str(path), ""))
    )
    qtbot.mouseClick(tab.model_box.load_button, LEFT)
    loaded = tab.model_box.model
    assert loaded is not result.model and loaded.model_id == result.model.model_id
    assert "best.sgmodel" in tab.model_box.choice.currentText()
    assert loaded.model_id[:12] in tab.model_box.info.text()

    # a tampered file: refused with a message, the loaded model stays
    bad = tmp_path / "tampered.sgmodel"
    raw = bytearray(path.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    bad.write_bytes(bytes(raw))
    garbage = tmp_path / "garbage.sgmodel"
    garbage.write_bytes(b"this is not a model\n" * 10)
    for wrong in (bad, garbage):
        monkeypatch.setattr(
            QtWidgets.QFileDialog,
            "getOpenFileName",
            staticmethod(lambda *a, _p=wrong, **k: (str(_p), "")),
        )
        qtbot.mouseClick(tab.model_box.load_button, LEFT)
        assert tab.messages.isVisible() and tab.messages.is_error
        text = tab.messages.label.text()
        assert "Could not load the model" in text and wrong.name in text
        assert "Traceback" not in text
        assert tab.model_box.model is loaded
        qtbot.mouseClick(tab.messages.close_button, LEFT)
        assert not tab.messages.isVisible()


def test_cancel_a_long_training(qtbot, monkeypatch, tmp_path, tab):
    csv = tmp_path / "spectra.csv"
    write_csv(csv, 640, seed=2)
    add_file(qtbot, monkeypatch, tab, csv)
    qtbot.waitUntil(lambda: len(shown_counts(tab)) == 4, timeout=20000)
    choose_preset(qtbot, tab, "Full")
    assert tab.settings["components_max"].value == 20 and tab.settings["folds"].value == 5
    started = []
    tab.controller.progress.connect(lambda f, m: started.append(f))
    ticks = []
    timer = QtCore.QTimer(tab)
    timer.setInterval(20)
    timer.timeout.connect(lambda: ticks.append(time.monotonic()))
    timer.start()
    qtbot.mouseClick(tab.train_button, LEFT)
    qtbot.waitUntil(lambda: len(started) >= 2, timeout=30000)
    qtbot.wait(1000)
    assert tab.controller.training
    # the GUI stayed live while training: its timer kept ticking (generous bound: VM stalls)
    timer.stop()
    assert len(ticks) > 10 and max(np.diff(ticks)) < 1.0
    with qtbot.waitSignal(tab.trainingCancelled, timeout=30000):
        qtbot.mouseClick(tab.cancel_button, LEFT)
    assert tab.status.text() == "Training cancelled."
    assert tab.train_button.isEnabled() and not tab.cancel_button.isEnabled()
    assert tab.results_table.rowCount() == 0
    qtbot.waitUntil(lambda: not tab.controller.training, timeout=5000)


def test_unusable_file_and_missing_data_are_explained(qtbot, monkeypatch, tmp_path, tab):
    # before anything is pressed, under the Train button: no data, and a way to add some
    assert "add session or CSV files" in tab.check_text.text()
    assert tab.check_text.isVisible() and not tab.train_button.isEnabled()
    assert tab.fix_button.isVisible() and tab.fix_button.text() == "Add data…"
    bad = tmp_path / "notes.csv"
    bad.write_text("a,b,c\n1,2,3\n", encoding="utf-8")
    add_file(qtbot, monkeypatch, tab, bad)
    qtbot.waitUntil(lambda: "Unusable" in tab.data.summary.text(), timeout=10000)
    assert "notes.csv" in tab.data.summary.text()
    assert tab.data.files_table.item(0, 1).text() == "unusable"
    tab.data.files_table.selectRow(0)
    qtbot.mouseClick(tab.data.remove_button, LEFT)
    assert tab.data.files_table.rowCount() == 0


def test_csv_label_and_group_columns_are_chosen_on_screen(qtbot, monkeypatch, tmp_path, tab):
    """A CSV whose columns have other names: the researcher types them, the file is read
    again, the groups appear, and the grouped split trains on them."""
    wl = np.linspace(420.0, 1100.0, 120)
    data = make_sim_dataset(240, classes=CLASSES, trials_per_class=3, seed=4, wavelengths=wl)
    csv = tmp_path / "lab.csv"
    with open(csv, "w", encoding="utf-8") as fh:
        fh.write(",".join(["fruit", "grasp", "variety"] + [f"{w:.2f}" for w in wl]) + "\n")
        for label, group, row in zip(data.y, data.groups, data.X):
            fh.write(
                ",".join([label, f"g{group}", label.split("/")[0]] + [f"{v:.5f}" for v in row])
                + "\n"
            )
    n_grasps = len(set(data.groups.tolist()))
    assert n_grasps == 12
    add_file(qtbot, monkeypatch, tab, csv)
    qtbot.waitUntil(lambda: "Unusable" in tab.data.summary.text(), timeout=10000)
    assert "label" in tab.data.summary.text()  # no column named label or class

    def enter(field, text):
        field.setFocus()
        field.selectAll()
        qtbot.keyClicks(field, text)
        qtbot.keyClick(field, QtCore.Qt.Key.Key_Return)

    enter(tab.label_column, "fruit")
    qtbot.waitUntil(lambda: len(shown_counts(tab)) == 4, timeout=10000)
    files = tab.data.files_table
    assert files.item(0, 1).text() == "240" and files.item(0, 3).text() == "240"  # row = group
    enter(tab.group_column, "variety")  # one group per fruit: too few for a grouped split
    qtbot.waitUntil(
        lambda: files.item(0, 3) is not None and files.item(0, 3).text() == "3", timeout=10000
    )
    choose_models(qtbot, tab, {"logistic"})
    type_into(qtbot, tab.components_max, 3)
    type_into(qtbot, tab.components_min, 2)
    type_into(qtbot, tab.folds, 2)
    # said before Train is pressed, and Train waits for a fix
    qtbot.waitUntil(lambda: "only one trial" in tab.check_text.text(), timeout=5000)
    assert not tab.train_button.isEnabled()
    enter(tab.group_column, "grasp")
    qtbot.waitUntil(
        lambda: files.item(0, 3) is not None and files.item(0, 3).text() == str(n_grasps),
        timeout=10000,
    )
    qtbot.waitUntil(tab.train_button.isEnabled, timeout=5000)
    assert "only one trial" not in tab.check_text.text()
    with qtbot.waitSignal(tab.trainingFinished, timeout=90000) as done:
        qtbot.mouseClick(tab.train_button, LEFT)
    result = done.args[0]
    assert result.split == "trial" and "Trained: best" in tab.status.text()
    store = tab.settings
    assert (store["label_column"].value, store["group_column"].value) == ("fruit", "grasp")


def test_problems_are_said_under_train_before_pressing_it_with_a_fix_button(
    qtbot, monkeypatch, tmp_path, tab
):
    """One trial per class with the grouped split, one class only, and files on other
    wavelength grids: each is said under Train in the tab's words before pressing it, and
    the offered fix resolves it."""
    tax = default_taxonomy()
    single = tmp_path / "one_trial_each.csv"
    write_csv(single, 160, seed=5, trials=1, groups=True)
    tab.group_column.setFocus()
    qtbot.keyClicks(tab.group_column, "trial")
    qtbot.keyClick(tab.group_column, QtCore.Qt.Key.Key_Return)
    add_file(qtbot, monkeypatch, tab, single)
    assert "Reading the data files" in tab.check_text.text()
    assert not tab.train_button.isEnabled()
    qtbot.waitUntil(lambda: "only one trial" in tab.check_text.text(), timeout=20000)
    text = tab.check_text.text()
    assert tax.display_name("kiwi/real") in text and "kiwi/real" not in text  # GUI words
    assert "--split" not in text
    assert not tab.train_button.isEnabled()
    assert tab.fix_button.isVisible() and tab.fix_button.text() == "Use single-spectrum split"
    qtbot.mouseClick(tab.fix_button, LEFT)
    qtbot.waitUntil(lambda: tab.split.currentText() == "Single spectra (paper)", timeout=5000)
    assert tab.settings["split"].value == "spectrum"
    assert tab.check_text.text() == "" and not tab.fix_button.isVisible()
    assert tab.train_button.isEnabled()

    # a file on another, overlapping grid: a note, Train stays possible
    other = tmp_path / "other_grid.csv"
    write_csv(other, 160, seed=6, wl=np.linspace(450.0, 1050.0, 90), groups=True)
    add_file(qtbot, monkeypatch, tab, other)
    qtbot.waitUntil(lambda: "interpolated" in tab.check_text.text(), timeout=20000)
    grid = dict(tab.data.datasets())[str(other)].wavelengths
    assert f"other_grid.csv was measured on another wavelength grid ({grid.size} points" in (
        tab.check_text.text()
    )
    assert tab.train_button.isEnabled() and not tab.fix_button.isVisible()

    # a file whose grid does not overlap: blocking, with a button that removes it
    infrared = tmp_path / "infrared.csv"
    write_csv(infrared, 160, seed=7, wl=np.linspace(1200.0, 1700.0, 60), groups=True)
    add_file(qtbot, monkeypatch, tab, infrared)
    qtbot.waitUntil(lambda: "does not overlap" in tab.check_text.text(), timeout=20000)
    assert not tab.train_button.isEnabled()
    assert tab.fix_button.text() == "Remove infrared.csv"
    qtbot.mouseClick(tab.fix_button, LEFT)
    names = [tab.data.files_table.item(r, 0).text() for r in range(tab.data.files_table.rowCount())]
    assert names == ["one_trial_each.csv", "other_grid.csv"]
    assert "does not overlap" not in tab.check_text.text() and tab.train_button.isEnabled()


def test_one_class_only_is_said_before_train_and_add_data_fixes_it(
    qtbot, monkeypatch, tmp_path, tab
):
    tax = default_taxonomy()
    kiwi = tmp_path / "kiwi.csv"
    write_csv(kiwi, 60, seed=8, classes=["kiwi/real"])
    add_file(qtbot, monkeypatch, tab, kiwi)
    qtbot.waitUntil(lambda: "one class" in tab.check_text.text(), timeout=20000)
    assert tax.display_name("kiwi/real") in tab.check_text.text()
    assert not tab.train_button.isEnabled() and tab.fix_button.text() == "Add data…"
    more = tmp_path / "more.csv"
    write_csv(more, 120, seed=9, classes=["banana/real", "lemon/fake"])
    monkeypatch.setattr(
        QtWidgets.QFileDialog, "getOpenFileNames", staticmethod(lambda *a, **k: ([str(more)], ""))
    )
    qtbot.mouseClick(tab.fix_button, LEFT)
    qtbot.waitUntil(lambda: len(shown_counts(tab)) == 3, timeout=20000)
    qtbot.waitUntil(tab.train_button.isEnabled, timeout=5000)
    assert "one class" not in tab.check_text.text()


def test_quick_is_the_default_preset_full_sets_the_wide_grid_and_the_choice_persists(
    qtbot, tmp_path
):
    path = tmp_path / "settings.json"

    def open_tab():
        store = SettingsStore(path)
        store.load()
        widget = TrainingTab(store, default_taxonomy())
        qtbot.addWidget(widget)
        widget.show()
        return widget

    tab = open_tab()
    assert tab.preset.currentText() == "Quick" and "Under a minute" in tab.preset_hint.text()
    ticked = {name for name, box in tab.model_checks.items() if box.isChecked()}
    assert ticked == {"logistic", "rbf_svm"}
    assert tab.config().components == (4, 8, 12) and tab.folds.value() == 3
    assert not tab.all_preprocessings.isChecked()
    choose_preset(qtbot, tab, "Full")
    qtbot.waitUntil(lambda: tab.components_max.value() == 20, timeout=5000)
    assert (tab.components_min.value(), tab.components_step.value(), tab.folds.value()) == (
        2,
        1,
        5,
    )
    assert tab.all_preprocessings.isChecked()
    assert all(tab.model_checks[m].isChecked() for m in ("logistic", "linear_svm", "mlp"))
    assert "about ten minutes" in tab.preset_hint.text()
    tab.shutdown()
    tab.close()

    tab = open_tab()  # the app started again: Full is still chosen
    assert tab.preset.currentText() == "Full" and tab.components_max.value() == 20
    type_into(qtbot, tab.folds, 4)  # an own setting: the preset says Custom
    qtbot.waitUntil(lambda: tab.preset.currentText() == "Custom", timeout=5000)
    choose_preset(qtbot, tab, "Quick")
    qtbot.waitUntil(lambda: tab.folds.value() == 3, timeout=5000)
    assert tab.components_max.value() == 12
    tab.shutdown()
    tab.close()


def test_training_shows_eta_and_fills_curves_and_table_as_each_fit_finishes(
    qtbot, monkeypatch, tmp_path, tab
):
    csv = tmp_path / "spectra.csv"
    write_csv(csv, 480, seed=3)
    add_file(qtbot, monkeypatch, tab, csv)
    qtbot.waitUntil(tab.train_button.isEnabled, timeout=20000)
    choose_models(qtbot, tab, {"logistic", "linear_svm", "rbf_svm"})
    type_into(qtbot, tab.components_min, 2)
    type_into(qtbot, tab.components_max, 6)
    type_into(qtbot, tab.components_step, 2)
    # what the screen shows whenever a Table I row appears
    seen = []

    def row_appeared(*_args):
        points = sum(len(c.getData()[0]) for c in tab.curves.curves.values())
        seen.append(
            (
                tab.results_table.rowCount(),
                points,
                tab.train_button.isEnabled(),
                tab.eta_label.text(),
                tab.progress.value(),
            )
        )

    tab.results_table.model().rowsInserted.connect(row_appeared)
    with qtbot.waitSignal(tab.trainingFinished, timeout=120000) as done:
        qtbot.mouseClick(tab.train_button, LEFT)
        assert "elapsed" in tab.eta_label.text()
    result = done.args[0]
    assert [s[0] for s in seen] == [1, 2, 3]  # one row per model, each as it was tested
    for _rows, points, train_enabled, eta, value in seen:
        assert not train_enabled  # still training
        assert points >= 3  # the CV curves were drawn before the first refit
        assert "left" in eta and "elapsed" in eta
        assert 0 < value < 1000
    assert "Finished in" in tab.eta_label.text()
    # the streamed curves are the final ones
    for name, item in tab.curves.curves.items():
        xs, ys = item.getData()
        assert list(xs) == [2, 4, 6]
        assert np.allclose(ys, [100 * result.curves[name][k] for k in (2, 4, 6)])


def test_no_model_ticked_and_a_reversed_nmf_range_are_said_before_train_with_fixes(
    qtbot, monkeypatch, tmp_path, tab
):
    csv = tmp_path / "spectra.csv"
    write_csv(csv, 160, seed=10)
    add_file(qtbot, monkeypatch, tab, csv)
    qtbot.waitUntil(tab.train_button.isEnabled, timeout=20000)
    choose_models(qtbot, tab, set())
    qtbot.waitUntil(lambda: "No model is ticked" in tab.check_text.text(), timeout=5000)
    assert not tab.train_button.isEnabled() and tab.preset.currentText() == "Custom"
    assert tab.fix_button.text() == "Use the Quick preset"
    qtbot.mouseClick(tab.fix_button, LEFT)
    qtbot.waitUntil(lambda: tab.model_checks["rbf_svm"].isChecked(), timeout=5000)
    assert tab.preset.currentText() == "Quick" and tab.train_button.isEnabled()

    type_into(qtbot, tab.components_min, 15)  # from 15 to 12
    qtbot.waitUntil(lambda: "'from' (15) is larger than 'to' (12)" in tab.check_text.text())
    assert not tab.train_button.isEnabled()
    assert tab.fix_button.text() == "Swap 'from' and 'to'"
    qtbot.mouseClick(tab.fix_button, LEFT)
    qtbot.waitUntil(lambda: tab.components_max.value() == 15, timeout=5000)
    assert tab.components_min.value() == 12 and tab.train_button.isEnabled()
    assert tab.check_text.text() == ""
