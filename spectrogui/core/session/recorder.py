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
* when writing fails (file gone, read-only, an I/O error) the batch is kept in memory and
  retried, ``last_error`` says what happened, and everything is written once the file
  accepts writes again;
* a disk that fills is the exception: a :class:`~.disk_space.FreeSpaceMonitor` warns while
  space runs low (``stats().disk_warning``) and, once it is nearly gone or a write fails for
  lack of space, recording into the file stops (``stats().disk_full`` names the disk): the
  samples not yet written are counted as ``dropped`` and released (memory stays bounded),
  the open trial is stopped as "failed", and everything committed stays in the file.

Commits are due half ``commit_interval_s`` after the *arrival* of the oldest uncommitted
sample (earlier when commits lately take longer), spectra and states staged before camera
frames, so a sample is committed within the interval even when commits are slow or the
writer thread is starved; the WAL is checkpointed by a child process that survives a crash
(:mod:`.checkpointer`).

Trial control (:meth:`Recorder.start_trial`, :meth:`Recorder.stop_trial`,
:meth:`Recorder.mark_phase`), events and calibrations travel through the same queue as the
samples. Their time is taken when they are called; trial and phase boundaries go onto the
recorder's :class:`~spectrogui.core.session.timeline.TrialTimeline` at that moment, and a
sample belongs to the trial (and phase) the timeline says was in force at its arrival time
``t_ns``: a trial holds exactly the samples with ``start_ns <= t_ns < stop_ns``. Others (the
live classifier) look phases up on the same timeline (:attr:`Recorder.timeline`).

This module is the recorder's face to its callers (life cycle, controls, reports). Parts:
:mod:`.recorder_writer` (the writer thread: draining, batching, commits, retries, device
events), :mod:`.frames` (which frames are stored, JPEG), :mod:`.recorder_batch` (the rows of
the next transaction), :mod:`.recorder_ops` (controls and how each is written),
:mod:`.recorder_stats` (what it reports), :mod:`.timeline` (trials and phases in time).

Each commit also stores the recorder's committed count per stream (cumulative over the file,
i.e. the rows of that stream in the file) with ``Session.set_recorder_progress`` in the same
transaction, so after a crash the file itself says what the recorder had reported committed.

Threads: the writer thread is the only user of the session between :meth:`Recorder.start`
and :meth:`Recorder.stop`; open a second :class:`Session` for reading or annotating while
recording. The control methods may be called from any thread.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import deque
from collections.abc import Callable, Mapping
from concurrent.futures import Future
from concurrent.futures import TimeoutError as FutureTimeout
from typing import Any

import numpy as np

from spectrogui.core.acquisition.hub import AcquisitionHub, Sample
from spectrogui.core.session.errors import SessionError
from spectrogui.core.session.predictions import LivePrediction
from spectrogui.core.session.recorder_ops import CalibrationRef as _CalibrationRef
from spectrogui.core.session.recorder_ops import Control as _Control
from spectrogui.core.session.recorder_stats import RecordingStats
from spectrogui.core.session.recorder_writer import RecordingWriter
from spectrogui.core.session.store import Session
from spectrogui.core.session.timeline import TimelineTrial, TrialTimeline

log = logging.getLogger(__name__)

__all__ = ["Recorder", "RecorderError", "RecordingStats", "TRIAL_STOP_STATUSES"]

#: Statuses :meth:`Recorder.stop_trial` accepts (a trial without a stop reads "interrupted").
TRIAL_STOP_STATUSES = ("completed", "aborted", "failed")


class RecorderError(RuntimeError):
    """A recorder request that cannot be done now; ``str(err)`` is one line for the operator."""


