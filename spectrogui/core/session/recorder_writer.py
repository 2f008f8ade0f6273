"""The recorder's writer thread: from the queue into the session file, in batches.

:class:`RecordingWriter` is the one user of the session while a
:class:`~spectrogui.core.session.recorder.Recorder` records. Its thread drains the queue the
hub's callback and the recorder's controls fill: controls first, in order, then the samples
that arrived before the *horizon* (the time read under the control lock, so no control
stamped earlier can still be on its way). Each sample goes to the trial and phase the
:class:`~spectrogui.core.session.timeline.TrialTimeline` says were in force at its arrival;
frames through :class:`~spectrogui.core.session.frames.FrameDecimator` and
:class:`~spectrogui.core.session.frames.JpegEncoder`; rows into a
:class:`~spectrogui.core.session.recorder_batch.Batch`, committed with the recorder's
progress in one transaction. A commit is due ``commit_interval_s`` after the *arrival* of
the oldest uncommitted item, less half the interval (more when commits lately take longer),
so a sample is committed within the interval even when commits are slow or the thread is
starved; spectra and states are staged before frames, whose JPEG encoding yields to a
commit that is due; after a commit the session folds its WAL into
the main file once a second (``Session.checkpoint_if_due``, in a child process that also
folds it after a crash). A failed write keeps the batch
and retries (waiting ``retry_interval_s``, doubling up to 2 s). Every 0.5 s it also registers
newly opened devices, records device errors and losses as events, and checks the free space
of the session's disk.

A full disk is not retried: once the :class:`~.disk_space.FreeSpaceMonitor` says it is
nearly gone, a write fails for lack of space, or failing writes have piled up more than
``max_pending_bytes`` in memory, recording into the file stops (:attr:`disk_full` names the
disk): the recorder takes no more samples and stops its open trial as "failed"
(``on_disk_full``), the samples not yet written are counted as ``dropped`` and released, and
a 256 kB :class:`~.disk_space.SpaceReserve` is given back to make room for the trial's stop
and the error event.

Counters and reports (``committed``, ``decimated``, ``unstored``, ``dropped``,
``last_error``, ``failing``, ``disk_warning``, ``disk_full``, ``commits``, :meth:`RecordingWriter.commit_latency`) are written by the writer
thread only and may be read from any thread.

Trials-only recording (``trial_roll_s`` set): a sample is stored only when it arrived within
``trial_roll_s`` before a trial's start and after its stop; others wait in a per-stream
pre-roll buffer (stored if a trial starts within the roll) and are then counted in
:attr:`RecordingWriter.between_trials`. A frame kept as a snapshot is stored anyway.
"""

from __future__ import annotations

import dataclasses
import errno
import logging
import math
import os
import sqlite3
import threading
import time
from collections import deque
from collections.abc import Callable, Mapping
from concurrent.futures import Future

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
from spectrogui.core.session.disk_space import FreeSpaceMonitor, SpaceReserve, disk_name
from spectrogui.core.session.errors import SessionError
from spectrogui.core.session.frames import FrameDecimator, JpegEncoder
from spectrogui.core.session.recorder_batch import Batch
from spectrogui.core.session.recorder_ops import CalibrationRef, Control, run_op
from spectrogui.core.session.recorder_stats import Window
from spectrogui.core.session.store import Session
from spectrogui.core.session.timeline import TimelineTrial, TrialTimeline
from spectrogui.devices.base import DeviceError, FrameReading

log = logging.getLogger(__name__)

__all__ = ["RecordingWriter", "one_line"]

#: Kind of each hub stream in the session's ``streams`` table.
_STREAM_KINDS = {
    SPECTRUM: "spectrum",
    SCENE: "frame",
    ENDOSCOPE: "frame",
    GRIPPER: "gripper",
    ARM: "arm",
}

_FOREVER = 2**63 - 1
_NEVER = -(2**63)


def one_line(err: BaseException) -> str:
    """An exception as one line of text (its type name when it has no message)."""
    text = " ".join(str(err).split())
    return text or type(err).__name__


def _is_disk_full(err: BaseException) -> bool:
    """A write error that means no space is left (SQLITE_FULL, ENOSPC, EDQUOT)."""
    if isinstance(err, OSError) and err.errno in (errno.ENOSPC, errno.EDQUOT):
        return True
    code = getattr(err, "sqlite_errorcode", None)
    return code == sqlite3.SQLITE_FULL or "disk is full" in str(err)


