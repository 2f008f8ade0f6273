"""Background work of the training tab: reading datasets and training, off the GUI thread.

:class:`TrainingController` owns at most one training thread and one dataset-reading thread
at a time. Results come back to the GUI thread as queued Qt signals (the controller lives on
the GUI thread; signals emitted from the worker threads are delivered there), so widgets are
only touched on the GUI thread. :meth:`TrainingController.shutdown` cancels and joins both.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Sequence
from pathlib import Path

from PySide6 import QtCore

log = logging.getLogger(__name__)

__all__ = ["TrainingController"]


def _one_line(err: BaseException) -> str:
    return " ".join(str(err).split()) or type(err).__name__


class TrainingController(QtCore.QObject):
    """Runs :func:`load_dataset` and :func:`train` on threads of its own.

    Signals (all delivered on the GUI thread):

    * ``progress(fraction 0..1, message)`` while training;
    * ``fitDone(kind, info)`` as results are known during a training: ``("cv", {"model",
      "components", "accuracy"})`` a point of the CV curves, ``("row", {"row": ResultRow})``
      a row of Table I (see ``core.model.training.train``'s ``on_fit``);
    * ``finished(TrainingResult)``, ``failed(message)``, ``cancelled()``: how a training
      ended (exactly one of them per :meth:`train`);
    * ``datasetLoaded(path, Dataset)`` / ``datasetFailed(path, message)`` for
      :meth:`load`.
    """

    progress = QtCore.Signal(float, str)
    fitDone = QtCore.Signal(str, object)
    finished = QtCore.Signal(object)
    failed = QtCore.Signal(str)
    cancelled = QtCore.Signal()
    datasetLoaded = QtCore.Signal(str, object)
    datasetFailed = QtCore.Signal(str, str)

    def __init__(self, parent: QtCore.QObject | None = None) -> None:
        super().__init__(parent)
        self._train_thread: threading.Thread | None = None
        self._cancel = threading.Event()
        self._load_thread: threading.Thread | None = None
        self._load_queue: list[tuple[str, dict]] = []
        self._loading = False  # the reading thread is (about to be) running; under _load_lock
        self._load_lock = threading.Lock()
        self._closed = False

    # -- training ------------------------------------------------------------------------------
    @property
    def loading(self) -> bool:
        """True while data files are being read."""
        return self._loading

    @property
    def training(self) -> bool:
        """True while a training runs (until its result signal is emitted)."""
        return self._train_thread is not None and self._train_thread.is_alive()

    def train(
        self,
        paths: Sequence[str | Path],
        config,
        *,
        label_column: str | None = None,
        group_column: str | None = None,
    ) -> None:
        """Read ``paths`` into one dataset and train with ``config`` (a ``TrainingConfig``)
        on the training thread. Raises RuntimeError if a training is already running."""
        if self._closed:
            return
        if self.training:
            raise RuntimeError("a training is already running; cancel it first.")
        self._cancel = threading.Event()
        cancel = self._cancel
        paths = [str(p) for p in paths]

        def run() -> None:
            from spectrogui.core.model.dataset import DatasetError, load_dataset
            from spectrogui.core.model.training import TrainingCancelled, train

            try:
                self.progress.emit(0.0, "Reading the data…")
                dataset = load_dataset(paths, label_column=label_column, group_column=group_column)
                if cancel.is_set():
                    raise TrainingCancelled("cancelled")
                result = train(
                    dataset, config, progress=self._report, cancel=cancel, on_fit=self._fit_done
                )
            except TrainingCancelled:
                self.cancelled.emit()
            except (DatasetError, ValueError) as err:
                self.failed.emit(_one_line(err))
            except MemoryError:
                self.failed.emit(
                    "Not enough memory for this training: use fewer data or fewer settings."
                )
            except Exception as err:  # a bug: say so in one line, log the traceback
                log.exception("training failed")
                self.failed.emit(f"Training failed unexpectedly: {_one_line(err)} (see the log).")
            else:
                if cancel.is_set():
                    self.cancelled.emit()
                else:
                    self.finished.emit(result)

        self._train_thread = threading.Thread(target=run, name="training", daemon=False)
        self._train_thread.start()

    def _report(self, fraction: float, message: str) -> None:
        self.progress.emit(float(fraction), str(message))

    def _fit_done(self, kind: str, info: dict) -> None:
        # called on the training thread: the signal is queued to the GUI thread
        self.fitDone.emit(str(kind), dict(info))

    def cancel(self) -> None:
        """Ask the running training to stop (it ends with ``cancelled``)."""
        self._cancel.set()

    # -- reading datasets ------------------------------------------------------------------
    def load(self, path: str | Path, **kwargs) -> None:
        """Read one data file on the reading thread; the answer is ``datasetLoaded`` or
        ``datasetFailed``. Files are read one after another, in order."""
        if self._closed:
            return
        with self._load_lock:
            self._load_queue.append((str(path), kwargs))
            if self._loading:
                return
            self._loading = True
            if self._load_thread is not None:
                self._load_thread.join()  # it has left its loop: returns at once
            self._load_thread = threading.Thread(
                target=self._load_all, name="dataset-reader", daemon=False
            )
            self._load_thread.start()

    def _load_all(self) -> None:
        from spectrogui.core.model.dataset import DatasetError, load_dataset

        while True:
            with self._load_lock:
                if not self._load_queue or self._closed:
                    self._load_queue.clear()
                    self._loading = False
                    return
                path, kwargs = self._load_queue.pop(0)
            try:
                dataset = load_dataset([path], **kwargs)
            except DatasetError as err:
                self.datasetFailed.emit(path, _one_line(err))
            except Exception as err:
                log.exception("reading %s failed", path)
                self.datasetFailed.emit(path, f"{path}: could not be read ({_one_line(err)}).")
            else:
                self.datasetLoaded.emit(path, dataset)

    # -- life cycle --------------------------------------------------------------------------------
    def shutdown(self, timeout_s: float = 30.0) -> None:
        """Cancel a training, stop reading, and join both threads. Safe to call twice."""
        self._closed = True
        self._cancel.set()
        with self._load_lock:
            self._load_queue.clear()
        for thread in (self._train_thread, self._load_thread):
            if thread is not None:
                thread.join(timeout_s)
                if thread.is_alive():  # pragma: no cover - a training that ignores cancel
                    log.warning("%s thread did not stop within %.0f s", thread.name, timeout_s)
