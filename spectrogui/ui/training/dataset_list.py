"""The data to train on: session files and spectra CSV files, with their class counts.

Files are read in the background when added (:class:`TrainingController.load`); the file
table shows each file's spectra and classes (or why it cannot be used), the class table the
spectra per class over every usable file.
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path

from PySide6 import QtCore, QtGui, QtWidgets

from spectrogui.core.session import SESSION_SUFFIX
from spectrogui.core.taxonomy.classes import Taxonomy
from spectrogui.ui.training.training_worker import TrainingController

__all__ = ["DatasetList"]

FILE_FILTER = (
    f"Sessions and spectra CSV (*{SESSION_SUFFIX} *.csv *.txt);;"
    f"SpectroGUI sessions (*{SESSION_SUFFIX});;CSV files (*.csv *.txt);;"
    "All files (*)"
)


class _ShortTable(QtWidgets.QTableWidget):
    """A table that asks for a few rows' height (it scrolls, and grows into spare room): on
    a 1366x768 screen the settings and *Train* below it stay in view."""

    def sizeHint(self) -> QtCore.QSize:  # noqa: N802 (Qt API)
        hint = super().sizeHint()
        rows = 3 * max(self.verticalHeader().defaultSectionSize(), 1)
        return QtCore.QSize(hint.width(), self.horizontalHeader().height() + rows + 4)


class DatasetList(QtWidgets.QWidget):
    """File list (Add…, Remove) over a per-class count table.

    ``columns()`` returns the CSV column choice, ``{"label_column": name or None,
    "group_column": name or None}``, used for every file read; :meth:`reload` reads the
    files again after it changed. ``changed`` is emitted when the set of usable files or
    their counts change. :meth:`paths` are the usable files in order.
    """

    changed = QtCore.Signal()

    def __init__(
        self,
        controller: TrainingController,
        taxonomy: Taxonomy,
        parent: QtWidgets.QWidget | None = None,
        *,
        columns=dict,
    ) -> None:
        super().__init__(parent)
        self.controller = controller
        self.taxonomy = taxonomy
        self.columns = columns
        self._files: dict[str, dict] = {}  # path -> {"dataset" | "error" | "loading"}
        self.last_dir = ""
        self.add_button = QtWidgets.QPushButton("Add data…")
        self.add_button.setObjectName("addDataButton")
        self.add_button.setToolTip("Add session files or spectra CSV files to train on")
        self.remove_button = QtWidgets.QPushButton("Remove")
        self.remove_button.setObjectName("removeDataButton")
        self.remove_button.setEnabled(False)
        self.files_table = _ShortTable(0, 4)
        self.files_table.setObjectName("dataFiles")
        self.files_table.setHorizontalHeaderLabels(["File", "Spectra", "Classes", "Groups"])
        self.files_table.horizontalHeaderItem(3).setToolTip(
            "Trials (sessions) or groups (CSV group column): the grouped split keeps each "
            "whole on one side"
        )
        self.files_table.setSelectionBehavior(
            QtWidgets.QAbstractItemView.SelectionBehavior.SelectRows
        )
        self.files_table.setEditTriggers(QtWidgets.QAbstractItemView.EditTrigger.NoEditTriggers)
        self.files_table.horizontalHeader().setSectionResizeMode(
            0, QtWidgets.QHeaderView.ResizeMode.Stretch
        )
        self.files_table.verticalHeader().setVisible(False)
        self.class_table = _ShortTable(0, 2)
        self.class_table.setObjectName("classCounts")
        self.class_table.setHorizontalHeaderLabels(["Class", "Spectra"])
        self.class_table.setEditTriggers(QtWidgets.QAbstractItemView.EditTrigger.NoEditTriggers)
        self.class_table.horizontalHeader().setSectionResizeMode(
            0, QtWidgets.QHeaderView.ResizeMode.Stretch
        )
        self.class_table.verticalHeader().setVisible(False)
        self.summary = QtWidgets.QLabel("No data yet: add session or CSV files.")
        self.summary.setObjectName("dataSummary")
        self.summary.setWordWrap(True)

        buttons = QtWidgets.QHBoxLayout()
        buttons.addWidget(self.add_button)
        buttons.addWidget(self.remove_button)
        buttons.addStretch(1)
        layout = QtWidgets.QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.addLayout(buttons)
        layout.addWidget(self.files_table, 2)
        layout.addWidget(self.class_table, 3)
        layout.addWidget(self.summary)

        self.add_button.clicked.connect(self.choose_files)
        self.remove_button.clicked.connect(self.remove_selected)
        self.files_table.itemSelectionChanged.connect(
            lambda: self.remove_button.setEnabled(bool(self.files_table.selectedItems()))
        )
        controller.datasetLoaded.connect(self._loaded)
        controller.datasetFailed.connect(self._failed)

    # -- user actions ----------------------------------------------------------------------
    def choose_files(self) -> None:
        """Ask for data files (sessions or CSV) and add them."""
        paths, _filter = QtWidgets.QFileDialog.getOpenFileNames(
            self, "Add training data", self.last_dir, FILE_FILTER
        )
        for p in paths:
            self.add_file(p)

    def add_file(self, path: str | Path) -> None:
        """Add one file (read in the background; shown as "reading…" until then)."""
        path = str(Path(path))
        self.last_dir = str(Path(path).parent)
        if path in self._files:
            return
        self._files[path] = {"loading": True}
        self.controller.load(path, **self.columns())
        self._refresh()
        self.changed.emit()

    def reload(self) -> None:
        """Read the CSV files again (the CSV column choice changed); sessions, which have
        no such columns, are left as read."""
        from spectrogui.core.model.dataset import is_session_file

        for path in self._files:
            if not is_session_file(path):
                self._files[path] = {"loading": True}
                self.controller.load(path, **self.columns())
        self._refresh()
        self.changed.emit()

    def remove_selected(self) -> None:
        """Remove the selected files from the list."""
        rows = sorted({i.row() for i in self.files_table.selectedItems()}, reverse=True)
        keys = list(self._files)
        for r in rows:
            if 0 <= r < len(keys):
                self._files.pop(keys[r], None)
        self._refresh()
        self.changed.emit()

    def remove_path(self, path: str) -> None:
        """Remove one file from the list (nothing happens if it is not listed)."""
        if self._files.pop(str(path), None) is not None:
            self._refresh()
            self.changed.emit()

    # -- state ---------------------------------------------------------------------------------
    def datasets(self) -> list[tuple[str, object]]:
        """``(path, Dataset)`` of every usable file, in the order added."""
        return [(p, st["dataset"]) for p, st in self._files.items() if "dataset" in st]

    def paths(self) -> list[str]:
        """Usable files (read without error), in the order added."""
        return [p for p, st in self._files.items() if "dataset" in st]

    @property
    def loading(self) -> bool:
        """True while a file added is still being read."""
        return any(st.get("loading") for st in self._files.values())

    def class_counts(self) -> dict[str, int]:
        """Spectra per class over every usable file, in taxonomy order."""
        total: Counter = Counter()
        for st in self._files.values():
            if "dataset" in st:
                total.update(st["dataset"].class_counts())
        return {k: total[k] for k in sorted(total, key=self.taxonomy.order_key)}

    def _loaded(self, path: str, dataset) -> None:
        if path in self._files:
            self._files[path] = {"dataset": dataset}
            self._refresh()
            self.changed.emit()

    def _failed(self, path: str, message: str) -> None:
        if path in self._files:
            self._files[path] = {"error": message}
            self._refresh()
            self.changed.emit()

    def _refresh(self) -> None:
        t = self.files_table
        t.setRowCount(len(self._files))
        for row, (path, st) in enumerate(self._files.items()):
            name = QtWidgets.QTableWidgetItem(Path(path).name)
            name.setToolTip(path)
            if "dataset" in st:
                ds = st["dataset"]
                n, k = str(len(ds)), str(len(ds.class_counts()))
                g = str(len(set(ds.groups.tolist())))
            elif "error" in st:
                n, k, g = "unusable", "", ""
                name.setForeground(QtGui.QColor("#c62828"))
                name.setToolTip(st["error"])
            else:
                n, k, g = "reading…", "", ""
            t.setItem(row, 0, name)
            for col, text in ((1, n), (2, k), (3, g)):
                item = QtWidgets.QTableWidgetItem(text)
                item.setTextAlignment(
                    QtCore.Qt.AlignmentFlag.AlignRight | QtCore.Qt.AlignmentFlag.AlignVCenter
                )
                if "error" in st:
                    item.setToolTip(st["error"])
                t.setItem(row, col, item)
        counts = self.class_counts()
        c = self.class_table
        c.setRowCount(len(counts))
        for row, (label, n) in enumerate(counts.items()):
            item = QtWidgets.QTableWidgetItem(self.taxonomy.display_name(label))
            pix = QtGui.QPixmap(12, 12)
            pix.fill(QtGui.QColor(self.taxonomy.colour(label)))
            item.setIcon(QtGui.QIcon(pix))
            item.setData(QtCore.Qt.ItemDataRole.UserRole, label)
            c.setItem(row, 0, item)
            num = QtWidgets.QTableWidgetItem(str(n))
            num.setTextAlignment(
                QtCore.Qt.AlignmentFlag.AlignRight | QtCore.Qt.AlignmentFlag.AlignVCenter
            )
            c.setItem(row, 1, num)
        errors = [st["error"] for st in self._files.values() if "error" in st]
        if not self._files:
            text = "No data yet: add session or CSV files."
        else:
            text = (
                f"{sum(counts.values())} spectra in {len(counts)} classes from "
                f"{len(self.paths())} file(s)."
            )
            if self.loading:
                text += " Reading…"
            if errors:
                text += " Unusable: " + " ".join(errors)
        self.summary.setText(text)
        self.summary.setStyleSheet("color: #c62828;" if errors else "")
