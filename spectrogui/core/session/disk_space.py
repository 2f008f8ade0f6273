"""Free space where a session is recorded: warn before the disk fills, stop before it does.

:class:`FreeSpaceMonitor` reads ``statvfs`` of the session's folder (cheap; the recorder asks
about twice a second) and says, in one line naming the disk (its mount point and type), when
space runs low (``"low"``: minutes left at the current rate, or under ``warn_bytes``) and
when it is about to run out (``"full"``: under a reserve kept so the trial's stop and the
final checkpoint can still be written). Recording into the file stops at ``"full"``; what is
committed stays in the file.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from spectrogui.core.session.file_access import filesystem_type

__all__ = ["DiskState", "FreeSpaceMonitor", "SpaceReserve", "disk_name"]

#: Bytes kept free on the disk for the last writes of a recording (the trial's stop row,
#: the events saying what happened) once the disk is full.
RESERVE_BYTES = 256 * 1024


def _mount_point(path: Path) -> Path:
    p = Path(os.path.realpath(path))
    while not p.exists() and p != p.parent:
        p = p.parent
    try:
        dev = p.stat().st_dev
    except OSError:
        return p
    while p != p.parent:
        try:
            if p.parent.stat().st_dev != dev:
                break
        except OSError:
            break
        p = p.parent
    return p


def disk_name(path: str | os.PathLike) -> str:
    """``"the disk at /mnt/usb (vfat)"`` for the filesystem holding ``path``."""
    mount = _mount_point(Path(path).parent if not Path(path).is_dir() else Path(path))
    fstype = filesystem_type(mount)
    return f"the disk at {mount}" + (f" ({fstype})" if fstype else "")


@dataclass(frozen=True)
class DiskState:
    """``level``: ``"ok"``, ``"low"`` or ``"full"``; ``free_bytes``; ``message``: one line
    for the user (empty when ok)."""

    level: str
    free_bytes: int
    message: str = ""


class FreeSpaceMonitor:
    """Watches the free space of the filesystem holding ``path`` (a session file).

    ``warn_bytes``: warn below this much free space (default 500 MB) or when less than
    ``warn_seconds`` of recording at the current rate is left. ``reserve_bytes``: "full"
    below this (default: 3 s of recording at the current rate, at least 256 kB and at most a
    quarter of the filesystem), room for the stop row and the last checkpoint.
    ``rate_window_s``: the fill rate is measured over at least this long. Free space drops
    in steps (a checkpoint writes megabytes at once), so a step seen a few ms after the last
    look is not a disk filling at hundreds of MB/s, whose reserve would call it full.
    ``clock``: seconds, ``time.monotonic`` by default.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        *,
        warn_bytes: int = 500_000_000,
        warn_seconds: float = 300.0,
        reserve_bytes: int | None = None,
        rate_window_s: float = 1.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.path = Path(path)
        self.folder = self.path.parent if str(self.path.parent) else Path(".")
        self.warn_bytes = int(warn_bytes)
        self.warn_seconds = float(warn_seconds)
        self.reserve_bytes = reserve_bytes
        self.rate_window_s = float(rate_window_s)
        self._clock = clock
        self.disk = disk_name(self.path)
        self._since: tuple[float, int] | None = None  # (time, free) the rate is measured from
        self._rate = 0.0  # bytes/s the disk fills at (smoothed)

    def _statvfs(self) -> tuple[int, int]:
        st = os.statvfs(self.folder)
        return st.f_bavail * st.f_frsize, st.f_blocks * st.f_frsize

    def check(self) -> DiskState:
        """The state now (never raises: an unreadable filesystem counts as ok)."""
        try:
            free, total = self._statvfs()
        except OSError:
            return DiskState("ok", -1)
        now = self._clock()
        if self._since is None:
            self._since = (now, free)
        elif now - self._since[0] >= self.rate_window_s:
            used = max(0, self._since[1] - free) / (now - self._since[0])
            self._rate = used if self._rate == 0 else 0.7 * self._rate + 0.3 * used
            self._since = (now, free)
        reserve = self.reserve_bytes
        if reserve is None:
            reserve = int(min(max(256_000, 3 * self._rate), total / 4))
        free_mb = free / 1e6
        if free <= reserve:
            return DiskState(
                "full",
                free,
                f"{self.disk} is full ({free_mb:.1f} MB free): recording into "
                f"{self.path.name} stopped; everything committed is kept.",
            )
        seconds_left = (free - reserve) / self._rate if self._rate > 0 else float("inf")
        if free < self.warn_bytes or seconds_left < self.warn_seconds:
            left = (
                f", about {seconds_left / 60:.0f} min of recording left"
                if seconds_left < 36000
                else ""
            )
            return DiskState(
                "low",
                free,
                f"{self.disk} is nearly full ({free_mb:.0f} MB free{left}): free some space "
                "or record elsewhere.",
            )
        return DiskState("ok", free)


class SpaceReserve:
    """A file of ``RESERVE_BYTES`` beside the session, deleted when the disk is full so the
    last small writes (the trial's stop, an event) still fit.

    Named ``.NAME.PID.partial`` so a killed run's reserve is cleaned up like any leftover
    (:mod:`spectrogui.leftovers`). Creating it never fails the recording.
    """

    def __init__(self, session_path: str | os.PathLike) -> None:
        p = Path(session_path)
        self.path = p.with_name(f".{p.name}.{os.getpid()}.partial")
        try:
            with open(self.path, "wb") as fh:
                fh.write(b"\0" * RESERVE_BYTES)
                fh.flush()
                os.fsync(fh.fileno())
        except OSError:
            self.release()

    def release(self) -> None:
        """Delete the reserve (idempotent)."""
        try:
            self.path.unlink()
        except OSError:
            pass
