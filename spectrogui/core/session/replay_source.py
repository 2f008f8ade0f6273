"""What a replay plays: a session's streams read into plain arrays.

:func:`read_replay_source` reads one session file (read-only) into a :class:`ReplaySource`
of NumPy arrays and a frame decoder, which the composition root hands to the replay
devices (``spectrogui.devices.replay``), so the devices stay free of the session format.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from spectrogui.core.session.errors import SessionError
from spectrogui.core.session.store import Session

__all__ = ["ReplaySource", "ReplayFrameSource", "read_replay_source"]


@dataclass
class ReplayFrameSource:
    """One camera's recorded frames: ``t_ns`` (n,), ``ids`` (n,) frame row ids,
    ``size`` (width, height); ``image(i)`` decodes frame ``i`` (RGB uint8)."""

    t_ns: np.ndarray
    ids: np.ndarray
    size: tuple[int, int]
    image: Callable[[int], np.ndarray]


@dataclass
class ReplaySource:
    """A session's streams as arrays (all times ns on the recording's clock).

    ``spectra``: ``t_ns`` (when taken: the device's time where recorded, else arrival),
    ``counts`` (n, n_pixels), ``integration_ms``, ``scans``, ``seq``; ``wavelengths`` nm.
    ``frames``: ``{"scene"|"endoscope": ReplayFrameSource}``; ``gripper`` / ``arm``: the
    state columns (None when not recorded). ``trial_starts_ns``: every trial's start.
    ``identities``: recorded device identities by stream. ``calibration``: the session's
    latest calibration dict (None without). ``session`` stays open for frame decoding;
    :meth:`close` closes it.
    """

    path: Path
    spectra: dict[str, np.ndarray]
    wavelengths: np.ndarray
    frames: dict[str, ReplayFrameSource] = field(default_factory=dict)
    gripper: dict[str, np.ndarray] | None = None
    arm: dict[str, np.ndarray] | None = None
    trial_starts_ns: list[int] = field(default_factory=list)
    identities: dict[str, dict] = field(default_factory=dict)
    calibration: dict | None = None
    session: Any = None

    def close(self) -> None:
        """Close the session file (frames can no longer be decoded). Safe twice."""
        if self.session is not None:
            self.session.close()
            self.session = None


def read_replay_source(path: str | os.PathLike, *, stream: str = "spectrometer") -> ReplaySource:
    """Read ``path`` for replay; :class:`SessionError` for a file that is no session or
    holds no spectra of ``stream``."""
    session = Session.open(path, read_only=True)
    try:
        return _read(session, stream)
    except BaseException:
        session.close()
        raise


def _read(session: Session, stream: str) -> ReplaySource:
    conn = session.conn
    rows = conn.execute(
        "SELECT t_ns, device_t_ns, seq, integration_ms, scans, dtype, n_pixels, counts "
        "FROM spectra WHERE stream=? ORDER BY t_ns, id",
        (stream,),
    ).fetchall()
    if not rows:
        raise SessionError(session.path, f"holds no {stream} spectra to replay.")
    npx = rows[0][6]
    counts = np.empty((len(rows), npx), dtype=np.float64)
    for i, r in enumerate(rows):
        if r[6] != npx:
            raise SessionError(session.path, f"has spectra of {r[6]} and of {npx} pixels.")
        counts[i] = np.frombuffer(r[7], dtype=r[5])
    t = np.array([r[0] if r[1] is None else min(r[0], r[1]) for r in rows], dtype=np.int64)
    order = np.argsort(t, kind="stable")  # when taken, oldest first
    spectra = {
        "t_ns": t[order],
        "counts": counts[order],
        "integration_ms": np.array([r[3] for r in rows], float)[order],
        "scans": np.array([r[4] for r in rows], np.int64)[order],
        "seq": np.array([r[2] for r in rows], np.int64)[order],
    }
    streams = session.streams()
    wl = session.wavelengths(stream)
    if wl is None:
        wl = np.arange(npx, dtype=np.float64)
    source = ReplaySource(session.path, spectra, np.asarray(wl, dtype=np.float64), session=session)
    source.identities = {k: v.get("identity") or {} for k, v in streams.items()}
    lock = threading.Lock()
    for cam in ("scene", "endoscope"):
        frows = conn.execute(
            "SELECT id, t_ns, width, height FROM frames WHERE stream=? ORDER BY t_ns, id", (cam,)
        ).fetchall()
        if not frows:
            continue
        ids = np.array([r[0] for r in frows], np.int64)

        def image(i: int, ids=ids) -> np.ndarray:
            with lock:  # one connection shared by both cameras' reader threads
                return session.frame_image(int(ids[i]))

        source.frames[cam] = ReplayFrameSource(
            np.array([r[1] for r in frows], np.int64), ids, (frows[0][2], frows[0][3]), image
        )
    g = session.gripper_states(None)
    if g["t_ns"].size:
        source.gripper = g
    a = session.arm_states(None)
    if a["t_ns"].size:
        joints = [
            np.frombuffer(j, "<f8")
            for (j,) in conn.execute("SELECT joints FROM arm_states ORDER BY t_ns, id")
        ]
        a["joints"] = np.array(joints) if joints and all(j.size == 6 for j in joints) else None
        source.arm = a
    source.trial_starts_ns = [t.start_ns for t in session.trials()]
    source.calibration = session.calibration()
    return source
