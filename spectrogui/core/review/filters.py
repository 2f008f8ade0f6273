"""Which trials the review's trial list shows: filters by class and by exit status."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from spectrogui.core.session.models import TRIAL_STATUSES, TrialInfo
from spectrogui.core.taxonomy.classes import Taxonomy

__all__ = ["TrialFilter", "label_choices", "status_choices"]


@dataclass(frozen=True)
class TrialFilter:
    """A trial passes when its label is one of ``labels`` and its status one of
    ``statuses``; None means "any". The label None stands for unlabelled trials."""

    labels: frozenset[str | None] | None = None
    statuses: frozenset[str] | None = None

    @classmethod
    def of(
        cls, labels: Iterable[str | None] | None = None, statuses: Iterable[str] | None = None
    ) -> TrialFilter:
        """Build from any iterables (None for "any")."""
        return cls(
            None if labels is None else frozenset(labels),
            None if statuses is None else frozenset(statuses),
        )

    def matches(self, trial: TrialInfo) -> bool:
        """Whether ``trial`` is shown."""
        if self.labels is not None and (trial.label or None) not in self.labels:
            return False
        if self.statuses is not None and trial.status not in self.statuses:
            return False
        return True

    def apply(self, trials: Iterable[TrialInfo]) -> list[TrialInfo]:
        """The trials that pass, in their order."""
        return [t for t in trials if self.matches(t)]


def label_choices(trials: Iterable[TrialInfo], taxonomy: Taxonomy) -> list[str | None]:
    """The distinct labels of ``trials`` (None for unlabelled), in taxonomy order."""
    labels = {t.label or None for t in trials}
    return sorted(labels, key=taxonomy.order_key)


def status_choices() -> tuple[str, ...]:
    """Every exit status a trial can have."""
    return TRIAL_STATUSES
