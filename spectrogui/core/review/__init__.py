"""Qt-free logic of the session review: timelines, filters, class statistics, annotation
rows and following a live recording. The widgets in :mod:`spectrogui.ui.review` only show
what these compute."""

from .classes import ClassOverview, ClassSpectrum, class_overview, mean_and_spread
from .filters import TrialFilter, label_choices, status_choices
from .follow import PollResult, SessionFollower
from .history import HistoryRow, exclusion_rows, format_span, label_rows, note_rows
from .summary import SessionSummary, summarize
from .timeline import (Band, Waterfall, count_in_range, excluded_intervals, nearest_index,
                       nearest_indices, phase_bands, step_index, to_seconds, waterfall)
from .trial_data import CAMERA_STREAMS, SPECTRUM_STREAM, TrialData, load_trial
from .values import RAW, REFLECTANCE, DisplayValues, display_values, session_calibration, \
    value_label

__all__ = [
    "ClassOverview", "ClassSpectrum", "class_overview", "mean_and_spread",
    "TrialFilter", "label_choices", "status_choices",
    "PollResult", "SessionFollower",
    "HistoryRow", "exclusion_rows", "format_span", "label_rows", "note_rows",
    "SessionSummary", "summarize",
    "Band", "Waterfall", "count_in_range", "excluded_intervals", "nearest_index",
    "nearest_indices", "phase_bands", "step_index", "to_seconds", "waterfall",
    "CAMERA_STREAMS", "SPECTRUM_STREAM", "TrialData", "load_trial",
    "RAW", "REFLECTANCE", "DisplayValues", "display_values", "session_calibration",
    "value_label",
]
