"""Qt-free logic of the session review: timelines, filters, class statistics, annotation
rows and following a live recording. The widgets in :mod:`spectrogui.ui.review` only show
what these compute."""

from spectrogui.core.review.classes import (
    ClassOverview,
    ClassSpectrum,
    class_overview,
    mean_and_spread,
)
from spectrogui.core.review.filters import TrialFilter, label_choices, status_choices
from spectrogui.core.review.follow import PollResult, SessionFollower
from spectrogui.core.review.history import (
    HistoryRow,
    exclusion_rows,
    format_span,
    label_rows,
    note_rows,
)
from spectrogui.core.review.summary import SessionSummary, summarize
from spectrogui.core.review.timeline import (
    Band,
    Waterfall,
    count_in_range,
    excluded_intervals,
    nearest_index,
    nearest_indices,
    phase_bands,
    step_index,
    to_seconds,
    waterfall,
)
from spectrogui.core.review.trial_data import CAMERA_STREAMS, SPECTRUM_STREAM, TrialData, load_trial
from spectrogui.core.review.values import (
    RAW,
    REFLECTANCE,
    DisplayValues,
    display_values,
    session_calibration,
    value_label,
)

__all__ = [
    "ClassOverview",
    "ClassSpectrum",
    "class_overview",
    "mean_and_spread",
    "TrialFilter",
    "label_choices",
    "status_choices",
    "PollResult",
    "SessionFollower",
    "HistoryRow",
    "exclusion_rows",
    "format_span",
    "label_rows",
    "note_rows",
    "SessionSummary",
    "summarize",
    "Band",
    "Waterfall",
    "count_in_range",
    "excluded_intervals",
    "nearest_index",
    "nearest_indices",
    "phase_bands",
    "step_index",
    "to_seconds",
    "waterfall",
    "CAMERA_STREAMS",
    "SPECTRUM_STREAM",
    "TrialData",
    "load_trial",
    "RAW",
    "REFLECTANCE",
    "DisplayValues",
    "display_values",
    "session_calibration",
    "value_label",
]
