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
from spectrogui.ui.training.confusion_view import ConfusionView
from spectrogui.ui.training.dataset_list import DatasetList
from spectrogui.ui.training.model_box import ModelBox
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
        self.controller = TrainingController(self)
        self.result = None
        self.data = DatasetList(self.controller, taxonomy, columns=self.columns)

        # settings
        form = QtWidgets.QFormLayout()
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
        form.addRow("NMF components", comp_row)
        self.folds = bind(self.settings["folds"], QtWidgets.QSpinBox())
        form.addRow("CV folds", self.folds)
        self.split = bind(
            self.settings["split"],
            QtWidgets.QComboBox(),
            [("trial", "Whole trials (grouped)"), ("spectrum", "Single spectra (paper)")],
        )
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
        right = QtWidgets.QSplitter(QtCore.Qt.Orientation.Vertical)
        right.addWidget(self.results_table)
        right.addWidget(plots)
        right.setStretchFactor(1, 2)

        left = QtWidgets.QWidget()
        lv = QtWidgets.QVBoxLayout(left)
        lv.setContentsMargins(0, 0, 0, 0)
        lv.addWidget(self.data, 3)
        lv.addWidget(settings_box)
        lv.addLayout(run_row)
        lv.addWidget(self.status)
        lv.addWidget(self.model_box)
        split = QtWidgets.QSplitter(QtCore.Qt.Orientation.Horizontal)
        split.addWidget(left)
        split.addWidget(right)
        split.setStretchFactor(1, 2)
        layout = QtWidgets.QVBoxLayout(self)
        layout.addWidget(self.messages)
        layout.addWidget(split, 1)

        self.train_button.clicked.connect(self.start_training)
        self.cancel_button.clicked.connect(self.cancel_training)
        self.controller.progress.connect(self._progress)
        self.controller.finished.connect(self._finished)
        self.controller.failed.connect(self._failed)
        self.controller.cancelled.connect(self._cancelled)
        removers = [
            self.settings[name].add_listener(self._columns_changed)
            for name in ("label_column", "group_column")
        ]
        self.destroyed.connect(lambda *_: [remove() for remove in removers])
        self.model_box.message.connect(self.messages.show_message)
        self.model_box.useForLive.connect(self.useForLive)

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
    def config(self):
        """A ``TrainingConfig`` from the settings on screen; ValueError says what is wrong."""
        from spectrogui.core.model.chain import PREPROCESSINGS
        from spectrogui.core.model.training import TrainingConfig

        models = tuple(name for name, _l in MODEL_NAMES if self.settings[f"model.{name}"].value)
        if not models:
            raise ValueError("Choose at least one model to train.")
        lo, hi = self.settings["components_min"].value, self.settings["components_max"].value
        if lo > hi:
            raise ValueError(f"NMF components: 'from' ({lo}) is larger than 'to' ({hi}).")
        return TrainingConfig(
            models=models,
            components=tuple(range(lo, hi + 1)),
            folds=self.settings["folds"].value,
            split=self.settings["split"].value,
            test_size=self.settings["test_size"].value,
            seed=self.settings["seed"].value,
            preprocessings=tuple(PREPROCESSINGS),  # mean, SNV, MSC, SG 1st/2nd derivative
            baselines=True,
        )

    def start_training(self) -> None:
        """Train on the data listed with the settings shown (in the background)."""
        if self.controller.training:
            return
        paths = self.data.paths()
        if self.data.loading:
            self.messages.show_message(
                "Some data files are still being read: wait a moment, then Train.", True
            )
            return
        if not paths:
            self.messages.show_message("No usable data: add session or CSV files first.", True)
            return
        counts = self.data.class_counts()
        if len(counts) < 2:
            self.messages.show_message(
                f"Training needs at least two classes; the data has {len(counts)}.", True
            )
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

    def cancel_training(self) -> None:
        """Stop the running training (the status then says it was cancelled)."""
        if self.controller.training:
            self.controller.cancel()
            self.cancel_button.setEnabled(False)
            self.status.setText("Cancelling…")

    def _progress(self, fraction: float, message: str) -> None:
        self.progress.setValue(int(round(1000 * max(0.0, min(1.0, fraction)))))
        if message:
            self.status.setText(message)

    def _done(self) -> None:
        self.train_button.setEnabled(True)
        self.cancel_button.setEnabled(False)

    def _finished(self, result) -> None:
        self._done()
        self.result = result
        self.progress.setValue(1000)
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
        self.progress.setValue(0)
        self.status.setText("Training failed.")
        self.messages.show_message(message, True)
        self.trainingFailed.emit(message)

    def _cancelled(self) -> None:
        self._done()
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
