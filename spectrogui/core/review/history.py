"""Rows of the review's annotation lists: label history, exclusions and notes, as text.

Each row keeps its event id so the list can revert it, and ``active`` so a reverted event
can be shown struck through.
"""

from __future__ import annotations

import time
from collections.abc import Iterable
from dataclasses import dataclass

from spectrogui.core.session.models import Exclusion, LabelEvent, Note
from spectrogui.core.taxonomy.classes import Taxonomy

__all__ = ["HistoryRow", "format_when", "format_span", "label_rows", "exclusion_rows", "note_rows"]


@dataclass(frozen=True)
class HistoryRow:
    """One line of an annotation list."""

    event_id: int
    when: str
    author: str
    change: str
    reason: str
    active: bool = True
    is_revert: bool = False


def format_when(at: float) -> str:
    """Unix seconds as local ``"2024-05-01 14:03:22"``."""
    return time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(at))


def format_span(start_ns: int | None, end_ns: int | None, origin_ns: int) -> str:
    """A sample range as ``"1.20-2.35 s"`` from the trial start, or ``"whole trial"``."""
    if start_ns is None or end_ns is None:
        return "whole trial"
    return f"{(start_ns - origin_ns) / 1e9:.2f}\u2013{(end_ns - origin_ns) / 1e9:.2f} s"


def _value(field: str, value: str | None, taxonomy: Taxonomy) -> str:
    if field == "label":
        return taxonomy.display_name(value)
    if value is None:
        return "none"
    if field == "rotation_deg":
        try:
            return f"{float(value):g}\u00b0"
        except ValueError:
            return value
    return value


def label_rows(
    events: Iterable[LabelEvent], taxonomy: Taxonomy, origin_ns: int
) -> list[HistoryRow]:
    """The label history of a trial, one row per event, oldest first."""
    rows = []
    for e in events:
        prefix = {"label": "", "object_id": "object: ", "rotation_deg": "rotation: "}.get(
            e.field, f"{e.field}: "
        )
        change = (
            f"{prefix}{_value(e.field, e.old, taxonomy)} \u2192 {_value(e.field, e.new, taxonomy)}"
        )
        if e.start_ns is not None:
            change += f" ({format_span(e.start_ns, e.end_ns, origin_ns)})"
        if e.reverts is not None:
            change += f" (reverts #{e.reverts})"
        rows.append(
            HistoryRow(
                e.id, format_when(e.at), e.author, change, e.reason, e.active, e.reverts is not None
            )
        )
    return rows


def exclusion_rows(exclusions: Iterable[Exclusion], origin_ns: int) -> list[HistoryRow]:
    """The exclusion events of a trial, one row each, oldest first."""
    rows = []
    for e in exclusions:
        verb = "excluded" if e.excluded else "included again"
        change = f"{verb} {format_span(e.start_ns, e.end_ns, origin_ns)}"
        if e.reverts is not None:
            change += f" (reverts #{e.reverts})"
        rows.append(
            HistoryRow(
                e.id, format_when(e.at), e.author, change, e.reason, e.active, e.reverts is not None
            )
        )
    return rows


def note_rows(notes: Iterable[Note], origin_ns: int) -> list[HistoryRow]:
    """Notes as rows: ``change`` is the note, ``reason`` where it points (a time or the
    trial)."""
    rows = []
    for n in notes:
        where = "trial" if n.t_ns is None else f"at {(n.t_ns - origin_ns) / 1e9:.2f} s"
        rows.append(HistoryRow(n.id, format_when(n.at), n.author, n.text, where))
    return rows
