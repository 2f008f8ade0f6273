"""The recorder's next transaction: the operations and sample rows not yet committed.

A :class:`Batch` turns each sample into the row its table stores (spectra, frames, gripper
states, arm states), counts rows and (estimated) bytes so the writer knows when to commit
early, and writes everything with :meth:`Batch.write` inside one transaction. On a failed
write the batch stays as it is, to be written again. Writer thread only.
"""

from __future__ import annotations

import numpy as np

from spectrogui.core.acquisition.hub import Sample
from spectrogui.core.session.recorder_ops import run_op
from spectrogui.core.session.store import Session
from spectrogui.core.session.timeline import TimelineTrial
from spectrogui.devices.base import ArmState, GripperStatus, SpectrumReading

__all__ = ["Batch"]


class Batch:
    """Operations (tuples for :func:`run_op`) and sample rows of one transaction.

    ``rows`` / ``nbytes``: samples in it and their estimated size; ``counts``: samples per
    stream (every one of ``streams``, 0 included).
    """

    def __init__(self, streams=()) -> None:
        self.ops: list[tuple] = []
        self._spectra: list[tuple] = []
        self._frames: list[tuple] = []
        self._grippers: list[tuple] = []
        self._arms: list[tuple] = []
        self.counts: dict[str, int] = dict.fromkeys(streams, 0)
        self.rows = 0
        self.nbytes = 0

    @property
    def pending(self) -> bool:
        """True when there is anything to write."""
        return bool(self.ops or self.rows)

    def _count(self, stream: str, nbytes: int) -> None:
        self.counts[stream] = self.counts.get(stream, 0) + 1
        self.rows += 1
        self.nbytes += nbytes

    def add_sample(self, s: Sample, trial: TimelineTrial | None, phase: str | None) -> bool:
        """Add a spectrum, gripper or arm sample in ``trial`` / ``phase``; False for a data
        type that has no table (frames go through :meth:`add_frame`)."""
        data = s.data
        if isinstance(data, SpectrumReading):
            counts = data.counts
            self._spectra.append(
                (
                    s.stream,
                    trial,
                    s.seq,
                    s.t_ns,
                    s.device_seq,
                    s.device_time_ns,
                    float(data.integration_time_ms),
                    int(data.scans_averaged),
                    phase,
                    counts,
                )
            )
            self._count(s.stream, counts.nbytes)
        elif isinstance(data, GripperStatus):
            self._grippers.append(
                (
                    trial,
                    s.seq,
                    s.t_ns,
                    float(data.position_mm),
                    float(data.requested_mm),
                    float(data.force_n),
                    float(data.current_ma),
                    int(data.object),
                    int(bool(data.activated)),
                    int(bool(data.moving)),
                    int(data.fault),
                )
            )
            self._count(s.stream, 100)
        elif isinstance(data, ArmState):
            pose = np.asarray(data.tcp_pose, dtype=float)
            self._arms.append(
                (
                    trial,
                    s.seq,
                    s.t_ns,
                    *map(float, pose[:6]),
                    np.asarray(data.joints, "<f8"),
                    int(bool(data.moving)),
                    int(bool(data.protective_stop)),
                )
            )
            self._count(s.stream, 150)
        else:
            return False
        return True

    def add_frame(self, s: Sample, trial: TimelineTrial | None, jpeg: bytes) -> None:
        """Add a camera frame (``s.data`` a ``FrameReading``) as its ``jpeg`` bytes."""
        h, w = s.data.image.shape[:2]
        self._frames.append((s.stream, trial, s.seq, s.t_ns, s.device_seq, int(w), int(h), jpeg))
        self._count(s.stream, len(jpeg))

    def write(self, session: Session, new_ids: dict) -> None:
        """Run the operations, then insert the rows (inside the caller's transaction).
        ``new_ids`` receives the ids of trials and calibrations this batch creates."""

        def tid(ref):
            if ref is None:
                return None
            return ref.id if ref.id is not None else new_ids[ref]

        for op in self.ops:
            run_op(session, op, new_ids)
        if self._spectra:
            session.insert_spectra([(r[0], tid(r[1]), *r[2:]) for r in self._spectra])
        if self._frames:
            session.insert_frames([(r[0], tid(r[1]), *r[2:]) for r in self._frames])
        if self._grippers:
            session.insert_gripper_states([(tid(r[0]), *r[1:]) for r in self._grippers])
        if self._arms:
            session.insert_arm_states([(tid(r[0]), *r[1:]) for r in self._arms])

    def drop_samples(self) -> dict[str, int]:
        """Forget the sample rows, keep the operations; returns the samples dropped per
        stream (the disk is full: memory stays bounded)."""
        dropped = {name: n for name, n in self.counts.items() if n}
        self._spectra.clear()
        self._frames.clear()
        self._grippers.clear()
        self._arms.clear()
        self.counts = dict.fromkeys(self.counts, 0)
        self.rows = 0
        self.nbytes = 0
        return dropped

    def clear(self) -> None:
        """Forget everything (after a commit)."""
        self.ops.clear()
        self._spectra.clear()
        self._frames.clear()
        self._grippers.clear()
        self._arms.clear()
        self.counts = dict.fromkeys(self.counts, 0)
        self.rows = 0
        self.nbytes = 0
