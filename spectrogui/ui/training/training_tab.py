"""The training tab: data, settings, Train / Cancel with progress, results, and the model.

Everything slow (reading data, training) runs on the :class:`TrainingController`'s threads;
the tab only shows state and forwards intent, so the window stays live while a training
runs. Settings are the app's persistent settings (:func:`training_settings`).
"""

from __future__ import annotations

from PySide6 import QtCore, QtWidgets

from spectrogui.core.settings import SettingsStore
from spectrogui.core.taxonomy.classes import Taxonomy
from spectrogui.ui.bindings import bind
from spectrogui.ui.training.checks import SPLIT_WORDS, check_training
from spectrogui.ui.training.checks_panel import ChecksPanel
from spectrogui.ui.training.confusion_view import ConfusionView
from spectrogui.ui.training.dataset_list import DatasetList
from spectrogui.ui.training.eta import Eta, format_duration
from spectrogui.ui.training.model_box import ModelBox
from spectrogui.ui.training.presets import (
    PRESET_CHOICES,
    PRESETS,
    config_from_values,
    matching_preset,
    preset_settings,
    preset_values,
)
from spectrogui.ui.training.results_view import CurvesPlot, ReliabilityPlot, ResultsTable
from spectrogui.ui.training.settings import MODEL_NAMES, training_settings
from spectrogui.ui.training.training_worker import TrainingController

__all__ = ["TrainingTab", "MessageBar"]


