"""Shared by the bench scripts: summaries of latency samples."""

from __future__ import annotations

import statistics

__all__ = ["summary_ms"]


def summary_ms(values: list[float]) -> dict[str, float]:
    """``{"median_ms", "p90_ms", "max_ms"}`` of ``values`` (milliseconds)."""
    v = sorted(values)
    return {
        "median_ms": statistics.median(v),
        "p90_ms": v[min(len(v) - 1, int(0.9 * len(v)))],
        "max_ms": v[-1],
    }
