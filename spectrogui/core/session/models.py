"""Plain records read out of a session file."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "TrialInfo",
    "LabelEvent",
    "Exclusion",
    "Note",
    "SpectraTable",
    "RangeLabel",
    "TRIAL_STATUSES",
]

#: Exit statuses; ``interrupted`` is what a trial without a stop row reads as.
TRIAL_STATUSES = ("completed", "aborted", "failed", "interrupted")


@dataclass(frozen=True)
class TrialInfo:
    """One trial as the trial list shows it.

    ``label``/``object_id``/``rotation_deg`` are the current annotations (latest label event).
    ``counts`` maps stream name to the number of samples recorded in the trial.
    Times are ns on the session's monotonic clock; ``duration_s`` is None while running.
    """

    id: int
    label: str | None
    object_id: str | None
    rotation_deg: float | None
    status: str
    reason: str
    start_ns: int
    stop_ns: int | None
    started_at: float
    counts: dict[str, int] = field(default_factory=dict)
    excluded: bool = False
    plan_index: int | None = None
    source: str | None = None

    @property
    def duration_s(self) -> float | None:
        """Seconds from start to stop, None for a trial without a stop."""
        return None if self.stop_ns is None else (self.stop_ns - self.start_ns) / 1e9


@dataclass(frozen=True)
class LabelEvent:
    """One change of a trial's (or a sample range's) label, object id or rotation.

    ``start_ns``/``end_ns`` None: the whole trial. ``reverts`` is the id of the event this
    one undoes; ``active`` is False for an event that was itself reverted.
    """

    id: int
    trial_id: int
    field: str
    old: str | None
    new: str | None
    reason: str
    author: str
    at: float
    start_ns: int | None = None
    end_ns: int | None = None
    reverts: int | None = None
    active: bool = True


@dataclass(frozen=True)
class Exclusion:
    """One exclusion (``excluded`` True) or re-inclusion of a trial or sample range."""

    id: int
    trial_id: int
    start_ns: int | None
    end_ns: int | None
    excluded: bool
    reason: str
    author: str
    at: float
    reverts: int | None = None
    active: bool = True


@dataclass(frozen=True)
class Note:
    """A timestamped operator note, optionally attached to a trial and a moment in it."""

    id: int
    trial_id: int | None
    t_ns: int | None
    text: str
    author: str
    at: float


@dataclass(frozen=True)
class RangeLabel:
    """A label in force over ``[start_ns, end_ns]`` of a trial."""

    trial_id: int
    start_ns: int
    end_ns: int
    label: str | None
    event_id: int


@dataclass
class SpectraTable:
    """Spectra of one query, as arrays.

    ``counts``: float64 (n, n_pixels) raw counts; ``t_ns``: int64 (n,); ``ids``: row ids;
    ``trial_id``: int64 (n,), -1 outside trials; ``integration_ms``: (n,); ``scans``: (n,);
    ``phase``: list of str or None; ``excluded``: bool (n,) from the exclusion annotations.
    """

    ids: np.ndarray
    trial_id: np.ndarray
    t_ns: np.ndarray
    counts: np.ndarray
    integration_ms: np.ndarray
    scans: np.ndarray
    phase: list
    excluded: np.ndarray

    def __len__(self) -> int:
        return int(self.ids.size)