class MessageBar(QtWidgets.QFrame):
    """A dismissable one-line message (red for errors) that never blocks like a dialog."""

    def __init__(self, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.setObjectName("messageBar")
        self.label = QtWidgets.QLabel("")
        self.label.setObjectName("messageText")
        self.label.setWordWrap(True)
        self.label.setTextInteractionFlags(QtCore.Qt.TextInteractionFlag.TextSelectableByMouse)
        self.close_button = QtWidgets.QPushButton("Dismiss")
        self.close_button.setObjectName("dismissMessage")
        layout = QtWidgets.QHBoxLayout(self)
        layout.setContentsMargins(6, 3, 6, 3)
        layout.addWidget(self.label, 1)
        layout.addWidget(self.close_button)
        self.close_button.clicked.connect(self.clear)
        self.is_error = False
        self.hide()

    def show_message(self, text: str, is_error: bool = False) -> None:
        """Show ``text`` until dismissed or replaced."""
        self.is_error = is_error
        self.label.setText(text)
        self.setStyleSheet(
            "QFrame#messageBar { background: #fdecea; }"
            if is_error
            else "QFrame#messageBar { background: #e8f5e9; }"
        )
        self.show()

    def clear(self) -> None:
        """Hide the message."""
        self.label.setText("")
        self.is_error = False
        self.hide()


class TrainingTab(QtWidgets.QWidget):
    """Train and compare spectral classifiers, then save, load or use one live.

    ``settings``: the app's :class:`SettingsStore` (the tab registers its settings there).
    Signals: ``trainingFinished(result)``, ``trainingCancelled()``, ``trainingFailed(msg)``
    and, from the model box, ``useForLive(model)``. :meth:`shutdown` cancels a training and
    joins the threads (the window calls it when it closes).
    """

    trainingFinished = QtCore.Signal(object)
    trainingCancelled = QtCore.Signal()
    trainingFailed = QtCore.Signal(str)
    useForLive = QtCore.Signal(object)

    def __init__(
        self, settings: SettingsStore, taxonomy: Taxonomy, parent: QtWidgets.QWidget | None = None
    ) -> None:
        super().__init__(parent)
        self.taxonomy = taxonomy
        self.settings = training_settings(settings)
        self.settings.update(preset_settings(settings))
        self._applying_preset = False
        self._running = False  # a training was started and has not ended yet
        self.controller = TrainingController(self)
        self.result = None
        self.data = DatasetList(self.controller, taxonomy, columns=self.columns)

        # settings
        form = QtWidgets.QFormLayout()
        self.preset = bind(self.settings["preset"], QtWidgets.QComboBox(), PRESET_CHOICES)
        self.preset.setObjectName("presetChoice")
        self.preset_hint = QtWidgets.QLabel("")
        self.preset_hint.setObjectName("presetHint")
        self.preset_hint.setWordWrap(True)
        form.addRow("Preset", self.preset)
        form.addRow("", self.preset_hint)
        models_row = QtWidgets.QHBoxLayout()
        self.model_checks: dict[str, QtWidgets.QCheckBox] = {}
        for name, label in MODEL_NAMES:
            box = bind(self.settings[f"model.{name}"], QtWidgets.QCheckBox(label))
            box.setObjectName(f"model_{name}")
            self.model_checks[name] = box
            models_row.addWidget(box)
        form.addRow("Models", models_row)
        comp_row = QtWidgets.QHBoxLayout()
        self.components_min = bind(self.settings["components_min"], QtWidgets.QSpinBox())
        self.components_max = bind(self.settings["components_max"], QtWidgets.QSpinBox())
        comp_row.addWidget(self.components_min)
        comp_row.addWidget(QtWidgets.QLabel("to"))
        comp_row.addWidget(self.components_max)
        self.components_step = bind(self.settings["components_step"], QtWidgets.QSpinBox())
        self.components_step.setObjectName("componentsStep")
        comp_row.addWidget(QtWidgets.QLabel("step"))
        comp_row.addWidget(self.components_step)
        form.addRow("NMF components", comp_row)
        self.all_preprocessings = bind(
            self.settings["all_preprocessings"],
            QtWidgets.QCheckBox("Also SNV, MSC, Savitzky-Golay derivatives"),
        )
        self.all_preprocessings.setObjectName("allPreprocessings")
        form.addRow("Preprocessing", self.all_preprocessings)
        self.folds = bind(self.settings["folds"], QtWidgets.QSpinBox())
        form.addRow("CV folds", self.folds)
        self.split = bind(
            self.settings["split"],
            QtWidgets.QComboBox(),
            list(SPLIT_WORDS.items()),
        )
        self.split.setObjectName("splitChoice")
        form.addRow("Test split", self.split)
        self.test_size = QtWidgets.QDoubleSpinBox()
        self.test_size.setDecimals(2)
        self.test_size.setSingleStep(0.05)
        bind(self.settings["test_size"], self.test_size)
        form.addRow("Test fraction", self.test_size)
        self.label_column = bind(self.settings["label_column"], QtWidgets.QLineEdit())
        self.label_column.setObjectName("labelColumn")
        self.label_column.setPlaceholderText("automatic: label or class")
        form.addRow("CSV label column", self.label_column)
        self.group_column = bind(self.settings["group_column"], QtWidgets.QLineEdit())
        self.group_column.setObjectName("groupColumn")
        self.group_column.setPlaceholderText("automatic: group, trial or object_id")
        form.addRow("CSV group column", self.group_column)
        settings_box = QtWidgets.QGroupBox("Settings")
        settings_box.setLayout(form)
        # its rows keep their height on a short screen: the file and class lists give way
        # (they scroll), and the pane's scroll bar takes the rest
        settings_box.setSizePolicy(
            QtWidgets.QSizePolicy.Policy.Preferred, QtWidgets.QSizePolicy.Policy.Fixed
        )

        # run
        self.train_button = QtWidgets.QPushButton("Train")
        self.train_button.setObjectName("trainButton")
        self.cancel_button = QtWidgets.QPushButton("Cancel")
        self.cancel_button.setObjectName("cancelTrainingButton")
        self.cancel_button.setEnabled(False)
        self.progress = QtWidgets.QProgressBar()
        self.progress.setRange(0, 1000)
        self.progress.setValue(0)
        self.progress.setTextVisible(True)
        self.progress.setFormat("%p%")
        self.status = QtWidgets.QLabel("Add data, pick the settings, then Train.")
        self.status.setObjectName("trainingStatus")
        self.status.setWordWrap(True)
        self.eta_label = QtWidgets.QLabel("")
        self.eta_label.setObjectName("trainingEta")
        self.eta = Eta()
        self.eta_timer = QtCore.QTimer(self)
        self.eta_timer.setInterval(1000)
        self.eta_timer.timeout.connect(self._show_eta)
        # checks before Train: what would stop a training, and a fix where one exists
        self.checks = ChecksPanel()
        self.check_text, self.fix_button = self.checks.text, self.checks.fix_button
        run_row = QtWidgets.QHBoxLayout()
        run_row.addWidget(self.train_button)
        run_row.addWidget(self.cancel_button)
        run_row.addWidget(self.progress, 1)

        self.model_box = ModelBox()
        self.messages = MessageBar()

        # results
        self.results_table = ResultsTable()
        self.curves = CurvesPlot()
        self.reliability = ReliabilityPlot()
        self.confusion = ConfusionView(taxonomy)
        plots = QtWidgets.QSplitter(QtCore.Qt.Orientation.Horizontal)
        plots.addWidget(self.curves)
        plots.addWidget(self.reliability)
        plots.addWidget(self.confusion)
        for i, stretch in enumerate((2, 2, 3)):  # the matrix needs room for names and counts
            plots.setStretchFactor(i, stretch)
        plots.setSizes([200, 200, 300])
        right = QtWidgets.QSplitter(QtCore.Qt.Orientation.Vertical)
        right.addWidget(self.results_table)
        right.addWidget(plots)
        right.setStretchFactor(1, 2)

        left = QtWidgets.QWidget()
        lv = QtWidgets.QVBoxLayout(left)
        lv.setContentsMargins(0, 0, 0, 0)
        lv.addWidget(self.data, 3)
        lv.addWidget(settings_box)
        lv.addWidget(self.status)
        lv.addWidget(self.model_box)
        # The data, settings and results scroll on their own (their wrapped messages need
        # more height the narrower the column is, which a splitter does not pass on to the
        # pane's scroll area); Train, its checks and the time left stay in view below.
        left_scroll = QtWidgets.QScrollArea()
        left_scroll.setObjectName("trainingControls")
        left_scroll.setWidgetResizable(True)
        left_scroll.setFrameShape(QtWidgets.QFrame.Shape.NoFrame)
        left_scroll.setWidget(left)
        bar = left_scroll.style().pixelMetric(QtWidgets.QStyle.PixelMetric.PM_ScrollBarExtent)
        left_scroll.setMinimumWidth(left.minimumSizeHint().width() + bar + 4)  # no side scroll
        left_scroll.setHorizontalScrollBarPolicy(QtCore.Qt.ScrollBarPolicy.ScrollBarAlwaysOff)
        column = QtWidgets.QWidget()
        cv = QtWidgets.QVBoxLayout(column)
        cv.setContentsMargins(0, 0, 0, 0)
        cv.addWidget(left_scroll, 1)
        cv.addWidget(self.checks)
        cv.addLayout(run_row)
        cv.addWidget(self.eta_label)
        split = QtWidgets.QSplitter(QtCore.Qt.Orientation.Horizontal)
        split.addWidget(column)
        split.addWidget(right)
        split.setStretchFactor(1, 2)
        layout = QtWidgets.QVBoxLayout(self)
        layout.addWidget(self.messages)
        layout.addWidget(split, 1)

        self.train_button.clicked.connect(self.start_training)
        self.cancel_button.clicked.connect(self.cancel_training)
        self.controller.progress.connect(self._progress)
        self.controller.fitDone.connect(self._fit_done)
        self.controller.finished.connect(self._finished)
        self.controller.failed.connect(self._failed)
        self.controller.cancelled.connect(self._cancelled)
        removers = [
            self.settings[name].add_listener(self._columns_changed)
            for name in ("label_column", "group_column")
        ]
        removers.append(self.settings["preset"].add_listener(self._preset_chosen))
        for name in preset_values("quick"):
            removers.append(self.settings[name].add_listener(self._preset_value_changed))
        for name in [n for n in self.settings if n.startswith("model.")] + [
            "components_min",
            "components_max",
            "split",
        ]:
            removers.append(self.settings[name].add_listener(self._settings_changed))
        self.destroyed.connect(lambda *_: [remove() for remove in removers])
        self.model_box.message.connect(self.messages.show_message)
        self.model_box.useForLive.connect(self.useForLive)
        self.checks.fixRequested.connect(self._apply_fix)
        self.data.changed.connect(self.update_checks)
        # the preset shown is the one the values are (settings edited elsewhere: Custom)
        if self.settings["preset"].value != "custom":
            self.settings["preset"].set(matching_preset(self.values()))
        self._show_preset_hint()
        self.update_checks()

    # -- data ------------------------------------------------------------------------------------
    def columns(self) -> dict:
        """The CSV column names to read data with (None: found automatically)."""
        return {
            "label_column": self.settings["label_column"].value or None,
            "group_column": self.settings["group_column"].value or None,
        }

    def _columns_changed(self, _value) -> None:
        # Listeners may run on any thread; the reload touches widgets.
        QtCore.QTimer.singleShot(0, self, self.data.reload)

    # -- training ------------------------------------------------------------------------------
    def values(self) -> dict:
        """The tab's settings as ``{short name: value}``."""
        return {name: s.value for name, s in self.settings.items()}

    def config(self):
        """A ``TrainingConfig`` from the settings on screen; ValueError says what is wrong."""
        return config_from_values(self.values())

    # -- presets -------------------------------------------------------------------------------
    def _preset_chosen(self, name) -> None:
        if name in PRESETS and not self._applying_preset:
            self._applying_preset = True
            try:
                for key, value in preset_values(name).items():
                    self.settings[key].set(value)
            finally:
                self._applying_preset = False
        QtCore.QTimer.singleShot(0, self, self._show_preset_hint)

    def _preset_value_changed(self, _value) -> None:
        if not self._applying_preset and self.settings["preset"].value != "custom":
            self.settings["preset"].set(matching_preset(self.values()))

    def _show_preset_hint(self) -> None:
        name = self.settings["preset"].value
        self.preset_hint.setText(
            PRESETS[name].hint if name in PRESETS else "Your own settings (see below)."
        )

    # -- checks before Train -----------------------------------------------------------------
    def _settings_changed(self, _value) -> None:
        QtCore.QTimer.singleShot(0, self, self.update_checks)  # after the edit settles

    def update_checks(self) -> None:
        """Say under the Train button what would stop a training (Train is disabled while
        anything does) and offer the fix as a button."""
        self.checks.show_problems(
            check_training(
                self.data.datasets(),
                self.values(),
                loading=self.data.loading,
                display_name=self.taxonomy.display_name,
                order_key=self.taxonomy.order_key,
            )
        )
        blocking = self.checks.blocking
        if not self._running:
            self.train_button.setEnabled(not blocking)
            self.train_button.setToolTip(blocking[0].text if blocking else "")

    def _apply_fix(self, fix: str) -> None:
        if fix == "add_data":
            self.data.choose_files()
        elif fix == "spectrum_split":
            self.settings["split"].set("spectrum")
        elif fix == "swap_components":
            lo, hi = self.settings["components_min"].value, self.settings["components_max"].value
            self.settings["components_min"].set(hi)
            self.settings["components_max"].set(lo)
        elif fix == "quick_preset":
            self.settings["preset"].set("quick")
        elif fix.startswith("remove:"):
            self.data.remove_path(fix.removeprefix("remove:"))
        self.update_checks()

    def start_training(self) -> None:
        """Train on the data listed with the settings shown (in the background)."""
        if self.controller.training:
            return
        paths = self.data.paths()
        self.update_checks()
        blocking = self.checks.blocking
        if blocking:  # Train is disabled then; a call from code gets the same answer
            self.messages.show_message(blocking[0].text, True)
            return
        try:
            config = self.config()
        except ValueError as err:
            self.messages.show_message(str(err), True)
            return
        self.messages.clear()
        self.controller.train(paths, config, **self.columns())
        self.train_button.setEnabled(False)
        self.cancel_button.setEnabled(True)
        self.progress.setValue(0)
        self.status.setText("Training…")
        self.results_table.show_result(None)
        self.curves.clear_curves()
        self._running = True
        self.eta.start()
        self._show_eta()
        self.eta_timer.start()

    def cancel_training(self) -> None:
        """Stop the running training (the status then says it was cancelled)."""
        if self.controller.training:
            self.controller.cancel()
            self.cancel_button.setEnabled(False)
            self.status.setText("Cancelling…")

    def _progress(self, fraction: float, message: str) -> None:
        self.progress.setValue(int(round(1000 * max(0.0, min(1.0, fraction)))))
        self.eta.update(fraction)
        self._show_eta()
        if message:
            self.status.setText(message)

    def _show_eta(self) -> None:
        if self._running:
            self.eta_label.setText(self.eta.text())

    def _fit_done(self, kind: str, info: dict) -> None:
        # reports are queued before the training's end signal, so none arrives after it
        # unless the training was cancelled (then they are dropped)
        if not self._running:
            return
        if kind == "cv":
            self.curves.add_point(info["model"], info["components"], info["accuracy"])
        elif kind == "row":
            self.results_table.add_row(info["row"])

    def _done(self) -> None:
        self._running = False
        self.eta_timer.stop()
        self.cancel_button.setEnabled(False)
        self.train_button.setEnabled(True)
        self.update_checks()

    def _finished(self, result) -> None:
        self._done()
        self.result = result
        self.progress.setValue(1000)
        self.eta_label.setText(f"Finished in {format_duration(self.eta.elapsed)}.")
        best = result.best
        self.status.setText(
            f"Trained: best {best.model} with {best.components} NMF components, test "
            f"accuracy {100 * best.test_accuracy:.1f}% ({result.n_train} training / "
            f"{result.n_test} test spectra, {result.split} split)."
            + _held_out_summary(result)
            + "".join(f" {n}" for n in result.notes)
        )
        self.results_table.show_result(result)
        self.curves.show_result(result)
        self.reliability.show_result(result)
        self.confusion.show_result(result)
        self.model_box.show_result(result)
        self.trainingFinished.emit(result)

    def _failed(self, message: str) -> None:
        self._done()
        self.eta_label.setText("")
        self.progress.setValue(0)
        self.status.setText("Training failed.")
        self.messages.show_message(message, True)
        self.trainingFailed.emit(message)

    def _cancelled(self) -> None:
        self._done()
        self.eta_label.setText("")
        self.results_table.show_result(None)
        self.curves.clear_curves()
        self.progress.setValue(0)
        self.status.setText("Training cancelled.")
        self.trainingCancelled.emit()

    def shutdown(self) -> None:
        """Cancel a training and stop reading data; joins the threads."""
        self.controller.shutdown()


def _held_out_summary(result) -> str:
    """ " Baselines ...; ECE ...; confident-wrong ..." for the status line ('' if unknown)."""
    import math

    parts = []
    base = getattr(result, "baselines", None) or {}
    if base:
        parts.append(
            "Baselines: " + ", ".join(f"{k} {100 * v:.1f}%" for k, v in base.items()) + "."
        )
    ece = getattr(result, "ece", float("nan"))
    if math.isfinite(ece):
        parts.append(
            f"ECE {100 * ece:.1f}%, unknown {100 * result.unknown_rate:.1f}% of test "
            f"spectra, confident-wrong {100 * result.confident_wrong_rate:.1f}% of decided "
            "held-out trials."
        )
    return "".join(f" {p}" for p in parts)
