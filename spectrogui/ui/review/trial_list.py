"""The trial list: a table of every trial of the session, filtered by class and status.

Rows are updated in place when a live session grows, so the selection survives refreshes.
"""

from __future__ import annotations

from PySide6 import QtCore, QtGui, QtWidgets

from spectrogui.core.review import TrialFilter, label_choices, status_choices
from spectrogui.core.session import TrialInfo
from spectrogui.core.taxonomy.classes import Taxonomy

__all__ = ["TrialTableModel", "TrialFilterProxy", "TrialListPanel"]

_ANY = "__any__"
_UNLABELLED = "__unlabelled__"
SORT_ROLE = QtCore.Qt.ItemDataRole.UserRole
TRIAL_ID_ROLE = QtCore.Qt.ItemDataRole.UserRole + 1


def _swatch(colour: str) -> QtGui.QIcon:
    pix = QtGui.QPixmap(12, 12)
    pix.fill(QtGui.QColor(colour))
    return QtGui.QIcon(pix)


class TrialTableModel(QtCore.QAbstractTableModel):
    """Trials as rows: id, label, status, spectra, frames, robot samples, duration."""

    COLUMNS = ("ID", "Label", "Status", "Spectra", "Frames", "Robot", "Duration")

    def __init__(self, taxonomy: Taxonomy, parent: QtCore.QObject | None = None) -> None:
        super().__init__(parent)
        self.taxonomy = taxonomy
        self._trials: list[TrialInfo] = []
        self._rows: dict[int, int] = {}
        self._icons: dict[str, QtGui.QIcon] = {}
        self.frame_streams: set[str] = {"scene", "endoscope"}

    # -- content -----------------------------------------------------------------------------
    def set_trials(self, trials: list[TrialInfo]) -> None:
        """Show ``trials``: changed rows are updated, new ones appended, gone ones removed."""
        new_ids = [t.id for t in trials]
        if [t.id for t in self._trials] != new_ids[: len(self._trials)]:
            self.beginResetModel()
            self._trials = list(trials)
            self._rows = {t.id: i for i, t in enumerate(self._trials)}
            self.endResetModel()
            return
        for i, t in enumerate(trials[: len(self._trials)]):
            if self._trials[i] != t:
                self._trials[i] = t
                self.dataChanged.emit(self.index(i, 0), self.index(i, len(self.COLUMNS) - 1))
        extra = trials[len(self._trials) :]
        if extra:
            first = len(self._trials)
            self.beginInsertRows(QtCore.QModelIndex(), first, first + len(extra) - 1)
            self._trials.extend(extra)
            for i, t in enumerate(extra, start=first):
                self._rows[t.id] = i
            self.endInsertRows()

    @property
    def trials(self) -> list[TrialInfo]:
        """Every trial held (unfiltered)."""
        return list(self._trials)

    def trial_at(self, row: int) -> TrialInfo:
        """The trial of a model row."""
        return self._trials[row]

    def row_of(self, trial_id: int) -> int | None:
        """The model row of a trial id, or None."""
        return self._rows.get(trial_id)

    # -- Qt model API --------------------------------------------------------------------------
    def rowCount(self, parent=QtCore.QModelIndex()) -> int:  # noqa: N802 (Qt API)
        return 0 if parent.isValid() else len(self._trials)

    def columnCount(self, parent=QtCore.QModelIndex()) -> int:  # noqa: N802 (Qt API)
        return 0 if parent.isValid() else len(self.COLUMNS)

    def headerData(self, section, orientation, role=QtCore.Qt.ItemDataRole.DisplayRole):  # noqa: N802
        if (
            orientation == QtCore.Qt.Orientation.Horizontal
            and role == QtCore.Qt.ItemDataRole.DisplayRole
        ):
            return self.COLUMNS[section]
        return None

    def _counts(self, t: TrialInfo) -> tuple[int, int, int]:
        spectra = sum(n for s, n in t.counts.items() if s == "spectrometer")
        frames = sum(n for s, n in t.counts.items() if s in self.frame_streams)
        robot = t.counts.get("gripper", 0) + t.counts.get("arm", 0)
        return spectra, frames, robot

    def data(self, index, role=QtCore.Qt.ItemDataRole.DisplayRole):
        if not index.isValid():
            return None
        t = self._trials[index.row()]
        col = index.column()
        R = QtCore.Qt.ItemDataRole
        spectra, frames, robot = self._counts(t)
        if role == R.DisplayRole:
            if col == 0:
                return str(t.id)
            if col == 1:
                return self.taxonomy.display_name(t.label)
            if col == 2:
                return t.status + (" \u00b7 excluded" if t.excluded else "")
            if col in (3, 4, 5):
                return str((spectra, frames, robot)[col - 3])
            if col == 6:
                return "\u2014" if t.duration_s is None else f"{t.duration_s:.1f} s"
        elif role == SORT_ROLE:
            return (
                t.id,
                self.taxonomy.order_key(t.label)[0],
                t.status,
                spectra,
                frames,
                robot,
                -1.0 if t.duration_s is None else t.duration_s,
            )[col]
        elif role == TRIAL_ID_ROLE:
            return t.id
        elif role == R.DecorationRole and col == 1:
            colour = self.taxonomy.colour(t.label)
            if colour not in self._icons:
                self._icons[colour] = _swatch(colour)
            return self._icons[colour]
        elif role == R.ForegroundRole and t.excluded:
            return QtGui.QBrush(QtGui.QColor("#999999"))
        elif role == R.TextAlignmentRole and col in (0, 3, 4, 5, 6):
            return int(QtCore.Qt.AlignmentFlag.AlignRight | QtCore.Qt.AlignmentFlag.AlignVCenter)
        elif role == R.ToolTipRole:
            extra = f"\n{t.reason}" if t.reason else ""
            counts = ", ".join(f"{s}: {n}" for s, n in sorted(t.counts.items())) or "no samples"
            return (
                f"Trial {t.id}: {self.taxonomy.display_name(t.label)} ({t.label or '-'})"
                f"\nobject {t.object_id or '-'}, rotation "
                f"{'-' if t.rotation_deg is None else f'{t.rotation_deg:g}°'}"
                f"\n{counts}{extra}"
            )
        return None


