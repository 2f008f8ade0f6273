"""What the recorder reports: :class:`RecordingStats` for the status bar, and the sliding
window its commit-latency percentiles come from."""

from __future__ import annotations

import threading
from collections import deque
from dataclasses import dataclass

import numpy as np

__all__ = ["RecordingStats", "Window"]


@dataclass(frozen=True)
class RecordingStats:
    """A snapshot of the recorder for the status bar.

    ``queue_depth``: samples received but not yet committed (waiting in memory).
    ``received`` / ``committed`` / ``decimated``: per-stream sample counts since
    :meth:`Recorder.start` (decimated: camera frames skipped by the frame rate on purpose).
    ``commit_p50_ms`` / ``commit_p99_ms``: duration of one commit transaction (inserts plus
    commit) over the last 1024 commits, NaN before the first. ``bytes_written``: size of the
    session file (database plus WAL) in bytes; ``mb_per_s``: its growth in MB/s (10^6 bytes)
    over the last two seconds or so. ``trial_id``: the open trial once written (None between
    trials). ``last_error``: the most recent write failure (kept after recovery),
    ``failing``: True while writes are failing and samples pile up in memory.
    ``disk_warning``: one line naming the disk when it is nearly full (recording goes on),
    else "". ``disk_full``: one line naming the disk once it is full and recording into the
    file stopped (what was committed is kept), else "". ``dropped``: samples per stream not
    written because the disk was full.
    """

    running: bool
    queue_depth: int
    received: dict[str, int]
    committed: dict[str, int]
    decimated: dict[str, int]
    commits: int
    commit_p50_ms: float
    commit_p99_ms: float
    bytes_written: int
    mb_per_s: float
    trial_id: int | None
    phase: str | None
    last_error: str | None
    failing: bool
    disk_warning: str = ""
    disk_full: str = ""
    dropped: dict[str, int] | None = None


class Window:
    """The last ``size`` values (thread-safe) for percentiles."""

    def __init__(self, size: int = 1024) -> None:
        self._values: deque[float] = deque(maxlen=size)
        self._lock = threading.Lock()

    def add(self, value: float) -> None:
        with self._lock:
            self._values.append(value)

    def percentiles(self) -> tuple[float, float]:
        with self._lock:
            vals = np.fromiter(self._values, float, len(self._values))
        if vals.size == 0:
            return float("nan"), float("nan")
        p50, p99 = np.percentile(vals, [50, 99])
        return float(p50), float(p99)
