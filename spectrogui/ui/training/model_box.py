"""The model part of the training tab: which trained model, Save / Load, and "Use for live
classification". Loading and saving read/write one small file on the GUI thread; problems
are shown in the tab's message bar, never as a traceback."""

from __future__ import annotations

from pathlib import Path

from PySide6 import QtCore, QtWidgets

from spectrogui.ui.training.results_view import model_label

__all__ = ["ModelBox", "MODEL_SUFFIX"]

#: File name ending of saved models.
MODEL_SUFFIX = ".sgmodel"
MODEL_FILTER = f"SpectroGUI models (*{MODEL_SUFFIX});;All files (*)"


def _pct(value) -> str:
    try:
        return f"{100 * float(value):.1f}%"
    except (TypeError, ValueError):
        return "-"


class ModelBox(QtWidgets.QGroupBox):
    """Pick a model of the last training (or the one loaded), save it, load one, use it live.

    ``message(text, is_error)`` reports outcomes; ``useForLive(model)`` asks for live
    classification with the chosen model; ``modelChanged(model)`` follows the choice.
    """

    message = QtCore.Signal(str, bool)
    useForLive = QtCore.Signal(object)
    modelChanged = QtCore.Signal(object)

    def __init__(self, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__("Model", parent)
        self._models: list[tuple[str, object]] = []
        self.last_dir = ""
        self.choice = QtWidgets.QComboBox()
        self.choice.setObjectName("modelChoice")
        self.info = QtWidgets.QLabel("No model yet: train one or load a model file.")
        self.info.setObjectName("modelInfo")
        self.info.setWordWrap(True)
        self.info.setTextInteractionFlags(QtCore.Qt.TextInteractionFlag.TextSelectableByMouse)
        self.save_button = QtWidgets.QPushButton("Save model…")
        self.save_button.setObjectName("saveModelButton")
        self.load_button = QtWidgets.QPushButton("Load model…")
        self.load_button.setObjectName("loadModelButton")
        self.use_button = QtWidgets.QPushButton("Use for live classification")
        self.use_button.setObjectName("useLiveButton")
        self.use_button.setToolTip(
            "Classify the live spectra with this model (Ctrl+Shift+L shows the live panel)"
        )
        buttons = QtWidgets.QHBoxLayout()
        buttons.addWidget(self.save_button)
        buttons.addWidget(self.load_button)
        layout = QtWidgets.QVBoxLayout(self)
        layout.addWidget(self.choice)
        layout.addWidget(self.info)
        layout.addLayout(buttons)
        layout.addWidget(self.use_button)
        self.choice.currentIndexChanged.connect(self._chosen)
        self.save_button.clicked.connect(self.save)
        self.load_button.clicked.connect(self.load)
        self.use_button.clicked.connect(self._use)
        self._update_buttons()

    # -- state -------------------------------------------------------------------------------
    @property
    def model(self):
        """The chosen ``TrainedModel``, or None."""
        i = self.choice.currentIndex()
        return self._models[i][1] if 0 <= i < len(self._models) else None

    def show_result(self, result) -> None:
        """Offer the models of a ``TrainingResult``, the best one first and chosen."""
        best = result.model
        entries = [(f"{model_label(getattr(best, 'name', '') or 'best')} (best)", best)]
        for name, m in result.models.items():
            if m is not best:
                entries.append((model_label(name), m))
        self._set_models(entries)

    def _set_models(self, entries: list[tuple[str, object]]) -> None:
        self._models = entries
        blocked = self.choice.blockSignals(True)
        self.choice.clear()
        for label, _m in entries:
            self.choice.addItem(label)
        self.choice.setCurrentIndex(0 if entries else -1)
        self.choice.blockSignals(blocked)
        self._chosen()

    def _chosen(self, *_args) -> None:
        m = self.model
        if m is None:
            self.info.setText("No model yet: train one or load a model file.")
        else:
            metrics = getattr(m, "metrics", {}) or {}
            classes = list(getattr(m, "classes", []))
            acc = metrics.get("test_accuracy", metrics.get("cv_accuracy"))
            self.info.setText(
                f"{getattr(m, 'name', '')} — id {str(getattr(m, 'model_id', ''))[:12]}; "
                f"{len(classes)} classes; test accuracy {_pct(acc)}"
            )
        self._update_buttons()
        self.modelChanged.emit(m)

    def _update_buttons(self) -> None:
        has = self.model is not None
        self.save_button.setEnabled(has)
        self.use_button.setEnabled(has)

    # -- actions ---------------------------------------------------------------------------------
    def save(self) -> None:
        """Ask for a file name and save the chosen model there."""
        from spectrogui.core.model.model_file import ModelFileError, save_model

        m = self.model
        if m is None:
            return
        start = str(Path(self.last_dir or ".") / f"{getattr(m, 'name', 'model')}{MODEL_SUFFIX}")
        path, _f = QtWidgets.QFileDialog.getSaveFileName(self, "Save model", start, MODEL_FILTER)
        if not path:
            return
        if not Path(path).suffix:
            path += MODEL_SUFFIX
        self.last_dir = str(Path(path).parent)
        try:
            save_model(m, path)
        except (ModelFileError, OSError) as err:
            self.message.emit(f"Could not save the model to {path}: {err}", True)
            return
        self.message.emit(f"Model saved to {path}.", False)

    def load(self) -> None:
        """Ask for a model file and load it (a bad file is reported, nothing changes)."""
        from spectrogui.core.model.model_file import ModelFileError, load_model

        path, _f = QtWidgets.QFileDialog.getOpenFileName(
            self, "Load model", self.last_dir, MODEL_FILTER
        )
        if not path:
            return
        self.last_dir = str(Path(path).parent)
        try:
            m = load_model(path)
        except ModelFileError as err:
            self.message.emit(f"Could not load the model: {err}", True)
            return
        except (OSError, ValueError) as err:
            self.message.emit(f"Could not load the model from {path}: {err}", True)
            return
        self._set_models(
            [(f"{model_label(getattr(m, 'name', '') or 'model')} (from {Path(path).name})", m)]
        )
        self.message.emit(f"Model loaded from {path}.", False)

    def _use(self) -> None:
        if self.model is not None:
            self.useForLive.emit(self.model)