class TrialFilterProxy(QtCore.QSortFilterProxyModel):
    """Hides trials a :class:`~spectrogui.core.review.TrialFilter` rejects; sorts by id."""

    def __init__(self, parent: QtCore.QObject | None = None) -> None:
        super().__init__(parent)
        self._filter = TrialFilter()
        self.setSortRole(SORT_ROLE)

    @property
    def trial_filter(self) -> TrialFilter:
        """The filter in force."""
        return self._filter

    def set_filter(self, flt: TrialFilter) -> None:
        """Apply ``flt``."""
        if hasattr(self, "beginFilterChange"):  # Qt >= 6.9
            self.beginFilterChange()
            self._filter = flt
            self.endFilterChange(QtCore.QSortFilterProxyModel.Direction.Rows)
        else:  # pragma: no cover - older Qt
            self._filter = flt
            self.invalidateFilter()

    def filterAcceptsRow(self, row, parent) -> bool:  # noqa: N802 (Qt API)
        model = self.sourceModel()
        return self._filter.matches(model.trial_at(row))


class TrialListPanel(QtWidgets.QWidget):
    """Filters above a multi-selection table of trials, and the relabel button.

    ``currentTrialChanged(id)`` when the current row moves to another trial (-1: none);
    ``selectionChanged()`` when the selected set changes; ``relabelRequested()`` from the
    button or Ctrl+L.
    """

    currentTrialChanged = QtCore.Signal(int)
    selectionChanged = QtCore.Signal()
    relabelRequested = QtCore.Signal()
    excludeTrialRequested = QtCore.Signal()

    def __init__(self, taxonomy: Taxonomy, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.taxonomy = taxonomy
        self.model = TrialTableModel(taxonomy, self)
        self.proxy = TrialFilterProxy(self)
        self.proxy.setSourceModel(self.model)
        self._current_id = -1

        self.class_combo = QtWidgets.QComboBox()
        self.class_combo.setObjectName("classFilter")
        self.class_combo.addItem("All classes", _ANY)
        self.class_combo.setMinimumContentsLength(14)
        self.class_combo.setSizeAdjustPolicy(
            QtWidgets.QComboBox.SizeAdjustPolicy.AdjustToMinimumContentsLengthWithIcon
        )
        self.status_combo = QtWidgets.QComboBox()
        self.status_combo.setObjectName("statusFilter")
        self.status_combo.addItem("All statuses", _ANY)
        for status in status_choices():
            self.status_combo.addItem(status, status)
        self.shown_label = QtWidgets.QLabel("")
        self.shown_label.setObjectName("trialCount")

        self.table = QtWidgets.QTableView()
        self.table.setObjectName("trialTable")
        self.table.setModel(self.proxy)
        self.table.setSelectionBehavior(QtWidgets.QAbstractItemView.SelectionBehavior.SelectRows)
        self.table.setSelectionMode(QtWidgets.QAbstractItemView.SelectionMode.ExtendedSelection)
        self.table.setSortingEnabled(True)
        self.table.sortByColumn(0, QtCore.Qt.SortOrder.AscendingOrder)
        self.table.verticalHeader().hide()
        self.table.verticalHeader().setDefaultSectionSize(22)
        self.table.setAlternatingRowColors(True)
        self.table.setWordWrap(False)
        header = self.table.horizontalHeader()
        header.setStretchLastSection(False)
        header.setSectionResizeMode(1, QtWidgets.QHeaderView.ResizeMode.Stretch)
        for col, width in ((0, 38), (2, 84), (3, 58), (4, 54), (5, 50), (6, 62)):
            self.table.setColumnWidth(col, width)

        self.relabel_button = QtWidgets.QPushButton("Relabel\u2026")
        self.relabel_button.setObjectName("relabelButton")
        self.relabel_button.setToolTip("Change the label of the selected trials (Ctrl+L)")
        self.exclude_button = QtWidgets.QPushButton("Exclude trial\u2026")
        self.exclude_button.setToolTip("Exclude the whole current trial from training")
        self.relabel_button.setEnabled(False)
        self.exclude_button.setEnabled(False)

        filters = QtWidgets.QHBoxLayout()
        filters.addWidget(self.class_combo, 2)
        filters.addWidget(self.status_combo, 1)
        buttons = QtWidgets.QHBoxLayout()
        buttons.addWidget(self.shown_label, 1)
        buttons.addWidget(self.exclude_button)
        buttons.addWidget(self.relabel_button)
        layout = QtWidgets.QVBoxLayout(self)
        layout.setContentsMargins(4, 4, 4, 4)
        layout.addLayout(filters)
        layout.addWidget(self.table, 1)
        layout.addLayout(buttons)

        self.class_combo.currentIndexChanged.connect(self._apply_filter)
        self.status_combo.currentIndexChanged.connect(self._apply_filter)
        self.table.selectionModel().currentRowChanged.connect(self._current_changed)
        self.table.selectionModel().selectionChanged.connect(self._selection_changed)
        self.relabel_button.clicked.connect(self.relabelRequested)
        self.exclude_button.clicked.connect(self.excludeTrialRequested)
        self.table.doubleClicked.connect(lambda _i: self.relabelRequested.emit())
        self.proxy.rowsInserted.connect(self._update_count)
        self.proxy.modelReset.connect(self._update_count)
        self.proxy.layoutChanged.connect(self._update_count)

    # -- content -----------------------------------------------------------------------------
    def set_trials(self, trials: list[TrialInfo]) -> None:
        """Show ``trials`` (keeps selection and filters), and offer their labels as filters."""
        self.model.set_trials(trials)
        self._refresh_class_choices(trials)
        self._update_count()

    def set_frame_streams(self, streams: set[str]) -> None:
        """Streams counted in the Frames column."""
        self.model.frame_streams = set(streams)

    def _refresh_class_choices(self, trials: list[TrialInfo]) -> None:
        wanted = [
            (_UNLABELLED if lab is None else lab) for lab in label_choices(trials, self.taxonomy)
        ]
        have = [self.class_combo.itemData(i) for i in range(1, self.class_combo.count())]
        if wanted == have:
            return
        current = self.class_combo.currentData()
        blocked = self.class_combo.blockSignals(True)
        while self.class_combo.count() > 1:
            self.class_combo.removeItem(1)
        for value in wanted:
            label = None if value == _UNLABELLED else value
            self.class_combo.addItem(
                _swatch(self.taxonomy.colour(label)), self.taxonomy.display_name(label), value
            )
        idx = self.class_combo.findData(current)
        self.class_combo.setCurrentIndex(max(idx, 0))
        self.class_combo.blockSignals(blocked)
        if idx < 0:
            self._apply_filter()

    def _apply_filter(self) -> None:
        cls = self.class_combo.currentData()
        status = self.status_combo.currentData()
        labels = None if cls in (None, _ANY) else [None if cls == _UNLABELLED else cls]
        statuses = None if status in (None, _ANY) else [status]
        self.proxy.set_filter(TrialFilter.of(labels, statuses))
        self._update_count()
        if self.current_trial_id() is None and self.proxy.rowCount() > 0:
            self.select_trial(self.proxy.data(self.proxy.index(0, 0), TRIAL_ID_ROLE))

    def _update_count(self, *_args) -> None:
        shown, total = self.proxy.rowCount(), self.model.rowCount()
        noun = "trial" if total == 1 else "trials"
        self.shown_label.setText(
            f"{total} {noun}" if shown == total else f"{shown} of {total} {noun}"
        )

    # -- selection ---------------------------------------------------------------------------
    def visible_trial_ids(self) -> list[int]:
        """Ids of the rows shown, top to bottom."""
        return [
            self.proxy.data(self.proxy.index(r, 0), TRIAL_ID_ROLE)
            for r in range(self.proxy.rowCount())
        ]

    def selected_trial_ids(self) -> list[int]:
        """Ids of the selected (visible) rows, in id order."""
        rows = self.table.selectionModel().selectedRows()
        return sorted(self.proxy.data(i, TRIAL_ID_ROLE) for i in rows)

    def current_trial_id(self) -> int | None:
        """Id of the current row (shown in the trial view), or None."""
        idx = self.table.selectionModel().currentIndex()
        if not idx.isValid():
            return None
        return self.proxy.data(idx.siblingAtColumn(0), TRIAL_ID_ROLE)

    def select_trial(self, trial_id: int) -> None:
        """Make ``trial_id`` the current and only selected row (if it is shown)."""
        row = self.model.row_of(trial_id)
        if row is None:
            return
        idx = self.proxy.mapFromSource(self.model.index(row, 0))
        if not idx.isValid():
            return
        self.table.selectionModel().setCurrentIndex(
            idx,
            QtCore.QItemSelectionModel.SelectionFlag.ClearAndSelect
            | QtCore.QItemSelectionModel.SelectionFlag.Rows,
        )
        self.table.scrollTo(idx)

    def _current_changed(self, current, _previous) -> None:
        tid = self.current_trial_id() if current.isValid() else None
        tid = -1 if tid is None else tid
        self.exclude_button.setEnabled(tid >= 0 and self._writable)
        if tid != self._current_id:
            self._current_id = tid
            self.currentTrialChanged.emit(tid)

    def _selection_changed(self, *_args) -> None:
        self.relabel_button.setEnabled(bool(self.selected_trial_ids()) and self._writable)
        self.selectionChanged.emit()

    _writable = True

    def set_writable(self, writable: bool) -> None:
        """Disable annotation buttons for a read-only session."""
        self._writable = writable
        self._selection_changed()
        self.exclude_button.setEnabled(writable and self.current_trial_id() is not None)
