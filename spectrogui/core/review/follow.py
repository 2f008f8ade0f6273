"""Following a session that another process is still recording into.

A :class:`SessionFollower` lives on the review's worker thread. Each :meth:`~SessionFollower.poll`
reads the trial list (one grouped count query) and reports what changed since the last poll:
new or changed trials, and whether the trial on screen grew or was annotated, so the view
re-reads only that trial, and then only its new spectra (``spectra(since_id=...)``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from spectrogui.core.session.models import TrialInfo
from spectrogui.core.session.store import Session

__all__ = ["PollResult", "SessionFollower"]


@dataclass(frozen=True)
class PollResult:
    """What a poll found: ``trials`` is the full list when anything in it changed (else
    None); ``changed_ids`` the trials that are new or differ; ``open_trial_changed`` whether
    the trial on screen has new samples or annotations."""

    trials: list[TrialInfo] | None
    changed_ids: frozenset[int] = field(default_factory=frozenset)
    open_trial_changed: bool = False


class SessionFollower:
    """Remembers the last trial list and the open trial's annotation counts."""

    def __init__(self) -> None:
        self._trials: dict[int, TrialInfo] = {}
        self._open_key: tuple | None = None
        self._open_id: int | None = None

    def reset(self, trials: list[TrialInfo]) -> None:
        """Start from ``trials`` (the list just shown)."""
        self._trials = {t.id: t for t in trials}

    def watch(self, trial_id: int | None, annotations_key: tuple | None) -> None:
        """The trial on screen and its ``(n exclusions, n label events, n notes)``."""
        self._open_id = trial_id
        self._open_key = annotations_key

    def poll(self, session: Session) -> PollResult:
        """Look for changes; cheap when nothing happened."""
        trials = session.trials()
        changed = frozenset(t.id for t in trials if self._trials.get(t.id) != t)
        gone = set(self._trials) - {t.id for t in trials}
        self._trials = {t.id: t for t in trials}
        open_changed = self._open_id in changed
        if self._open_id is not None and not open_changed and self._open_id in self._trials:
            key = (
                len(session.exclusions(self._open_id)),
                len(session.label_history(self._open_id)),
                len(session.notes(self._open_id)),
            )
            open_changed = key != self._open_key
        if open_changed and self._open_id is not None:
            self._open_key = None  # until the view reports the reloaded trial
        return PollResult(trials if (changed or gone) else None, changed, open_changed)