class RecordingWriter:
    """Writes what ``queue`` receives into ``session`` (see the module docstring).

    ``queue``: the recorder's queue of samples and :class:`Control` items; ``ctl_lock``:
    the lock under which controls are stamped and queued; ``received``: samples received per
    stream (written by the hub's reader threads), for :attr:`queue_depth`. The other
    arguments are the :class:`~spectrogui.core.session.recorder.Recorder`'s, and
    ``on_disk_full(message)``: called on the writer thread once recording into the file
    stops (the recorder stops taking samples and queues the stop of its open trial as
    "failed").

    The recorder sets ``started_ns`` (trials from then on are this recording's, under
    ``ctl_lock``), ``stopping`` (under ``ctl_lock``) and ``stop_deadline`` (monotonic s),
    and sets :attr:`wake` to make the thread look at the queue at once.
    """

    def __init__(
        self,
        hub: AcquisitionHub,
        session: Session,
        timeline: TrialTimeline,
        queue: deque,
        ctl_lock: threading.Lock,
        received: dict[str, int],
        *,
        commit_interval_s: float,
        max_batch_rows: int,
        max_batch_bytes: int,
        frame_rate_hz: float | Mapping[str, float] | None,
        jpeg_quality: int,
        retry_interval_s: float,
        on_commit: Callable[[dict[str, int]], None] | None,
        max_pending_bytes: int = 256_000_000,
        on_disk_full: Callable[[str], None] | None = None,
        trial_roll_s: float | None = None,
    ) -> None:
        self.hub = hub
        self.session = session
        self.timeline = timeline
        self._queue = queue
        self._ctl_lock = ctl_lock
        self._received = received
        self.commit_interval_s = float(commit_interval_s)
        self.max_batch_rows = int(max_batch_rows)
        self.max_batch_bytes = int(max_batch_bytes)
        self.retry_interval_s = float(retry_interval_s)
        self.on_commit = on_commit
        self.max_pending_bytes = int(max_pending_bytes)
        self._on_disk_full = on_disk_full
        self._jpeg = JpegEncoder(jpeg_quality)
        streams = list(hub.streams)
        self._frames = FrameDecimator(streams, frame_rate_hz)
        self.wake = threading.Event()
        self.started_ns: int | None = None
        self.stopping = False
        self.stop_deadline = math.inf
        # counters per stream
        self.committed = dict.fromkeys(streams, 0)
        self.decimated = self._frames.decimated
        self.unstored = dict.fromkeys(streams, 0)
        self.dropped = dict.fromkeys(streams, 0)  # released unwritten: the disk was full
        self._base: dict[str, int] = dict.fromkeys(streams, 0)
        # Trials-only recording: samples outside [keep_from, keep_until) wait in a pre-roll
        # buffer of roll_ns per stream, then are counted in _outside.
        self._roll_ns = None if trial_roll_s is None else int(float(trial_roll_s) * 1e9)
        self._preroll: dict[str, deque[Sample]] = {s: deque() for s in streams}
        self._keep_from_ns = _FOREVER
        self._keep_until_ns = _NEVER
        self._outside = dict.fromkeys(streams, 0)
        # batch state
        self._staging: dict[str, deque[Sample]] = {s: deque() for s in streams}
        self._batch = Batch(streams)
        self._batch_oldest_ns: int | None = None  # arrival of the oldest uncommitted item
        self._recent_commit_s: deque[float] = deque(maxlen=16)
        self._trial: TimelineTrial | None = None  # in force after the last control applied
        self._models: set[str] = set()  # model ids named in the file by this recording
        self._futures: list[tuple[Future, TimelineTrial]] = []
        self._urgent = False
        self._calibration: CalibrationRef | None = None
        self._registered: dict[str, tuple] = {}
        self._last_device_check = 0.0
        self._device_errors: dict[str, str] = {}
        self._device_lost: dict[str, int] = {}
        self._fail_since: float | None = None
        self._retry_wait = self.retry_interval_s
        # reporting
        self._latency = Window()
        self.commits = 0
        self.last_error: str | None = None
        self.failing = False
        self._sizes: deque[tuple[float, int]] = deque(maxlen=64)
        # the session's disk
        self._disk: FreeSpaceMonitor | None = None
        self._reserve: SpaceReserve | None = None
        self.disk_warning = ""
        self.disk_full = ""

    def prepare(self) -> None:
        """Before the thread starts: load OpenCV, declare the streams and note the rows the
        file holds already. SessionError if the file cannot be written."""
        s = self.session
        self._jpeg.load()  # here, so the writer thread does not stall on importing OpenCV
        try:
            counts = s.counts()
            self.register_streams(immediate=True)
            s.commit()
        except sqlite3.Error as err:
            try:
                s.conn.rollback()
            except sqlite3.Error:
                pass
            raise SessionError(s.path, f"cannot be recorded into ({one_line(err)}).") from None
        for name in self._base:
            self._base[name] = int(counts.get(name, 0))
        self.size_sample()
        self._disk = FreeSpaceMonitor(s.path)
        self._reserve = SpaceReserve(s.path)
        self._check_disk()

    def release_reserve(self) -> None:
        """Give back the space reserve (the recorder calls it once the thread has ended)."""
        if self._reserve is not None:
            self._reserve.release()

    # -- reporting (any thread) ----------------------------------------------------------------
    @property
    def between_trials(self) -> dict[str, int]:
        """Samples per stream left out because they came between trials (outside their
        pre/post roll; trials-only recording), plus those still in the pre-roll buffer."""
        return {k: v + len(self._preroll.get(k, ())) for k, v in list(self._outside.items())}

    @property
    def queue_depth(self) -> int:
        """Samples received but not committed yet (in the queue or the pending batch)."""
        r, c, d, u, x = self._received, self.committed, self.decimated, self.unstored, self.dropped
        o = self.between_trials  # left out on purpose (trials-only recording)
        return sum(
            max(0, r[s] - c.get(s, 0) - d.get(s, 0) - u.get(s, 0) - x.get(s, 0) - o.get(s, 0))
            for s in list(r)
        )

    def commit_latency(self) -> tuple[float, float]:
        """(p50, p99) duration of a commit transaction in ms over the last 1024 commits."""
        return self._latency.percentiles()

    def bytes_written(self) -> int:
        """Size in bytes of the session file plus its WAL."""
        total = 0
        for suffix in ("", "-wal"):
            try:
                total += os.stat(f"{self.session.path}{suffix}").st_size
            except OSError:
                pass
        return total

    def write_rate(self) -> tuple[int, float]:
        """(file size in bytes, its growth in MB/s over the last two seconds or so)."""
        size = self.bytes_written()
        now = time.monotonic()
        ref = None
        for ref in reversed(list(self._sizes)):  # the newest sample at least 2 s old
            if now - ref[0] >= 2.0:
                break
        dt = 0.0 if ref is None else now - ref[0]
        rate = (size - ref[1]) / dt / 1e6 if dt > 0 else 0.0
        return size, max(0.0, rate)

    # -- the thread ----------------------------------------------------------------------------
    def _commit_due(self) -> bool:
        """True once the oldest uncommitted item arrived ``commit_interval_s`` ago, less a
        margin for the commit itself and a starved thread: half the interval, or more when
        commits lately take longer (the 90th percentile of the last 16, plus 30 ms for the
        loop's wake-up), at most three quarters of it."""
        oldest = self._batch_oldest_ns
        if oldest is None:
            return False
        recent = sorted(self._recent_commit_s)
        took = recent[(len(recent) * 9) // 10] if recent else 0.0
        interval = self.commit_interval_s
        margin = min(0.75 * interval, max(interval / 2, took + 0.03))
        return time.monotonic_ns() >= oldest + int((interval - margin) * 1e9)

    def run(self) -> None:
        """The writer thread: drain, batch and commit until stopped (the recorder starts it)."""
        next_try = 0.0
        while True:
            with self._ctl_lock:
                stopping = self.stopping
                horizon = _FOREVER if stopping else time.monotonic_ns()
            try:
                self._drain(horizon)
                now = time.monotonic()
                if now - self._last_device_check >= 0.5 and not stopping:
                    self._last_device_check = now
                    self._check_devices()
                    self._check_disk()
                elif stopping and self._last_device_check >= 0:
                    # Identities of devices that opened since the last check go in too,
                    # however short the recording (a loaded machine checks late).
                    self._last_device_check = -1.0
                    self.register_streams()
            except Exception as err:  # a bug here must not end the recording silently
                log.exception("recorder: unexpected error while preparing a batch")
                self.last_error = f"recorder error: {one_line(err)}"
            now = time.monotonic()
            if self.failing and self._batch.nbytes > self.max_pending_bytes:
                self._stop_for_full_disk(
                    f"writing to {self.session.path} keeps failing ({self.last_error}) and "
                    f"{self._batch.nbytes / 1e6:.0f} MB wait in memory: recording into the file "
                    "stopped; everything committed is kept."
                )
            pending = self._batch.pending
            if pending and self._batch_oldest_ns is None:  # ops the writer added itself
                self._batch_oldest_ns = time.monotonic_ns()
            due = (
                self._commit_due()
                or self._urgent
                or stopping
                or self._batch.rows >= self.max_batch_rows
                or self._batch.nbytes >= self.max_batch_bytes
            )
            if pending and due and now >= next_try:
                if self._flush():
                    next_try = 0.0
                else:
                    next_try = time.monotonic() + self._retry_wait
                    self._retry_wait = min(2.0, self._retry_wait * 2)
            if stopping:
                done = (
                    not self._queue and not self._batch.pending and not any(self._staging.values())
                )
                if done or time.monotonic() >= self.stop_deadline:
                    break
                if self.failing:
                    time.sleep(min(0.05, max(0.0, next_try - time.monotonic())))
                continue
            wait = 0.05 if self.failing else 0.02
            self.wake.wait(wait)
            self.wake.clear()
        if self._batch.pending:
            log.error(
                "recorder stopped with %d samples unwritten: %s", self.queue_depth, self.last_error
            )

    def _drain(self, horizon: int) -> None:
        """Move queued items into the batch: controls first in order, then the samples
        that arrived before ``horizon`` (later ones wait: a control stamped before them may
        still be on its way)."""
        q = self._queue
        staging = self._staging
        if self._batch_oldest_ns is None:
            # Arrival order: the oldest is first in the queue and in each stream's staging.
            heads = [st[0].t_ns for st in staging.values() if st]
            if q:
                heads.append(q[0].t_ns)
            if heads:
                self._batch_oldest_ns = min(heads)
        for _ in range(len(q)):
            item = q.popleft()
            if type(item) is Control:
                self._apply_control(item)
            else:
                st = staging.get(item.stream)
                if st is None:
                    st = staging[item.stream] = deque()
                st.append(item)
        # Spectra and states first (cheap), then frames (JPEG encoding is the slow part):
        # once a commit is due, the frames left wait for the next pass, so a starved thread
        # still commits the spectra on time.
        frames = []
        for name, st in staging.items():
            if _STREAM_KINDS.get(name) == "frame":
                frames.append(st)
                continue
            while st and st[0].t_ns < horizon:
                self._add_sample(st.popleft())
        for st in frames:
            while st and st[0].t_ns < horizon:
                if horizon != _FOREVER and self._batch.pending and self._commit_due():
                    return
                self._add_sample(st.popleft())

    def _state_at(self, t_ns: int) -> tuple[TimelineTrial | None, str | None]:
        """The trial of this recording and the phase in force at ``t_ns`` (a shared
        timeline also holds the trials of earlier recordings: those are not in this file)."""
        m = self.timeline.at(t_ns)
        if m is None:
            return None, None
        trial = m.trial
        if trial is not None and (self.started_ns is None or trial.start_ns < self.started_ns):
            trial = None
        return trial, m.phase

    def _trial_at(self, t_ns: int) -> TimelineTrial | None:
        return self._state_at(t_ns)[0]

    def _apply_control(self, c: Control) -> None:
        ops = self._batch.ops
        t = c.t_ns
        if c.op == "start":
            self._trial = c.ref
            if self._roll_ns is not None:
                self._open_roll(t)
            self._ops_start(c)
        elif c.op == "stop":
            self._trial = None
            if self._roll_ns is not None:
                self._keep_until_ns = t + self._roll_ns
            ops.append(("stop", c.ref, t, c.args["status"], c.args["reason"]))
        elif c.op == "phase":
            trial = self._trial_at(t)
            if trial is not None and c.args["name"] is not None:
                ops.append(("phase", trial, c.args["name"], t))
        elif c.op == "event":
            a = c.args
            ops.append(("event", self._trial_at(t), a["kind"], a["message"], a["stream"], t))
        elif c.op == "calibration":
            self._calibration = c.ref
            ops.append(("calibration", c.ref, c.args["data"], t))
        elif c.op == "label":
            ops.append(("label", c.ref, c.args))
        elif c.op == "attributes":
            ops.append(("attributes", c.ref, c.args["values"]))
        elif c.op == "keep_frame":
            stream, seq = str(c.args["stream"]), int(c.args["seq"])
            sample = self._frames.keep(stream, seq)
            if sample is None:  # trials-only: perhaps held back in the pre-roll buffer
                waiting = self._preroll.get(stream, ())
                sample = next((smp for smp in waiting if smp.seq == seq), None)
                if sample is not None:
                    waiting.remove(sample)
            if sample is not None:
                self._store_sample(sample)
        elif c.op == "meta":
            ops.append(("meta", c.args["key"], c.args["value"]))
        elif c.op == "model":
            self._name_model(c.args["model_id"], c.args["name"], c.args["classes"])
        elif c.op == "prediction":
            a = c.args
            self._name_model(*a["model"])
            trial = self._trial_at(a["t_ns"])
            row = (a["t_ns"], a["seq"], a["model"][0], a["p"], a["b"], a["decision"])
            ops.append(("prediction", trial, *row))

    def _ops_start(self, c: Control) -> None:
        self._batch.ops.append(("start", c.ref, c.t_ns, c.args, self._calibration))
        phase = self.timeline.phase_at(c.t_ns)
        if phase is not None:  # the phase in force is the trial's phase at its start
            self._batch.ops.append(("phase", c.ref, phase, c.t_ns))
        if c.future is not None:
            self._futures.append((c.future, c.ref))
            self._urgent = True

    def _name_model(self, model_id: str, name: str, classes) -> None:
        if model_id not in self._models:
            self._models.add(model_id)
            self._batch.ops.append(("model", model_id, name, classes))

    def _open_roll(self, start_ns: int) -> None:
        """A trial starts at ``start_ns``: keep from its pre-roll on, and store the buffered
        samples of the pre-roll (the older ones are counted as between trials)."""
        self._keep_from_ns = start_ns - self._roll_ns
        self._keep_until_ns = _FOREVER
        for stream, buf in self._preroll.items():
            while buf:
                sample = buf.popleft()
                if sample.t_ns >= self._keep_from_ns and not self.disk_full:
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
            or self._frames.wanted(s.stream, s.seq)
        ):
            self._store_sample(s)
            return
        buf = self._preroll.setdefault(s.stream, deque())
        buf.append(s)
        while buf[0].t_ns < s.t_ns - roll:
            buf.popleft()
            self._outside[s.stream] = self._outside.get(s.stream, 0) + 1

    def _store_sample(self, s: Sample) -> None:
        batch = self._batch
        trial, phase = self._state_at(s.t_ns)
        if isinstance(s.data, FrameReading):
            if not self._frames.admit(s):
                return
            jpeg = self._jpeg.encode(s.data.image)
            if jpeg is None:
                self.unstored[s.stream] += 1
                msg = f"frame {s.seq} could not be JPEG-encoded; not stored."
                batch.ops.append(("event", trial, "error", msg, s.stream, s.t_ns))
                return
            batch.add_frame(s, trial, jpeg)
        elif not batch.add_sample(s, trial, phase):
            self.unstored[s.stream] = self.unstored.get(s.stream, 0) + 1
            if self.unstored[s.stream] == 1:
                kind = type(s.data).__name__
                msg = f"samples of type {kind} cannot be stored; not recorded."
                batch.ops.append(("event", trial, "error", msg, s.stream, s.t_ns))

    def register_streams(self, immediate: bool = False) -> None:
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
            prev = self._registered.get(name)
            if prev == key or (ident_d is None and prev is not None and prev[0] != "None"):
                continue  # a device closed (e.g. the hub stopped first) keeps its identity
            self._registered[name] = key
            op = ("stream", name, _STREAM_KINDS.get(name, "unknown"), ident_d, wl)
            if immediate:
                run_op(self.session, op, {})
            else:
                self._batch.ops.append(op)

    def _check_devices(self) -> None:
        """Register newly opened devices; record device errors and losses as events."""
        self.register_streams()
        now = time.monotonic_ns()
        trial = self._trial  # as far as the controls are applied (its start is in the batch)
        ops = self._batch.ops
        for name, st in self.hub.stats().items():
            if st.error and st.error != self._device_errors.get(name, ""):
                ops.append(("event", trial, "error", st.error, name, now))
            self._device_errors[name] = st.error
            lost = self._device_lost.get(name, 0)
            if st.lost > lost:
                ops.append(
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
        batch = self._batch
        new_ids: dict = {}
        t0 = time.perf_counter()
        try:
            batch.write(s, new_ids)
            progress = {
                name: self._base.get(name, 0) + self.committed.get(name, 0) + n
                for name, n in batch.counts.items()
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
        for name, n in batch.counts.items():
            self.committed[name] = self.committed.get(name, 0) + n
        batch.clear()
        self._batch_oldest_ns = None
        self._urgent = False
        self.commits += 1
        futures, self._futures = self._futures, []
        for future, ref in futures:
            if not future.done():
                future.set_result(ref.id)
        if self.failing:
            down = time.monotonic() - (self._fail_since or time.monotonic())
            self.failing = False
            self._fail_since = None
            self._retry_wait = self.retry_interval_s
            log.info("recorder: writing works again after %.1f s; nothing lost", down)
            batch.ops.append(
                (
                    "event",
                    self._trial,
                    "warning",
                    f"writing failed for {down:.1f} s ({self.last_error}); "
                    "recovered, no samples lost.",
                    "",
                    time.monotonic_ns(),
                )
            )
            self._urgent = True
        self.size_sample()
        s.checkpoint_if_due()  # the main file alone stays within ~1 s of what is committed
        self._recent_commit_s.append(time.perf_counter() - t0)
        if self.on_commit is not None:
            try:
                self.on_commit(dict(self.committed))
            except Exception:
                log.exception("recorder: on_commit callback failed")
        return True

    def _check_disk(self) -> None:
        """Warn once when the disk runs low; stop recording into the file when it is full."""
        if self._disk is None or self.disk_full:
            return
        state = self._disk.check()
        if state.level == "full":
            self._stop_for_full_disk(state.message)
        elif state.level == "low" and not self.disk_warning:
            self.disk_warning = state.message
            log.warning("recorder: %s", state.message)
            self._batch.ops.append(
                ("event", self._trial, "warning", state.message, "", time.monotonic_ns())
            )
        elif state.level == "ok":
            self.disk_warning = ""

    def _stop_for_full_disk(self, message: str) -> None:
        """Stop acquiring into the file: no more samples are taken, those not yet written are
        released (counted as dropped), the open trial ends "failed"; the trial stop and
        events still go in if the file takes them, and everything committed stays."""
        if self.disk_full:
            return
        self.disk_full = message
        log.error("recorder: %s", message)
        with self._ctl_lock:
            if self.stopping:  # only the stop row is left to try: do not wait on the disk
                self.stop_deadline = min(self.stop_deadline, time.monotonic() + 2.0)
        if self._reserve is not None:
            self._reserve.release()  # room for the trial's stop and this event
        if self._on_disk_full is not None:
            self._on_disk_full(message)  # no more samples; the trial's stop is queued
        self._drain(_FOREVER)  # controls queued so far (a stop, a phase) keep their order
        self._release_samples()
        self._batch.ops.append(("event", None, "error", message, "", time.monotonic_ns()))
        self._urgent = True

    def _release_samples(self) -> None:
        """Forget every sample not yet written (disk full): memory stays bounded."""
        for st in self._staging.values():
            for smp in st:
                self.dropped[smp.stream] = self.dropped.get(smp.stream, 0) + 1
            st.clear()
        for name, n in self._batch.drop_samples().items():
            self.dropped[name] = self.dropped.get(name, 0) + n

    def _write_failed(self, err: BaseException) -> None:
        if _is_disk_full(err):
            self._stop_for_full_disk(
                f"{disk_name(self.session.path)} is full ({one_line(err)}): recording into "
                f"{self.session.path.name} stopped; everything committed is kept."
            )
        message = (
            f"cannot write to {self.session.path}: {one_line(err)}; keeping "
            f"{self.queue_depth} samples in memory and retrying."
        )
        if not self.failing:
            log.error("recorder: %s", message)
            self._fail_since = time.monotonic()
        self.failing = True
        self.last_error = message

    def size_sample(self) -> None:
        self._sizes.append((time.monotonic(), self.bytes_written()))
