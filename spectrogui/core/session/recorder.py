"""The recorder: every sample of every stream of an acquisition hub, into a session file.

A :class:`Recorder` subscribes to an :class:`~spectrogui.core.acquisition.hub.AcquisitionHub`
(all streams) and writes what it receives to a :class:`~spectrogui.core.session.Session` on
its own writer thread, in batches, committing at least every ``commit_interval_s`` (250 ms
by default) and sooner when a batch gets large. A crash (even SIGKILL) therefore loses at
most the last uncommitted batch, and the file always opens.

Nothing is dropped silently:

* the hub's callback only appends the sample to an unbounded in-memory queue (it never
  waits on the disk);
* camera frames are JPEG-encoded at ``frame_rate_hz`` per camera; the frames skipped by that
  decimation are counted as ``decimated``, not lost;
* when writing fails (disk full, file gone, read-only) the batch is kept in memory and
  retried, ``last_error`` says what happened, and everything is written once the file
  accepts writes again.

Trial control (:meth:`Recorder.start_trial`, :meth:`Recorder.stop_trial`,
:meth:`Recorder.mark_phase`), events and calibrations travel through the same queue as the
samples. Their time is taken when they are called, and a sample belongs to the trial (and
phase) in force at its arrival time ``t_ns``: a trial holds exactly the samples with
``start_ns <= t_ns < stop_ns``.

Each commit also stores the recorder's committed count per stream (cumulative over the file,
i.e. the rows of that stream in the file) with ``Session.set_recorder_progress`` in the same
transaction, so after a crash the file itself says what the recorder had reported committed.

Threads: the writer thread is the only user of the session between :meth:`Recorder.start`
and :meth:`Recorder.stop`; open a second :class:`Session` for reading or annotating while
recording. The control methods may be called from any thread.
"""

from __future__ import annotations

import bisect
import dataclasses
import logging
import math
import os
import sqlite3
import threading
import time
from collections import deque
from collections.abc import Callable, Mapping
from concurrent.futures import Future
from concurrent.futures import TimeoutError as FutureTimeout
from typing import Any

import numpy as np

from spectrogui.core.acquisition.hub import (
    ARM,
    ENDOSCOPE,
    GRIPPER,
    SCENE,
    SPECTRUM,
    AcquisitionHub,
    Sample,
)
from spectrogui.core.session.errors import SessionError
from spectrogui.core.session.recorder_ops import CalibrationRef as _CalibrationRef
from spectrogui.core.session.recorder_ops import Control as _Control
from spectrogui.core.session.recorder_ops import TrialRef as _TrialRef
from spectrogui.core.session.recorder_ops import run_op
from spectrogui.core.session.recorder_stats import RecordingStats
from spectrogui.core.session.recorder_stats import Window as _Window
from spectrogui.core.session.store import Session
from spectrogui.devices.base import (
    ArmState,
    DeviceError,
    FrameReading,
    GripperStatus,
    SpectrumReading,
)

log = logging.getLogger(__name__)

__all__ = ["Recorder", "RecorderError", "RecordingStats", "TRIAL_STOP_STATUSES"]

#: Statuses :meth:`Recorder.stop_trial` accepts (a trial without a stop reads "interrupted").
TRIAL_STOP_STATUSES = ("completed", "aborted", "failed")

#: Kind of each hub stream in the session's ``streams`` table.
_STREAM_KINDS = {
    SPECTRUM: "spectrum",
    SCENE: "frame",
    ENDOSCOPE: "frame",
    GRIPPER: "gripper",
    ARM: "arm",
}

_NEVER = -(2**63)
_FOREVER = 2**63 - 1


class RecorderError(RuntimeError):
    """A recorder request that cannot be done now; ``str(err)`` is one line for the operator."""


def _one_line(err: BaseException) -> str:
    text = " ".join(str(err).split())
    return text or type(err).__name__


