"""Start and stop recording a session from an interactive app, without blocking its caller.

:class:`RecordingControl` owns the :class:`~.recorder.Recorder` and its session file for the
live window. Stopping flushes and closes on a thread of its own (a flush can take a few
commits), which :meth:`RecordingControl.shutdown` joins.

A session for a network folder is recorded in a local folder and moved there once it is
closed (:mod:`.staging`): :attr:`RecordingControl.notice` says so while it records,
:attr:`RecordingControl.path` is the local file until the move and the network one after.

It also owns the app's :class:`~.timeline.TrialTimeline` (every recording it starts writes
it, so it outlives them: a lookup by sample time works whether or not a recording runs) and
is the live classifier's :class:`~.predictions.PredictionSink` (predictions go into the
running recording, and are dropped when none runs).
"""

from __future__ import annotations

import threading
import time
from pathlib import Path
from typing import Any

from spectrogui.core.acquisition.hub import AcquisitionHub
from spectrogui.core.session.errors import SessionError
from spectrogui.core.session.predictions import LivePrediction
from spectrogui.core.session.recorder import Recorder, RecordingStats
from spectrogui.core.session.staging import Staging, stage_for
from spectrogui.core.session.store import Session
from spectrogui.core.session.timeline import TrialTimeline

__all__ = ["RecordingControl"]


class RecordingControl:
    """One recording at a time into a ``.sgsession`` file, fed by ``hub``.

    ``frame_rate_hz`` is how many frames per camera per second are stored as JPEG.
    :attr:`timeline`: the trials and grasp phases of every recording, on the hub's clock.
    """

    def __init__(self, hub: AcquisitionHub, *, frame_rate_hz: float = 10.0) -> None:
        self.hub = hub
        self.frame_rate_hz = frame_rate_hz
        self.timeline = TrialTimeline()
        self.recorder: Recorder | None = None
        self.session: Session | None = None
        self.path: Path | None = None
        self.last_error = ""
        #: One line about where the session goes (a network folder: recorded locally, then
        #: moved there), or "".
        self.notice = ""
        self._staging: Staging | None = None
        self._stopper: threading.Thread | None = None

    @property
    def recording(self) -> bool:
        """True from :meth:`start` until :meth:`stop` is called."""
        return self.recorder is not None

    @property
    def stopping(self) -> bool:
        """True while a stopped recording is still being flushed to disk."""
        return self._stopper is not None and self._stopper.is_alive()

    def start(
        self,
        path: str | Path,
        *,
        metadata: dict[str, Any] | None = None,
        calibration: Any = None,
        trial_roll_s: float | None = None,
    ) -> None:
        """Open (or create) ``path`` and record every stream into it (``trial_roll_s``
        set: only trials plus that many seconds before and after each, see
        :class:`~.recorder.Recorder`).

        Raises :class:`SessionError` for a file that cannot be used; nothing is left running.
        """
        if self.recording:
            raise SessionError(self.path, "is already being recorded; stop it first.")
        self._join_stopper()
        path = Path(path)
        staging = stage_for(path)  # a network folder: record locally, move when closed
        if staging is not None:
            path = staging.local
        session = Session.open_or_create(path, metadata=metadata)
        recorder = Recorder(
            self.hub,
            session,
            frame_rate_hz=self.frame_rate_hz,
            timeline=self.timeline,
            trial_roll_s=trial_roll_s,
        )
        try:
            recorder.start()
        except Exception:
            session.close()
            raise
        if calibration is not None:  # queued first: every trial from now on refers to it
            try:
                recorder.add_calibration(calibration)
            except Exception:
                recorder.stop()
                session.close()
                raise
        self.session, self.recorder, self.path = session, recorder, path
        self._staging = staging
        self.notice = staging.announce() if staging is not None else ""
        self.last_error = ""

    def start_trial(self, label: str | None, **fields) -> None:
        """Start a trial now (returns at once; the trial id appears in :meth:`stats`)."""
        if self.recorder is None:
            raise SessionError(None, "Not recording: choose a session file first.")
        if self.recorder.trial_open:
            self.recorder.stop_trial("completed")
        self.recorder.start_trial_nowait(label, **fields)

    def stop_trial(self, status: str = "completed", reason: str = "") -> None:
        """Stop the open trial (no-op when none is open)."""
        if self.recorder is not None and self.recorder.trial_open:
            self.recorder.stop_trial(status, reason)

    @property
    def trial_open(self) -> bool:
        """True while a trial is being recorded."""
        return self.recorder is not None and self.recorder.trial_open

    def add_prediction(self, prediction: LivePrediction) -> None:
        """Store a live prediction in the running recording (dropped when none runs)."""
        recorder = self.recorder
        if recorder is not None:
            recorder.add_prediction(prediction)

    def stats(self) -> RecordingStats | None:
        """The recorder's statistics, or None when not recording."""
        return None if self.recorder is None else self.recorder.stats()

    def stop(self) -> None:
        """Stop recording: the open trial ends as completed, the file is flushed and closed
        on a background thread. Returns at once."""
        recorder, session = self.recorder, self.session
        if recorder is None:
            return
        self.recorder = None
        self.session = None
        if recorder.trial_open:
            recorder.stop_trial("completed")

        def finish() -> None:
            try:
                if not recorder.stop():
                    self.last_error = (
                        f"{self.path}: not every sample could be written ({recorder.last_error})."
                    )
            finally:
                session.close()
                if staging is not None:
                    self._publish(staging)

        staging, self._staging = self._staging, None
        self._stopper = threading.Thread(target=finish, name="recording-stop", daemon=False)
        self._stopper.start()

    def _publish(self, staging: Staging) -> None:
        """Move a closed, locally recorded session to its network folder (on the stopper
        thread); a failed move keeps it local and says where in :attr:`last_error`."""
        try:
            self.path = staging.publish()
            self.notice = f"Moved the session to {self.path}."
        except SessionError as err:
            self.last_error = str(err)
            self.notice = ""

    def _join_stopper(self, timeout_s: float = 15.0) -> None:
        if self._stopper is not None:
            self._stopper.join(timeout_s)
            self._stopper = None

    def shutdown(self) -> None:
        """Stop any recording and wait until it is on disk (the app is quitting)."""
        self.stop()
        self._join_stopper()


def default_session_path(folder: Path) -> Path:
    """A new file name in ``folder`` from the date and time, e.g. ``2026-12-12_1530.sgsession``."""
    stem = time.strftime("%Y-%m-%d_%H%M%S")
    return Path(folder) / f"{stem}.sgsession"