class Recorder:
    """Records every sample of ``hub`` into ``session`` on a writer thread.

    ``commit_interval_s``: longest time between two commits while data arrives (s).
    ``max_batch_rows`` / ``max_batch_bytes``: commit sooner once a batch holds this many
    rows or (estimated) bytes. ``frame_rate_hz``: camera frames stored per second, one
    number for every camera or ``{stream: hz}``; ``None`` or 0 stores every frame.
    ``jpeg_quality``: 0-100 for ``cv2.imencode``. ``retry_interval_s``: first wait before
    retrying a failed write (doubling up to 2 s). ``on_commit(committed)`` is called on the
    writer thread after each commit with this recorder's committed counts per stream.
    ``timeline``: the :class:`TrialTimeline` it writes (a new one by default; one timeline
    may serve several recorders one after the other, never two at once).
    ``max_pending_bytes``: while writes fail, at most this much (estimated) waits in memory;
    beyond it recording into the file stops as for a full disk.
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
        timeline: TrialTimeline | None = None,
        max_pending_bytes: int = 256_000_000,
        trial_roll_s: float | None = None,
    ) -> None:
        if trial_roll_s is not None and not 0 <= float(trial_roll_s) < math.inf:
            raise ValueError(f"trial_roll_s must be 0 or more seconds, not {trial_roll_s!r}")
        if not commit_interval_s > 0:
            raise ValueError(f"commit_interval_s must be > 0, not {commit_interval_s!r}")
        self.hub = hub
        self.session = session
        self.jpeg_quality = int(jpeg_quality)
        #: Trials and phases on the hub's clock, written as the controls are called.
        self.timeline = timeline if timeline is not None else TrialTimeline()
        # ``received`` is written only by each stream's reader thread (under ``_in_lock``).
        self._received = dict.fromkeys(hub.streams, 0)
        self._queue: deque = deque()
        self._in_lock = threading.Lock()  # the hub callback vs. stop()
        self._ctl_lock = threading.Lock()  # control stamps vs. the writer's horizon
        self._writer = RecordingWriter(
            hub,
            session,
            self.timeline,
            self._queue,
            self._ctl_lock,
            self._received,
            commit_interval_s=commit_interval_s,
            max_batch_rows=max_batch_rows,
            max_batch_bytes=max_batch_bytes,
            frame_rate_hz=frame_rate_hz,
            jpeg_quality=jpeg_quality,
            retry_interval_s=retry_interval_s,
            on_commit=on_commit,
            max_pending_bytes=max_pending_bytes,
            on_disk_full=self._disk_filled,
            trial_roll_s=trial_roll_s,
        )
        self._accepting = False  # samples (under _in_lock)
        self._controls_open = False  # controls (under _ctl_lock)
        self._thread: threading.Thread | None = None
        self._subscription = None
        self._started = False
        # the open trial, if this recorder opened it (under _ctl_lock)
        self._open_trial: TimelineTrial | None = None

    @property
    def commit_interval_s(self) -> float:
        """Longest time between two commits while data arrives (s)."""
        return self._writer.commit_interval_s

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
        self._writer.prepare()
        self._started = True
        with self._ctl_lock:
            self._controls_open = True
            self._writer.started_ns = time.monotonic_ns()
        with self._in_lock:
            self._accepting = not self._writer.disk_full  # a disk full at the start: no samples
        self._thread = threading.Thread(
            target=self._writer.run, name="session-recorder", daemon=False
        )
        self._thread.start()
        self._subscription = self.hub.subscribe(self._on_sample)

    def stop(self, timeout_s: float = 10.0) -> bool:
        """Stop receiving, stop an open trial as "aborted", write everything queued, and end
        the writer thread.

        Returns False after a full disk stopped the recording (see :attr:`disk_full`).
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
        with self._ctl_lock:
            self._writer.stop_deadline = time.monotonic() + max(0.0, timeout_s)
            if self._writer.disk_full:  # only the stop row is left to try; do not wait
                self._writer.stop_deadline = min(self._writer.stop_deadline, time.monotonic() + 2.0)
            self._controls_open = False
            self._writer.stopping = True
            if self.timeline.phase is not None:  # no grasp phase once nothing is recorded
                self.timeline.set_phase(None)
        self._writer.wake.set()
        self._thread.join(max(0.0, timeout_s) + 2.0)
        self._writer.release_reserve()
        if self._thread.is_alive():  # pragma: no cover - only a hung disk gets here
            log.error("recorder writer did not stop within %.1f s", timeout_s)
            return False
        return self.queue_depth == 0 and not self._writer.failing and not self._writer.disk_full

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

    def _disk_filled(self, message: str) -> None:
        """Writer thread, once recording into the file stops (disk full): take no more
        samples, and stop the open trial now as "failed" (its stop is queued like any
        control, so it keeps its place among the controls before it)."""
        with self._in_lock:
            self._accepting = False
        with self._ctl_lock:
            ref, self._open_trial = self._open_trial, None
            if ref is not None and self.timeline.open_trial is ref:
                t_ns = self.timeline.stop_trial().stop_ns
                args = {"status": "failed", "reason": message}
                self._queue.append(_Control("stop", t_ns, args, ref, None))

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
            if need_trial is False and self.timeline.open_trial is not None:
                raise RecorderError("a trial is already open; stop it before starting another.")
            # Trial and phase boundaries are stamped by the timeline (under its lock), so a
            # lookup of any earlier instant already sees them.
            if op == "start":
                ref = self._open_trial = self.timeline.start_trial()
                t_ns = ref.start_ns
            elif op == "stop":
                ref, self._open_trial = self._open_trial, None
                t_ns = self.timeline.stop_trial().stop_ns
            elif op == "phase":
                t_ns = self.timeline.set_phase(args["name"])
            else:
                t_ns = time.monotonic_ns()
            item = _Control(op, t_ns, args, ref, future)
            self._queue.append(item)
        if future is not None:
            self._writer.wake.set()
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
            None,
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
            why = self._writer.last_error or "the writer is busy"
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
        return self.timeline.phase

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

    def set_trial_attributes(self, attributes: dict[str, Any]) -> None:
        """Add ``attributes`` (JSON-serialisable ``{name: value}``) to the open trial's
        attributes (``info --json`` shows them per trial), with the next commit. Returns at
        once; raises :class:`RecorderError` if no trial is open."""
        with self._ctl_lock:
            ref = self._open_trial
        self._enqueue("attributes", {"values": dict(attributes)}, ref, need_trial=True)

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

    def add_prediction(self, prediction: LivePrediction) -> None:
        """Store the live classifier's output for one spectrum (the recorder is a
        :class:`~spectrogui.core.session.predictions.PredictionSink`): it belongs to the
        trial in force at the spectrum's arrival ``prediction.t_ns``, and its model is named
        in the file with its first prediction. Written by the writer thread with its batch.
        Returns at once; dropped when the recorder is not recording."""
        m = prediction.model
        try:
            self._enqueue(
                "prediction",
                {
                    "t_ns": int(prediction.t_ns),
                    "seq": int(prediction.spectrum_seq),
                    "model": (str(m.model_id), str(m.name), [str(c) for c in m.classes]),
                    "p": np.asarray(prediction.probabilities, dtype=np.float32),
                    "b": np.asarray(prediction.belief, dtype=np.float32),
                    "decision": prediction.decision,
                },
            )
        except RecorderError:
            pass  # not recording (any more): nothing to store it in

    @property
    def last_trial_start_ns(self) -> int | None:
        """Start time (monotonic ns) of the latest trial started, None before the first."""
        return self.timeline.last_trial_start_ns

    # -- reporting (any thread) ------------------------------------------------------------------
    @property
    def received(self) -> dict[str, int]:
        """Samples received from the hub per stream since :meth:`start`."""
        return dict(self._received)

    @property
    def committed(self) -> dict[str, int]:
        """Samples committed to the file per stream since :meth:`start` (decimated frames
        not included)."""
        return dict(self._writer.committed)

    @property
    def decimated(self) -> dict[str, int]:
        """Camera frames skipped on purpose by ``frame_rate_hz``, per stream."""
        return dict(self._writer.decimated)

    @property
    def between_trials(self) -> dict[str, int]:
        """Samples per stream left out because they came between trials (outside their
        pre/post roll; trials-only recording), plus those still in the pre-roll buffer."""
        return self._writer.between_trials

    @property
    def queue_depth(self) -> int:
        """Samples received but not committed yet (in the queue or the pending batch)."""
        return self._writer.queue_depth

    @property
    def commit_latency(self) -> tuple[float, float]:
        """(p50, p99) duration of a commit transaction in ms over the last 1024 commits."""
        return self._writer.commit_latency()

    @property
    def last_error(self) -> str | None:
        """The most recent write failure as one line, None if writing never failed."""
        return self._writer.last_error

    @property
    def failing(self) -> bool:
        """True while the latest write attempt failed (samples wait in memory)."""
        return self._writer.failing

    def bytes_written(self) -> int:
        """Size in bytes of the session file plus its WAL."""
        return self._writer.bytes_written()

    def stats(self) -> RecordingStats:
        """A :class:`RecordingStats` snapshot (cheap: call it at a few Hz)."""
        w = self._writer
        p50, p99 = w.commit_latency()
        size, rate = w.write_rate()
        return RecordingStats(
            running=self.running,
            queue_depth=self.queue_depth,
            received=self.received,
            committed=self.committed,
            decimated=self.decimated,
            commits=w.commits,
            commit_p50_ms=p50,
            commit_p99_ms=p99,
            bytes_written=size,
            mb_per_s=rate,
            trial_id=self.trial_id,
            phase=self.phase,
            last_error=w.last_error,
            failing=w.failing,
            disk_warning=w.disk_warning,
            disk_full=w.disk_full,
            dropped={k: v for k, v in w.dropped.items() if v},
        )

    @property
    def disk_full(self) -> str:
        """One line naming the disk once it filled and recording into the file stopped,
        else ""."""
        return self._writer.disk_full