class Recorder:
    """Records every sample of ``hub`` into ``session`` on a writer thread.

    ``commit_interval_s``: longest time between two commits while data arrives (s).
    ``max_batch_rows`` / ``max_batch_bytes``: commit sooner once a batch holds this many
    rows or (estimated) bytes. ``frame_rate_hz``: camera frames stored per second, one
    number for every camera or ``{stream: hz}``; ``None`` or 0 stores every frame.
    ``jpeg_quality``: 0-100 for ``cv2.imencode``. ``retry_interval_s``: first wait before
    retrying a failed write (doubling up to 2 s). ``on_commit(committed)`` is called on the
    writer thread after each commit with this recorder's committed counts per stream.
    ``trial_roll_s``: None records everything; a number records only the trials plus this
    many seconds before each trial's start and after its stop (the pre/post roll), so a
    plan's idle time between trials and after its end does not fill the disk; the samples
    left out are counted in :attr:`between_trials`. Frames kept with :meth:`keep_frame`
    (the sequence's snapshots) are stored whenever they come.

    A recorder records once: :meth:`start`, then :meth:`stop`. The session stays open (the
    owner closes it).
    """

    def __init__(
        self,
        hub: AcquisitionHub,
        session: Session,
        *,
        commit_interval_s: float = 0.25,
        max_batch_rows: int = 5000,
        max_batch_bytes: int = 32_000_000,
        frame_rate_hz: float | Mapping[str, float] | None = 10.0,
        jpeg_quality: int = 90,
        retry_interval_s: float = 0.25,
        on_commit: Callable[[dict[str, int]], None] | None = None,
        trial_roll_s: float | None = None,
    ) -> None:
        if trial_roll_s is not None and not 0 <= float(trial_roll_s) < math.inf:
            raise ValueError(f"trial_roll_s must be 0 or more seconds, not {trial_roll_s!r}")
        if not commit_interval_s > 0:
            raise ValueError(f"commit_interval_s must be > 0, not {commit_interval_s!r}")
        if not 0 <= int(jpeg_quality) <= 100:
            raise ValueError(f"jpeg_quality must be 0..100, not {jpeg_quality!r}")
        self.hub = hub
        self.session = session
        self.commit_interval_s = float(commit_interval_s)
        self.max_batch_rows = int(max_batch_rows)
        self.max_batch_bytes = int(max_batch_bytes)
        self.jpeg_quality = int(jpeg_quality)
        self.retry_interval_s = float(retry_interval_s)
        self.on_commit = on_commit
        streams = list(hub.streams)
        self._frame_period_ns = {s: self._period_ns(frame_rate_hz, s) for s in streams}
        # Counters: ``received`` is written only by each stream's reader thread (under
        # ``_in_lock``), the others only by the writer thread.
        self._received = dict.fromkeys(streams, 0)
        self._committed = dict.fromkeys(streams, 0)
        self._decimated = dict.fromkeys(streams, 0)
        self._unstored = dict.fromkeys(streams, 0)
        # Trials-only recording (writer side): samples outside [keep_from, keep_until) wait
        # in a pre-roll buffer of roll_ns, then are counted in _outside.
        self._roll_ns = None if trial_roll_s is None else int(float(trial_roll_s) * 1e9)
        self._preroll: dict[str, deque[Sample]] = {s: deque() for s in streams}
        self._keep_from_ns = _FOREVER
        self._keep_until_ns = _NEVER
        self._outside = dict.fromkeys(streams, 0)
        self._base: dict[str, int] = dict.fromkeys(streams, 0)
        self._queue: deque = deque()
        self._in_lock = threading.Lock()  # the hub callback vs. stop()
        self._ctl_lock = threading.Lock()  # control stamps vs. the writer's horizon
        self._accepting = False  # samples (under _in_lock)
        self._controls_open = False  # controls (under _ctl_lock)
        self._stopping = False  # (under _ctl_lock)
        self._stop_deadline = math.inf
        self._wake = threading.Event()
        self._thread: threading.Thread | None = None
        self._subscription = None
        self._started = False
        # caller-side trial state (under _ctl_lock)
        self._open_trial: _TrialRef | None = None
        self._phase: str | None = None
        self._last_trial_start_ns: int | None = None
        # writer-side state
        self._timeline_t: list[int] = [_NEVER]
        self._timeline: list[tuple[_TrialRef | None, str | None]] = [(None, None)]
        self._staging: dict[str, deque[Sample]] = {s: deque() for s in streams}
        self._next_frame_ns: dict[str, int] = dict.fromkeys(streams, _NEVER)
        # Frames the decimation dropped lately, and frames asked for before they arrived,
        # so keep_frame() can store a snapshot frame whatever the stored frame rate.
        self._dropped_frames: dict[str, deque] = {s: deque(maxlen=4) for s in streams}
        self._keep_frames: set[tuple[str, int]] = set()
        self._ops: list[tuple] = []
        self._spectra: list[tuple] = []
        self._frames: list[tuple] = []
        self._grippers: list[tuple] = []
        self._arms: list[tuple] = []
        self._batch_counts = dict.fromkeys(streams, 0)
        self._batch_rows = 0
        self._batch_bytes = 0
        self._futures: list[tuple[Future, _TrialRef]] = []
        self._urgent = False
        self._calibration: _CalibrationRef | None = None
        self._registered: dict[str, tuple] = {}
        self._last_device_check = 0.0
        self._device_errors: dict[str, str] = {}
        self._device_lost: dict[str, int] = {}
        self._fail_since: float | None = None
        self._retry_wait = self.retry_interval_s
        # reporting
        self._latency = _Window()
        self._commits = 0
        self._last_error: str | None = None
        self._failing = False
        self._sizes: deque[tuple[float, int]] = deque(maxlen=64)
        self._cv2 = None

    @staticmethod
    def _period_ns(rate: float | Mapping[str, float] | None, stream: str) -> int:
        if isinstance(rate, Mapping):
            rate = rate.get(stream)
        if rate is None or rate == 0:
            return 0
        if not rate > 0 or not math.isfinite(rate):
            raise ValueError(
                f"frame rate for {stream} must be > 0 Hz (or 0 for every frame), not {rate!r}"
            )
        return int(round(1e9 / float(rate)))

    # -- life cycle ---------------------------------------------------------------------------
    @property
    def running(self) -> bool:
        """True between :meth:`start` and the end of :meth:`stop`."""
        return self._thread is not None and self._thread.is_alive()

    def start(self) -> None:
        """Register the streams in the file, subscribe to the hub and start the writer.

        Raises :class:`SessionError` if the session is read-only or cannot be written, and
        :class:`RecorderError` if this recorder already ran.
        """
        if self._started:
            raise RecorderError("this recorder has already been started; make a new one.")
        s = self.session
        if s.read_only:
            raise SessionError(s.path, "is open read-only: cannot record into it.")
        import cv2  # noqa: F401 (imported here so the writer thread does not stall on it)

        self._cv2 = cv2
        try:
            counts = s.counts()
            self._register_streams(immediate=True)
            s.commit()
        except sqlite3.Error as err:
            try:
                s.conn.rollback()
            except sqlite3.Error:
                pass
            raise SessionError(s.path, f"cannot be recorded into ({_one_line(err)}).") from None
        for name in self._base:
            self._base[name] = int(counts.get(name, 0))
        self._started = True
        with self._ctl_lock:
            self._controls_open = True
        with self._in_lock:
            self._accepting = True
        self._size_sample()
        self._thread = threading.Thread(target=self._run, name="session-recorder", daemon=False)
        self._thread.start()
        self._subscription = self.hub.subscribe(self._on_sample)

    def stop(self, timeout_s: float = 10.0) -> bool:
        """Stop receiving, stop an open trial as "aborted", write everything queued, and end
        the writer thread.

        Waits up to ``timeout_s`` for the queue to be written (retrying failed writes until
        then). Returns True if every received sample is committed; False if some could not
        be written (see :attr:`last_error` and :attr:`queue_depth`). Safe to call twice.
        """
        if not self._started or self._thread is None:
            return True
        if self._subscription is not None:
            self._subscription.close()
            self._subscription = None
        with self._in_lock:
            self._accepting = False
        with self._ctl_lock:
            open_trial = self._open_trial is not None and self._controls_open
        if open_trial:
            try:
                self.stop_trial("aborted", "recording stopped")
            except RecorderError:
                pass
        self._stop_deadline = time.monotonic() + max(0.0, timeout_s)
        with self._ctl_lock:
            self._controls_open = False
            self._stopping = True
        self._wake.set()
        self._thread.join(max(0.0, timeout_s) + 2.0)
        if self._thread.is_alive():  # pragma: no cover - only a hung disk gets here
            log.error("recorder writer did not stop within %.1f s", timeout_s)
            return False
        return self.queue_depth == 0 and not self._failing

    def __enter__(self) -> Recorder:
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    # -- the hub's callback (reader threads) ------------------------------------------------------
    def _on_sample(self, sample: Sample) -> None:
        with self._in_lock:
            if not self._accepting:
                return
            self._received[sample.stream] = self._received.get(sample.stream, 0) + 1
            self._queue.append(sample)

    # -- control (any thread) ----------------------------------------------------------------------
    def _enqueue(
        self, op: str, args: dict, ref=None, future=None, *, need_trial: bool | None = None
    ) -> _Control:
        if self._thread is not None and threading.current_thread() is self._thread:
            raise RecorderError("recorder controls cannot be called from its writer thread.")
        with self._ctl_lock:
            if not self._controls_open:
                raise RecorderError("the recorder is not recording (start it first).")
            if need_trial is True and self._open_trial is None:
                raise RecorderError("no trial is open.")
            if need_trial is False and self._open_trial is not None:
                raise RecorderError("a trial is already open; stop it before starting another.")
            item = _Control(op, time.monotonic_ns(), args, ref, future)
            if op == "start":
                self._open_trial = ref
                self._last_trial_start_ns = item.t_ns
            elif op == "stop":
                item.ref = self._open_trial
                self._open_trial = None
            elif op == "phase":
                self._phase = args["name"]
            self._queue.append(item)
        if future is not None:
            self._wake.set()
        return item

    def start_trial_nowait(
        self,
        label: str | None = None,
        object_id: str | None = None,
        rotation_deg: float | None = None,
        plan_index: int | None = None,
    ) -> Future:
        """Start a trial now (its start time is taken here) without waiting for the file.

        Returns a ``Future`` whose result is the trial id once the trial is committed.
        Samples arriving from now on belong to it. Raises :class:`RecorderError` if a trial
        is open or the recorder is not running.
        """
        future: Future = Future()
        self._enqueue(
            "start",
            {
                "label": label,
                "object_id": object_id,
                "rotation_deg": None if rotation_deg is None else float(rotation_deg),
                "plan_index": plan_index,
            },
            _TrialRef(),
            future,
            need_trial=False,
        )
        return future

    def start_trial(
        self,
        label: str | None = None,
        object_id: str | None = None,
        rotation_deg: float | None = None,
        plan_index: int | None = None,
        *,
        timeout_s: float = 5.0,
    ) -> int:
        """Start a trial now and return its id once it is written (within ``timeout_s``).

        ``label`` is the class id (e.g. "green apple/real"), ``object_id`` the object
        instance, ``rotation_deg`` its rotation in degrees, ``plan_index`` its position in
        the plan. The trial's start time is taken when this is called; the samples from then
        on belong to it. If the file does not accept the trial in time a
        :class:`RecorderError` says why; the trial stays open and queued, and is written
        when the file recovers (:attr:`trial_id` then gives its id).
        """
        future = self.start_trial_nowait(label, object_id, rotation_deg, plan_index)
        try:
            return future.result(timeout_s)
        except FutureTimeout:
            why = self._last_error or "the writer is busy"
            raise RecorderError(
                f"the trial was not written within {timeout_s:g} s ({why}); "
                "it stays queued and will be written."
            ) from None

    def stop_trial(self, status: str = "completed", reason: str = "") -> None:
        """Stop the open trial now with ``status`` completed, aborted or failed.

        Returns at once (the stop is written with the next commit). Samples from now on
        belong to no trial. Raises :class:`RecorderError` if no trial is open, ValueError
        for an unknown status.
        """
        if status not in TRIAL_STOP_STATUSES:
            raise ValueError(
                f"status must be one of {', '.join(TRIAL_STOP_STATUSES)}, not {status!r}"
            )
        self._enqueue("stop", {"status": status, "reason": str(reason)}, need_trial=True)

    def mark_phase(self, name: str | None) -> None:
        """Enter phase ``name`` now (e.g. "CLOSE"); None clears it.

        Every spectrum from now on carries the phase; inside a trial the phase boundary is
        also written to the trial's phases. A phase set before a trial starts is recorded as
        that trial's phase at its start.
        """
        if name is not None and not str(name).strip():
            raise ValueError("a phase needs a name (or None to clear it)")
        self._enqueue("phase", {"name": None if name is None else str(name)})

    @property
    def phase(self) -> str | None:
        """The current phase name (set it to mark a phase, like :meth:`mark_phase`)."""
        with self._ctl_lock:
            return self._phase

    @phase.setter
    def phase(self, name: str | None) -> None:
        self.mark_phase(name)

    @property
    def trial_open(self) -> bool:
        """True between :meth:`start_trial` and :meth:`stop_trial`."""
        with self._ctl_lock:
            return self._open_trial is not None

    @property
    def trial_id(self) -> int | None:
        """Id of the open trial once it is written; None between trials or before."""
        with self._ctl_lock:
            ref = self._open_trial
        return None if ref is None else ref.id

    def add_event(self, kind: str, message: str, stream: str = "") -> None:
        """Record an event now (``kind`` e.g. "info", "warning", "error", "operator"),
        attached to the trial in force. Returns at once."""
        self._enqueue("event", {"kind": str(kind), "message": str(message), "stream": str(stream)})

    def relabel_trial(
        self,
        new: str | float | None,
        *,
        field: str = "label",
        reason: str = "",
        author: str | None = None,
    ) -> None:
        """Change ``field`` ("label", "object_id" or "rotation_deg") of the open trial to
        ``new``: a label event (old -> new, ``reason``, ``author``) written with the next
        commit. Returns at once; raises :class:`RecorderError` if no trial is open."""
        if field not in ("label", "object_id", "rotation_deg"):
            raise ValueError(f"field must be label, object_id or rotation_deg, not {field!r}")
        with self._ctl_lock:
            ref = self._open_trial
        self._enqueue(
            "label",
            {"field": field, "new": new, "reason": str(reason), "author": author},
            ref,
            need_trial=True,
        )

    def keep_frame(self, stream: str, seq: int) -> None:
        """Store frame ``seq`` of ``stream`` even if the stored frame rate would skip it
        (a snapshot). Returns at once."""
        self._enqueue("keep_frame", {"stream": str(stream), "seq": int(seq)})

    def set_meta(self, key: str, value: Any) -> None:
        """Store a session metadata value (JSON-serialisable) with the next commit, from
        the writer thread (so the caller never waits on the file). Returns at once."""
        self._enqueue("meta", {"key": str(key), "value": value})

    def add_calibration(self, calibration: Any) -> None:
        """Store the calibration in use (a ``Calibration`` or its ``to_dict()``); trials
        started afterwards reference it. Returns at once."""
        data = calibration.to_dict() if hasattr(calibration, "to_dict") else calibration
        if not isinstance(data, dict):
            raise TypeError("add_calibration needs a Calibration or its to_dict() dict")
        self._enqueue("calibration", {"data": data}, _CalibrationRef())

    def add_model(self, model_id: str, name: str, classes) -> None:
        """Name the classifier whose predictions follow (its id, name and class ids, the
        order of the prediction vectors). Returns at once."""
        self._enqueue(
            "model",
            {"model_id": str(model_id), "name": str(name), "classes": [str(c) for c in classes]},
        )

    def add_prediction(
        self,
        t_ns: int,
        spectrum_seq: int,
        model_id: str,
        probabilities,
        belief,
        decision: str | None = None,
    ) -> None:
        """Store the live classifier's output for the spectrum that arrived at ``t_ns``
        (hub ``spectrum_seq``): ``probabilities`` and ``belief`` (k,) in the model's class
        order, ``decision`` the class id decided so far or None. It belongs to the trial in
        force at ``t_ns``; written by the writer thread with its batch. Returns at once."""
        self._enqueue(
            "prediction",
            {
                "t_ns": int(t_ns),
                "seq": int(spectrum_seq),
                "model_id": str(model_id),
                "p": np.asarray(probabilities, dtype=np.float32),
                "b": np.asarray(belief, dtype=np.float32),
                "decision": decision,
            },
        )

    @property
    def last_trial_start_ns(self) -> int | None:
        """Start time (monotonic ns) of the latest trial started, None before the first;
        a new value means a new trial (the live classifier resets its belief on it)."""
        with self._ctl_lock:
            return self._last_trial_start_ns

    # -- reporting (any thread) ------------------------------------------------------------------
    @property
    def received(self) -> dict[str, int]:
        """Samples received from the hub per stream since :meth:`start`."""
        return dict(self._received)

    @property
    def committed(self) -> dict[str, int]:
        """Samples committed to the file per stream since :meth:`start` (decimated frames
        not included)."""
        return dict(self._committed)

    @property
    def decimated(self) -> dict[str, int]:
        """Camera frames skipped on purpose by ``frame_rate_hz``, per stream."""
        return dict(self._decimated)

    @property
    def between_trials(self) -> dict[str, int]:
        """Samples per stream left out because they came between trials (outside their
        pre/post roll; trials-only recording), plus those still in the pre-roll buffer."""
        return {k: v + len(self._preroll.get(k, ())) for k, v in self._outside.items()}

    @property
    def queue_depth(self) -> int:
        """Samples received but not committed yet (in the queue or the pending batch)."""
        r, c, d, u = self._received, self._committed, self._decimated, self._unstored
        o = self.between_trials  # left out on purpose (trials-only recording)
        return sum(
            max(0, r[s] - c.get(s, 0) - d.get(s, 0) - u.get(s, 0) - o.get(s, 0)) for s in list(r)
        )

    @property
    def commit_latency(self) -> tuple[float, float]:
        """(p50, p99) duration of a commit transaction in ms over the last 1024 commits."""
        return self._latency.percentiles()

    @property
    def last_error(self) -> str | None:
        """The most recent write failure as one line, None if writing never failed."""
        return self._last_error

    @property
    def failing(self) -> bool:
        """True while the latest write attempt failed (samples wait in memory)."""
        return self._failing

    def bytes_written(self) -> int:
        """Size in bytes of the session file plus its WAL."""
        total = 0
        for suffix in ("", "-wal"):
            try:
                total += os.stat(f"{self.session.path}{suffix}").st_size
            except OSError:
                pass
        return total

    def stats(self) -> RecordingStats:
        """A :class:`RecordingStats` snapshot (cheap: call it at a few Hz)."""
        p50, p99 = self.commit_latency
        size = self.bytes_written()
        now = time.monotonic()
        ref = None
        for ref in reversed(list(self._sizes)):  # the newest sample at least 2 s old
            if now - ref[0] >= 2.0:
                break
        dt = 0.0 if ref is None else now - ref[0]
        rate = (size - ref[1]) / dt / 1e6 if dt > 0 else 0.0
        return RecordingStats(
            running=self.running,
            queue_depth=self.queue_depth,
            received=self.received,
            committed=self.committed,
            decimated=self.decimated,
            commits=self._commits,
            commit_p50_ms=p50,
            commit_p99_ms=p99,
            bytes_written=size,
            mb_per_s=max(0.0, rate),
            trial_id=self.trial_id,
            phase=self.phase,
            last_error=self._last_error,
            failing=self._failing,
        )

    # -- writer thread -----------------------------------------------------------------------------
    def _run(self) -> None:
        next_commit = time.monotonic() + self.commit_interval_s
        next_try = 0.0
        while True:
            with self._ctl_lock:
                stopping = self._stopping
                horizon = _FOREVER if stopping else time.monotonic_ns()
            try:
                self._drain(horizon)
                now = time.monotonic()
                if now - self._last_device_check >= 0.5 and not stopping:
                    self._last_device_check = now
                    self._check_devices()
            except Exception as err:  # a bug here must not end the recording silently
                log.exception("recorder: unexpected error while preparing a batch")
                self._last_error = f"recorder error: {_one_line(err)}"
            now = time.monotonic()
            pending = bool(self._ops or self._batch_rows)
            due = (
                now >= next_commit
                or self._urgent
                or stopping
                or self._batch_rows >= self.max_batch_rows
                or self._batch_bytes >= self.max_batch_bytes
            )
            if pending and due and now >= next_try:
                # The next commit is due one interval after this one began, so commits come
                # every commit_interval_s (or back to back if one takes longer).
                next_commit = now + self.commit_interval_s
                if self._flush():
                    next_try = 0.0
                else:
                    next_try = time.monotonic() + self._retry_wait
                    self._retry_wait = min(2.0, self._retry_wait * 2)
            if stopping:
                done = (
                    not self._queue
                    and not self._ops
                    and not self._batch_rows
                    and not any(self._staging.values())
                )
                if done or time.monotonic() >= self._stop_deadline:
                    break
                if self._failing:
                    time.sleep(min(0.05, max(0.0, next_try - time.monotonic())))
                continue
            wait = min(0.02, max(0.0, next_commit - time.monotonic()))
            if self._failing:
                wait = 0.05
            self._wake.wait(wait)
            self._wake.clear()
        if self._ops or self._batch_rows:
            log.error(
                "recorder stopped with %d samples unwritten: %s", self.queue_depth, self._last_error
            )

    def _drain(self, horizon: int) -> None:
        """Move queued items into the batch: controls first in order, then the samples
        that arrived before ``horizon`` (later ones wait: a control stamped before them may
        still be on its way)."""
        q = self._queue
        staging = self._staging
        for _ in range(len(q)):
            item = q.popleft()
            if type(item) is _Control:
                self._apply_control(item)
            else:
                st = staging.get(item.stream)
                if st is None:
                    st = staging[item.stream] = deque()
                st.append(item)
        for st in staging.values():
            while st and st[0].t_ns < horizon:
                self._add_sample(st.popleft())

    def _state_at(self, t_ns: int) -> tuple[_TrialRef | None, str | None]:
        return self._timeline[bisect.bisect_right(self._timeline_t, t_ns) - 1]

    def _set_state(self, t_ns: int, trial: _TrialRef | None, phase: str | None) -> None:
        if t_ns == self._timeline_t[-1]:
            self._timeline[-1] = (trial, phase)
        else:
            self._timeline_t.append(t_ns)
            self._timeline.append((trial, phase))

    def _apply_control(self, c: _Control) -> None:
        trial, phase = self._timeline[-1]
        t = c.t_ns
        if c.op == "start":
            self._set_state(t, c.ref, phase)
            if self._roll_ns is not None:
                self._open_roll(t)
            self._ops.append(("start", c.ref, t, c.args, self._calibration))
            if phase is not None:
                self._ops.append(("phase", c.ref, phase, t))
            if c.future is not None:
                self._futures.append((c.future, c.ref))
                self._urgent = True
        elif c.op == "stop":
            self._set_state(t, None, phase)
            if self._roll_ns is not None:
                self._keep_until_ns = t + self._roll_ns
            if c.ref is not None:
                self._ops.append(("stop", c.ref, t, c.args["status"], c.args["reason"]))
        elif c.op == "phase":
            self._set_state(t, trial, c.args["name"])
            if trial is not None and c.args["name"] is not None:
                self._ops.append(("phase", trial, c.args["name"], t))
        elif c.op == "event":
            self._ops.append(
                ("event", trial, c.args["kind"], c.args["message"], c.args["stream"], t)
            )
        elif c.op == "calibration":
            self._calibration = c.ref
            self._ops.append(("calibration", c.ref, c.args["data"], t))
        elif c.op == "label":
            self._ops.append(("label", c.ref, c.args))
        elif c.op == "keep_frame":
            key = (c.args["stream"], c.args["seq"])
            dropped = self._dropped_frames.get(key[0], ())
            for sample in dropped:
                if sample.seq == key[1]:
                    dropped.remove(sample)
                    self._decimated[key[0]] -= 1
                    self._keep_frames.add(key)
                    self._add_sample(sample)
                    break
            else:
                waiting = self._preroll.get(key[0], ())  # trials-only: held back, not stored
                for sample in waiting:
                    if sample.seq == key[1]:
                        waiting.remove(sample)
                        self._keep_frames.add(key)
                        self._store_sample(sample)
                        break
                else:
                    if len(self._keep_frames) < 64:  # stored when it arrives (if it does)
                        self._keep_frames.add(key)
        elif c.op == "meta":
            self._ops.append(("meta", c.args["key"], c.args["value"]))
        elif c.op == "model":
            self._ops.append(("model", c.args["model_id"], c.args["name"], c.args["classes"]))
        elif c.op == "prediction":
            a = c.args
            self._ops.append(
                (
                    "prediction",
                    self._state_at(a["t_ns"])[0],
                    a["t_ns"],
                    a["seq"],
                    a["model_id"],
                    a["p"],
                    a["b"],
                    a["decision"],
                )
            )

    def _open_roll(self, start_ns: int) -> None:
        """A trial starts at ``start_ns``: keep from its pre-roll on, store the buffered
        samples of the pre-roll."""
        self._keep_from_ns = start_ns - self._roll_ns
        self._keep_until_ns = _FOREVER
        for stream, buf in self._preroll.items():
            while buf:
                sample = buf.popleft()
                if sample.t_ns >= self._keep_from_ns:
                    self._store_sample(sample)
                else:
                    self._outside[stream] = self._outside.get(stream, 0) + 1

    def _add_sample(self, s: Sample) -> None:
        """Store ``s``, or (trials-only recording, outside a trial's roll) buffer it as a
        possible pre-roll of the next trial."""
        roll = self._roll_ns
        if (
            roll is None
            or self._keep_from_ns <= s.t_ns < self._keep_until_ns
            or (s.stream, s.seq) in self._keep_frames
        ):
            self._store_sample(s)
            return
        buf = self._preroll.setdefault(s.stream, deque())
        buf.append(s)
        while buf[0].t_ns < s.t_ns - roll:
            buf.popleft()
            self._outside[s.stream] = self._outside.get(s.stream, 0) + 1

    def _store_sample(self, s: Sample) -> None:
        data = s.data
        trial, phase = self._state_at(s.t_ns)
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
            self._batch_bytes += counts.nbytes
        elif isinstance(data, FrameReading):
            period = self._frame_period_ns.get(s.stream, 0)
            if (s.stream, s.seq) in self._keep_frames:
                self._keep_frames.discard((s.stream, s.seq))
                period = 0
            if period:
                # Frames are kept on a schedule of one per period, with a quarter period of
                # slack so camera jitter does not skip the frame that is due (the stored rate
                # is exact on average). A frame that arrives late (after a stall) moves the
                # schedule on, so two stored frames are never less than half a period apart.
                due = self._next_frame_ns[s.stream]
                slack = period // 4
                if s.t_ns < due - slack:
                    self._decimated[s.stream] += 1
                    self._dropped_frames.setdefault(s.stream, deque(maxlen=4)).append(s)
                    return
                self._next_frame_ns[s.stream] = max(
                    due + period, s.t_ns + period - period // 2 + slack
                )
            jpeg = self._encode(data.image)
            if jpeg is None:
                self._unstored[s.stream] += 1
                self._ops.append(
                    (
                        "event",
                        trial,
                        "error",
                        f"frame {s.seq} could not be JPEG-encoded; not stored.",
                        s.stream,
                        s.t_ns,
                    )
                )
                return
            h, w = data.image.shape[:2]
            self._frames.append(
                (s.stream, trial, s.seq, s.t_ns, s.device_seq, int(w), int(h), jpeg)
            )
            self._batch_bytes += len(jpeg)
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
            self._batch_bytes += 100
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
            self._batch_bytes += 150
        else:
            self._unstored[s.stream] = self._unstored.get(s.stream, 0) + 1
            if self._unstored[s.stream] == 1:
                self._ops.append(
                    (
                        "event",
                        trial,
                        "error",
                        f"samples of type {type(data).__name__} cannot be stored; not recorded.",
                        s.stream,
                        s.t_ns,
                    )
                )
            return
        self._batch_counts[s.stream] = self._batch_counts.get(s.stream, 0) + 1
        self._batch_rows += 1

    def _encode(self, image: np.ndarray) -> bytes | None:
        cv2 = self._cv2
        try:
            img = np.asarray(image)
            bgr = cv2.cvtColor(img, cv2.COLOR_RGB2BGR) if img.ndim == 3 else img
            ok, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality])
        except cv2.error as err:
            log.warning("recorder: JPEG encoding failed: %s", _one_line(err))
            return None
        return buf.tobytes() if ok else None

    def _register_streams(self, immediate: bool = False) -> None:
        """Declare each stream with its identity and wavelengths, once each is known."""
        identities = self.hub.identities()
        try:
            wavelengths = np.asarray(self.hub.wavelengths, dtype=float)
        except (DeviceError, AttributeError):
            wavelengths = None
        for name in self.hub.streams:
            ident = identities.get(name)
            ident_d = dataclasses.asdict(ident) if ident is not None else None
            wl = wavelengths if name == SPECTRUM else None
            key = (repr(ident_d), None if wl is None else wl.size)
            if self._registered.get(name) == key:
                continue
            self._registered[name] = key
            op = ("stream", name, _STREAM_KINDS.get(name, "unknown"), ident_d, wl)
            if immediate:
                run_op(self.session, op, {})
            else:
                self._ops.append(op)

    def _check_devices(self) -> None:
        """Register newly opened devices; record device errors and losses as events."""
        self._register_streams()
        now = time.monotonic_ns()
        trial = self._timeline[-1][0]
        for name, st in self.hub.stats().items():
            if st.error and st.error != self._device_errors.get(name, ""):
                self._ops.append(("event", trial, "error", st.error, name, now))
            self._device_errors[name] = st.error
            lost = self._device_lost.get(name, 0)
            if st.lost > lost:
                self._ops.append(
                    (
                        "event",
                        trial,
                        "warning",
                        f"{st.lost - lost} samples lost by the device ({st.lost} in all).",
                        name,
                        now,
                    )
                )
            self._device_lost[name] = st.lost

    # -- writing ---------------------------------------------------------------------------------
    def _flush(self) -> bool:
        """Write the batch and the progress in one transaction; keep it all on failure."""
        s = self.session
        new_ids: dict = {}

        def tid(ref):
            if ref is None:
                return None
            return ref.id if ref.id is not None else new_ids[ref]

        t0 = time.perf_counter()
        try:
            for op in self._ops:
                run_op(self.session, op, new_ids)
            if self._spectra:
                s.insert_spectra([(r[0], tid(r[1]), *r[2:]) for r in self._spectra])
            if self._frames:
                s.insert_frames([(r[0], tid(r[1]), *r[2:]) for r in self._frames])
            if self._grippers:
                s.insert_gripper_states([(tid(r[0]), *r[1:]) for r in self._grippers])
            if self._arms:
                s.insert_arm_states([(tid(r[0]), *r[1:]) for r in self._arms])
            progress = {
                name: self._base.get(name, 0)
                + self._committed.get(name, 0)
                + self._batch_counts.get(name, 0)
                for name in self._batch_counts
            }
            s.set_recorder_progress(progress)
            s.commit()
        except (sqlite3.Error, SessionError, OSError) as err:
            try:
                s.conn.rollback()
            except sqlite3.Error:
                pass
            self._write_failed(err)
            return False
        except Exception as err:  # a bug: keep the data, report, retry
            log.exception("recorder: unexpected error while writing")
            try:
                s.conn.rollback()
            except sqlite3.Error:
                pass
            self._write_failed(err)
            return False
        self._latency.add((time.perf_counter() - t0) * 1000.0)
        for ref, new_id in new_ids.items():
            ref.id = new_id
        for name, n in self._batch_counts.items():
            self._committed[name] = self._committed.get(name, 0) + n
            self._batch_counts[name] = 0
        self._ops.clear()
        self._spectra.clear()
        self._frames.clear()
        self._grippers.clear()
        self._arms.clear()
        self._batch_rows = 0
        self._batch_bytes = 0
        self._urgent = False
        self._commits += 1
        futures, self._futures = self._futures, []
        for future, ref in futures:
            if not future.done():
                future.set_result(ref.id)
        if self._failing:
            down = time.monotonic() - (self._fail_since or time.monotonic())
            self._failing = False
            self._fail_since = None
            self._retry_wait = self.retry_interval_s
            log.info("recorder: writing works again after %.1f s; nothing lost", down)
            self._ops.append(
                (
                    "event",
                    self._timeline[-1][0],
                    "warning",
                    f"writing failed for {down:.1f} s ({self._last_error}); "
                    "recovered, no samples lost.",
                    "",
                    time.monotonic_ns(),
                )
            )
            self._urgent = True
        self._size_sample()
        if self.on_commit is not None:
            try:
                self.on_commit(dict(self._committed))
            except Exception:
                log.exception("recorder: on_commit callback failed")
        return True

    def _write_failed(self, err: BaseException) -> None:
        message = (
            f"cannot write to {self.session.path}: {_one_line(err)}; keeping "
            f"{self.queue_depth} samples in memory and retrying."
        )
        if not self._failing:
            log.error("recorder: %s", message)
            self._fail_since = time.monotonic()
        self._failing = True
        self._last_error = message

    def _size_sample(self) -> None:
        self._sizes.append((time.monotonic(), self.bytes_written()))
