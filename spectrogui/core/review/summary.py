"""What the review needs first when a session opens: its trials, streams and calibration."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from spectrogui.core.review.values import session_calibration
from spectrogui.core.session.models import TrialInfo
from spectrogui.core.session.store import Session
from spectrogui.core.spectra.calibration import Calibration

__all__ = ["SessionSummary", "summarize"]


@dataclass(frozen=True)
class SessionSummary:
    """The trial list and the session-wide facts the review shows around it."""

    path: str
    read_only: bool
    trials: list[TrialInfo]
    frame_streams: frozenset[str]
    calibration: Calibration | None
    calibration_note: str
    phase_names: list[str] = field(default_factory=list)
    meta: dict[str, Any] = field(default_factory=dict)


def summarize(session: Session) -> SessionSummary:
    """Read the summary of an open session (a handful of small queries)."""
    trials = session.trials()
    streams = session.streams()
    frame_streams = frozenset(n for n, s in streams.items() if s["kind"] == "frame")
    calibration, note = session_calibration(session.calibration())
    names: dict[str, None] = {}
    for t in trials:
        for name, _t_ns in session.phases(t.id):
            names.setdefault(name, None)
    return SessionSummary(
        str(session.path),
        session.read_only,
        trials,
        frame_streams,
        calibration,
        note,
        list(names),
        session.meta,
    )
