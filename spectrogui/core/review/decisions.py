"""Adaptive grasps reviewed: per class, when the live filter decided and how far the fingers
still were from the object.

:func:`decision_overview` reads each adaptive trial's attributes (written by the grasp
sequence) and its gripper states: the decision time from the start of CLOSE, the finger
opening at the decision, and the distance still to close at the decision (opening at
decision minus the opening where the fingers met the object).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from spectrogui.core.session.store import Session

__all__ = ["ClassDecisions", "decision_overview"]

_CONTACT_CLOSING = 2  # ObjectDetection.CONTACT_CLOSING


@dataclass(frozen=True)
class ClassDecisions:
    """One class (the trial's label) over its adaptive trials: ``trials``, ``decided``
    (before contact), ``right`` (decided its own label), medians of ``time_s`` (s after
    CLOSE began), ``opening_mm`` and ``distance_mm`` (still to close) at the decision, and
    the ``grip_force_n`` values applied."""

    label: str
    trials: int
    decided: int
    right: int
    time_s: float
    opening_mm: float
    distance_mm: float
    grip_force_n: tuple[float, ...]


def decision_overview(session: Session) -> list[ClassDecisions]:
    """:class:`ClassDecisions` per label of the adaptive trials of ``session`` (empty when
    it has none), in label order."""
    from spectrogui.core.session.importers import trial_attributes

    attrs = trial_attributes(session)
    rows: dict[str, list[tuple[dict, float]]] = {}
    for t in session.trials():
        a = attrs.get(t.id, {})
        if not a.get("adaptive"):
            continue
        g = session.gripper_states(t.id)
        held = np.flatnonzero(g["object"] == _CONTACT_CLOSING)
        contact = float(g["position_mm"][held[0]]) if held.size else float("nan")
        rows.setdefault(t.label or "", []).append((a, contact))
    out = []
    for label in sorted(rows):
        trials = rows[label]
        before = [(a, c) for a, c in trials if a.get("decided_before_contact")]

        def med(values):
            v = [x for x in values if x is not None and np.isfinite(x)]
            return float(np.median(v)) if v else float("nan")

        out.append(
            ClassDecisions(
                label=label,
                trials=len(trials),
                decided=len(before),
                right=sum(a.get("decided_class") == label for a, _ in before),
                time_s=med([a.get("decision_time_s") for a, _ in before]),
                opening_mm=med([a.get("decision_opening_mm") for a, _ in before]),
                distance_mm=med([a["decision_opening_mm"] - c for a, c in before]),
                grip_force_n=tuple(sorted({float(a.get("grip_force_n", 0)) for a, _ in trials})),
            )
        )
    return out
