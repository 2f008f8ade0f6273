"""The review's traffic with the session file: every read and annotation is a job on the
:class:`~.worker.SessionWorker`; answers come back as signals on the GUI thread.

The controller coalesces what the user asks faster than the file answers: only the newest
wanted trial is loaded next, at most one frame per camera is decoded at a time, and a poll
for a live recording is skipped while the previous one runs.
"""

from __future__ import annotations

import logging
from collections import OrderedDict
from pathlib import Path

import numpy as np
from PySide6 import QtCore

from spectrogui.core.review import (
    RAW,
    SessionFollower,
    SessionSummary,
    TrialData,
    class_overview,
    load_trial,
    summarize,
)
from spectrogui.core.session import Session, default_author
from spectrogui.core.taxonomy.classes import Taxonomy
from spectrogui.ui.review.worker import SessionWorker

log = logging.getLogger(__name__)

__all__ = ["ReviewController"]

FRAME_CACHE = 48
#: After this many polls that found nothing, poll only every SLOW_EVERY-th tick.
QUIET_AFTER = 10
SLOW_EVERY = 5


class ReviewController(QtCore.QObject):
    """Opens ``path`` and serves the review window.

    Signals: ``opened(summary)``; ``openFailed(message)``; ``trialsChanged(list)`` (the
    trial list after a poll or an annotation); ``trialLoaded(TrialData)``;
    ``frameReady(stream, frame_id, rgb)``; ``overviewReady(variety, ClassOverview)``;
    ``decisionsReady(list of ClassDecisions)`` (adaptive trials per class);
    ``message(text)`` for the status line; ``annotated(list_name, text)`` after a write
    succeeded (``list_name``: "history", "exclusions" or "notes"); ``undoChanged(text)``
    when what :meth:`undo` would take back changed ("" when nothing).

    Relabels and exclusions made in this review are kept on an undo stack: :meth:`undo`
    (Edit > Undo, Ctrl+Z) reverts the newest, as revert events in the file's history.
    """

    opened = QtCore.Signal(object)
    openFailed = QtCore.Signal(str)
    trialsChanged = QtCore.Signal(object)
    trialLoaded = QtCore.Signal(object)
    frameReady = QtCore.Signal(str, int, object)
    overviewReady = QtCore.Signal(str, object)
    decisionsReady = QtCore.Signal(object)
    message = QtCore.Signal(str)
    annotated = QtCore.Signal(str, str)
    undoChanged = QtCore.Signal(str)

    def __init__(
        self,
        path: str | Path,
        taxonomy: Taxonomy,
        *,
        author: str | None = None,
        read_only: bool | None = None,
        parent: QtCore.QObject | None = None,
    ) -> None:
        super().__init__(parent)
        self.path = Path(path)
        self.read_only = read_only
        self.taxonomy = taxonomy
        self.author = author or default_author()
        self.worker = SessionWorker(self)
        self.worker.failed.connect(self.message)
        self.follower = SessionFollower()  # used on the worker thread only
        self.summary: SessionSummary | None = None
        self.kind = RAW
        self.data: TrialData | None = None
        self._wanted_trial: int | None = None
        self._loading = False
        self._reload = False
        self._polling = False
        self._quiet_polls = 0
        self._ticks = 0
        self._frames: OrderedDict[int, np.ndarray] = OrderedDict()
        self._decoding: dict[str, int] = {}
        self._frame_wanted: dict[str, int] = {}
        self._closed = False
        #: (what was done, revert(session, result), list name, result) newest last.
        self._undo: list[tuple[str, object, str, object]] = []

    # -- opening -----------------------------------------------------------------------------
    def open(self) -> None:
        """Open the file and read its summary (answers with ``opened`` or ``openFailed``)."""

        def job(_none):
            session = self.worker.session
            summary = summarize(session)
            self.follower.reset(summary.trials)
            return summary

        self.worker.open(
            self.path,
            lambda _s: self.worker.submit(
                job, self._opened, lambda e: self.openFailed.emit(str(e))
            ),
            lambda e: self.openFailed.emit(str(e)),
            read_only=self.read_only,
        )

    def _opened(self, summary: SessionSummary) -> None:
        self.summary = summary
        self.opened.emit(summary)

    @property
    def writable(self) -> bool:
        """Whether annotations can be written."""
        return self.summary is not None and not self.summary.read_only

    def close(self) -> None:
        """Finish: close the file on the worker thread and join it."""
        self._closed = True
        self.worker.close()

    # -- trials --------------------------------------------------------------------------------
    def show_trial(self, trial_id: int | None) -> None:
        """Load ``trial_id`` for the trial view (None: none); the newest wish wins."""
        self._wanted_trial = trial_id
        if trial_id is None:
            self.data = None
            self.trialLoaded.emit(None)
            self._watch(None, None)
            return
        self._next_load()

    def set_kind(self, kind: str) -> None:
        """Raw counts or reflectance for the trial view; reloads the trial."""
        if kind != self.kind:
            self.kind = kind
            self.reload_trial()

    def reload_trial(self) -> None:
        """Read the open trial again (new samples or annotations)."""
        if self._wanted_trial is not None:
            self._reload = True
            self._next_load()

    def _next_load(self) -> None:
        if self._loading or self._closed or self.summary is None:
            return
        tid = self._wanted_trial
        if tid is None:
            return
        previous = self.data if self.data is not None and self.data.trial_id == tid else None
        if previous is not None and not self._reload:
            return
        self._reload = False
        self._loading = True
        kind, summary = self.kind, self.summary

        def job(session: Session):
            data = load_trial(
                session,
                tid,
                kind=kind,
                calibration=summary.calibration,
                calibration_note=summary.calibration_note,
                previous=previous,
            )
            self.follower.watch(tid, data.annotations_key)
            return data

        self.worker.submit(job, self._trial_loaded, self._load_failed, what=f"trial {tid}")

    def _trial_loaded(self, data: TrialData) -> None:
        self._loading = False
        if data.trial_id == self._wanted_trial:
            self.data = data
            self.trialLoaded.emit(data)
        self._next_load()

    def _load_failed(self, err: Exception) -> None:
        self._loading = False
        self.message.emit(f"Could not read trial {self._wanted_trial}: {err}")
        self._next_load()

    def _watch(self, tid, key) -> None:
        self.worker.submit(lambda _s: self.follower.watch(tid, key))

    # -- following a live recording ------------------------------------------------------------
    def poll(self) -> None:
        """Look for new trials and samples (the poll timer's tick). A session where nothing
        happened for a while is looked at less often."""
        if self._polling or self._closed or self.summary is None:
            return
        self._ticks += 1
        if self._quiet_polls >= QUIET_AFTER and self._ticks % SLOW_EVERY:
            return
        self._polling = True
        self.worker.submit(self.follower.poll, self._polled, self._poll_failed, what="poll")

    def _polled(self, result) -> None:
        self._polling = False
        busy = result.trials is not None or result.open_trial_changed
        self._quiet_polls = 0 if busy else self._quiet_polls + 1
        if result.trials is not None:
            self.trialsChanged.emit(result.trials)
        if result.open_trial_changed:
            self.reload_trial()

    def _poll_failed(self, err: Exception) -> None:
        self._polling = False
        self.message.emit(f"Could not follow the session: {err}")

    # -- frames --------------------------------------------------------------------------------
    def want_frame(self, stream: str, frame_id: int) -> None:
        """Decode a frame (cached), answering with ``frameReady``."""
        self._frame_wanted[stream] = frame_id
        if frame_id in self._frames:
            self._frames.move_to_end(frame_id)
            self.frameReady.emit(stream, frame_id, self._frames[frame_id])
            return
        if stream in self._decoding:
            return  # asked again when the running decode is done

        self._decoding[stream] = frame_id
        self.worker.submit(
            lambda s: s.frame_image(frame_id),
            lambda img: self._decoded(stream, frame_id, img),
            lambda e: self._decode_failed(stream, frame_id, e),
        )

    def _decoded(self, stream: str, frame_id: int, image: np.ndarray) -> None:
        self._decoding.pop(stream, None)
        self._frames[frame_id] = image
        while len(self._frames) > FRAME_CACHE:
            self._frames.popitem(last=False)
        wanted = self._frame_wanted.get(stream)
        if wanted == frame_id:
            self.frameReady.emit(stream, frame_id, image)
        elif wanted is not None:
            self.want_frame(stream, wanted)

    def _decode_failed(self, stream: str, frame_id: int, err: Exception) -> None:
        self._decoding.pop(stream, None)
        self.message.emit(f"Frame {frame_id} ({stream}) cannot be shown: {err}")

    # -- annotations ---------------------------------------------------------------------------
    def _write(self, action, done_text: str, list_name: str, revert=None) -> None:
        """Run ``action(session)`` then re-read the trial list; reload the open trial.
        ``revert(session, result)`` undoes it (``result``: what ``action`` returned); with
        one the change goes on the undo stack."""
        if not self.writable:
            self.message.emit("This session is open read-only: annotations are off.")
            return

        def job(session: Session):
            result = action(session)
            return result, session.trials()

        def done(answer) -> None:
            result, trials = answer
            if revert is not None:
                self._undo.append((done_text, revert, list_name, result))
                self.undoChanged.emit(self.undo_text)
            self.trialsChanged.emit(trials)
            self.reload_trial()
            self.annotated.emit(list_name, done_text)
            self.message.emit(done_text)

        self.worker.submit(job, done, lambda e: self.message.emit(f"Not saved: {e}"))

    @property
    def undo_text(self) -> str:
        """What :meth:`undo` takes back ("Relabelled trial 2 as Pear (real)."), or ""."""
        return self._undo[-1][0] if self._undo else ""

    def undo(self) -> None:
        """Revert the newest relabel or exclusion of this review (revert events in the
        file, so the history shows both)."""
        if not self._undo or not self.writable:
            self.message.emit("Nothing to undo.")
            return
        text, revert, list_name, result = self._undo.pop()
        self.undoChanged.emit(self.undo_text)
        self._write(
            lambda s: revert(s, result),
            f"Undone: {text[:1].lower()}{text[1:]}",
            list_name,
        )

    def relabel(self, trial_ids: list[int], label: str, reason: str) -> None:
        """Give ``trial_ids`` the class ``label`` (one label event each)."""
        ids = list(trial_ids)
        name = self.taxonomy.display_name(label)
        what = f"trial {ids[0]}" if len(ids) == 1 else f"{len(ids)} trials"
        self._write(
            lambda s: s.set_labels(ids, label, reason=reason, author=self.author),
            f"Relabelled {what} as {name}.",
            "history",
            revert=self._revert_labels,
        )

    def _revert_labels(self, session: Session, event_ids) -> None:
        for event_id in reversed(list(event_ids)):
            session.revert_label_event(event_id, author=self.author, reason="undone")

    def _revert_exclusion(self, session: Session, exclusion_id) -> None:
        session.revert_exclusion(int(exclusion_id), author=self.author, reason="undone")

    def revert_label(self, event_id: int) -> None:
        """Undo label event ``event_id``."""
        self._write(
            lambda s: s.revert_label_event(event_id, author=self.author),
            f"Reverted label change #{event_id}.",
            "history",
        )

    def exclude_range(
        self, trial_id: int, start_ns: int, end_ns: int, reason: str, n_spectra: int
    ) -> None:
        """Exclude the samples of ``trial_id`` in ``[start_ns, end_ns]``."""
        self._write(
            lambda s: s.exclude(
                trial_id, start_ns=start_ns, end_ns=end_ns, reason=reason, author=self.author
            ),
            f"Excluded {n_spectra} spectra of trial {trial_id}.",
            "exclusions",
            revert=self._revert_exclusion,
        )

    def exclude_trial(self, trial_id: int, reason: str) -> None:
        """Exclude a whole trial."""
        self._write(
            lambda s: s.exclude(trial_id, reason=reason, author=self.author),
            f"Excluded trial {trial_id}.",
            "exclusions",
            revert=self._revert_exclusion,
        )

    def revert_exclusion(self, exclusion_id: int) -> None:
        """Undo exclusion event ``exclusion_id``."""
        self._write(
            lambda s: s.revert_exclusion(exclusion_id, author=self.author),
            f"Reverted exclusion #{exclusion_id}.",
            "exclusions",
        )

    def add_note(self, text: str, trial_id: int | None, t_ns: int | None) -> None:
        """Add a note to a trial (at ``t_ns``, or the whole trial with None)."""
        self._write(
            lambda s: s.add_note(text, trial_id=trial_id, t_ns=t_ns, author=self.author),
            "Note added.",
            "notes",
        )

    # -- adaptive decisions ----------------------------------------------------------------------
    def decisions(self) -> None:
        """Read the adaptive trials' decisions per class (answers with decisionsReady)."""
        if self.summary is None:
            return
        from spectrogui.core.review.decisions import decision_overview

        self.worker.submit(
            decision_overview,
            self.decisionsReady.emit,
            lambda e: self.message.emit(f"Adaptive decisions not read: {e}"),
        )

    # -- class overview ------------------------------------------------------------------------
    def overview(self, variety_id: str, phase: str) -> None:
        """Compute mean and spread of the real and fake classes of a variety."""
        if self.summary is None:
            return
        summary = self.summary
        ids = [c.id for c in self.taxonomy.variety(variety_id).classes]
        phases = [phase] if phase else None
        self.worker.submit(
            lambda s: class_overview(
                s,
                ids,
                calibration=summary.calibration,
                calibration_note=summary.calibration_note,
                phases=phases,
            ),
            lambda ov: self.overviewReady.emit(variety_id, ov),
            lambda e: self.message.emit(f"Class overview failed: {e}"),
        )
