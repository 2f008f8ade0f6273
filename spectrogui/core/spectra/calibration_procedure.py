"""The dark/white calibration workflow, as a Qt-free state machine.

Steps a technician goes through::

    IDLE --start()--> DARK_PROMPT --record()--> DARK_RECORDING --(N scans)--> WHITE_PROMPT
         --record()--> WHITE_RECORDING --(N scans)--> DONE (calibration stored)

``cancel()`` goes back to IDLE from anywhere and keeps the previous calibration. A white
reference with saturated pixels, or one too little above the dark, is refused: the step goes
back to its prompt with :attr:`CalibrationFlow.error` saying why. Scans are
collected by a hub subscription on the spectrometer's reader thread; the flow advances by
itself once a reference is complete (or failed): a worker thread the flow owns, one per
reference, takes the result and saves it, so nothing waits on the GUI and nothing needs a
window. Viewers pull :meth:`CalibrationFlow.snapshot`, whose ``version`` moves whenever
anything shown changes (step, progress, error, calibration); headless callers wait with
:meth:`CalibrationFlow.wait_for`. ``cancel()`` (or ``close()``) stops the worker.

``prepare_step`` lets the composition root act for the technician on the simulated rig
(cover the simulated probe, present the simulated tile); on a real rig it is not set and the
prompts ask a person to do it.
"""

from __future__ import annotations

import enum
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

from spectrogui.core.acquisition.hub import SPECTRUM, AcquisitionHub, Sample, Subscription
from spectrogui.core.spectra.calibration import (
    Calibration,
    Reference,
    ReferenceAccumulator,
    white_saturation,
)
from spectrogui.core.spectra.spectrum import SpectrumError

__all__ = ["CalibrationStep", "CalibrationFlow", "CalibrationSnapshot", "CalibrationSource"]


class CalibrationSource(Protocol):
    """What holds the calibration in force (a :class:`CalibrationFlow`): read by whoever
    turns counts into reflectance or stores the references with a recording."""

    @property
    def calibration(self) -> Calibration | None:
        """The dark/white references in force, or None before the first calibration."""


class CalibrationStep(enum.Enum):
    """Where the workflow is."""

    IDLE = "idle"
    DARK_PROMPT = "dark_prompt"
    DARK_RECORDING = "dark_recording"
    WHITE_PROMPT = "white_prompt"
    WHITE_RECORDING = "white_recording"
    DONE = "done"


PROMPTS = {
    CalibrationStep.IDLE: "Calibrate to see reflectance: a dark and a white reference.",
    CalibrationStep.DARK_PROMPT: "Cover the probe with its cap (no light may reach it), "
    "then press Record dark.",
    CalibrationStep.DARK_RECORDING: "Recording the dark reference: keep the probe covered.",
    CalibrationStep.WHITE_PROMPT: "Hold the white reference tile against the probe, "
    "then press Record white.",
    CalibrationStep.WHITE_RECORDING: "Recording the white reference: keep the tile still.",
    CalibrationStep.DONE: "Calibrated.",
}
#: The idle prompt when references are in force (loaded from the last run or just taken).
PROMPT_LOADED = "References in force: reflectance is available. Calibrate again to retake them."


@dataclass(frozen=True)
class CalibrationSnapshot:
    """What the calibration panel shows, copied out at one moment. ``version`` increases
    with every change of the fields below; ``progress`` 0..1 of the reference recorded;
    ``dark`` the dark reference of the calibration under way (None before it is taken)."""

    version: int
    step: CalibrationStep
    prompt: str
    progress: float
    recording: bool
    error: str
    load_error: str
    calibration: Calibration | None
    dark: Reference | None = None


def _scan_started_ns(sample: Sample) -> int:
    """When the spectrometer began the scan(s) of ``sample`` (monotonic ns): when it took
    them (:attr:`Sample.taken_ns`) less the exposure, integration time times the scans
    averaged. A reading with no exposure fields counts as begun when it was taken."""
    reading = sample.data
    try:
        exposure_ms = float(reading.integration_time_ms) * int(reading.scans_averaged)
    except (AttributeError, TypeError, ValueError):
        exposure_ms = 0.0
    if not (math.isfinite(exposure_ms) and exposure_ms > 0):
        exposure_ms = 0.0  # the accumulator refuses such a reading with a clear message
    return int(sample.taken_ns - exposure_ms * 1e6)


class _Collection:
    """One reference being recorded: its accumulator, subscription and worker."""

    def __init__(self, kind: str, acc: ReferenceAccumulator) -> None:
        self.kind = kind
        self.acc = acc
        self.failed: list[str] = []
        self.ready = threading.Event()  # complete, failed or cancelled
        self.sub: Subscription | None = None
        self.worker: threading.Thread | None = None


class CalibrationFlow:
    """Runs the calibration steps against ``hub`` and keeps the current :class:`Calibration`.

    ``n_scans`` readings are averaged per reference. The result is saved to ``path`` (JSON,
    atomic) when given, and loaded from it at construction, so references survive a restart.
    Thread-safe; the owner calls :meth:`close` (or :meth:`cancel`) to stop a recording.
    """

    def __init__(
        self,
        hub: AcquisitionHub,
        *,
        n_scans: int = 20,
        path: Path | None = None,
        prepare_step: Callable[[CalibrationStep], None] | None = None,
    ) -> None:
        self.hub = hub
        self.n_scans = n_scans
        self.path = Path(path) if path is not None else None
        self.prepare_step = prepare_step
        self.step = CalibrationStep.IDLE
        self.error = ""
        self.calibration: Calibration | None = None
        self._dark = None
        self._collection: _Collection | None = None
        self._progress = 0.0  # of the collection, as of the last version
        self._lock = threading.RLock()
        self._changed = threading.Condition(self._lock)
        self._version = 0
        self.load_error = ""
        if self.path is not None and self.path.exists():
            try:
                self.calibration = Calibration.load(self.path)
            except SpectrumError as err:
                self.load_error = str(err)

    # -- what the panel shows ---------------------------------------------------------------
    @property
    def prompt(self) -> str:
        """The instruction for the current step (idle: whether references are in force)."""
        if self.step is CalibrationStep.IDLE and self.calibration is not None:
            return PROMPT_LOADED
        return PROMPTS[self.step]

    @property
    def progress(self) -> float:
        """0..1 progress of the reference being recorded (0 when not recording)."""
        return self._progress if self._collection is not None else 0.0

    @property
    def recording(self) -> bool:
        """True while scans are being collected."""
        return self.step in (CalibrationStep.DARK_RECORDING, CalibrationStep.WHITE_RECORDING)

    @property
    def version(self) -> int:
        """Increases whenever anything :meth:`snapshot` shows changed."""
        return self._version

    def snapshot(self) -> CalibrationSnapshot:
        """Step, prompt, progress, error and calibration now, with their ``version``."""
        with self._lock:
            return CalibrationSnapshot(
                self._version,
                self.step,
                self.prompt,
                self.progress,
                self.recording,
                self.error,
                self.load_error,
                self.calibration,
                self._dark if self.step is not CalibrationStep.IDLE else None,
            )

    def wait_for(self, step: CalibrationStep, timeout_s: float | None = None) -> bool:
        """Wait up to ``timeout_s`` seconds (None: forever) for ``step``; True if reached.
        For headless callers and tests (the window pulls :meth:`snapshot` instead)."""
        with self._changed:
            return self._changed.wait_for(lambda: self.step is step, timeout_s)

    def staleness(self, *, max_age_s: float = 1800.0, now: float | None = None) -> list[str]:
        """Why the stored references should be retaken (empty when fresh or uncalibrated)."""
        cal = self.calibration
        if cal is None:
            return []
        # a change just typed counts, even before the reader applied it
        it, n = self.hub.requested_spectrometer_settings()
        return cal.staleness(
            now=now, integration_time_ms=it, scans_to_average=n, max_age_s=max_age_s
        )

    # -- transitions -------------------------------------------------------------------------
    def start(self) -> None:
        """Begin a new calibration at the dark step."""
        self.cancel()
        with self._lock:
            self.error = ""
            self._dark = None
            self._goto(CalibrationStep.DARK_PROMPT)

    def record(self) -> None:
        """Start collecting the reference the current prompt asks for (returns at once;
        the flow moves on by itself when the reference is complete). Only scans begun after
        this call count: one already under way, or delivered late, may show the probe
        before the cap or the tile was on."""
        with self._lock:
            if self.step is CalibrationStep.DARK_PROMPT:
                self._begin("dark", CalibrationStep.DARK_RECORDING)
            elif self.step is CalibrationStep.WHITE_PROMPT:
                self._begin("white", CalibrationStep.WHITE_RECORDING)

    def cancel(self) -> None:
        """Abandon the workflow; the previous calibration stays in force. Stops (and joins)
        the worker of a reference being recorded."""
        with self._lock:
            coll = self._detach()
            if self.step is not CalibrationStep.IDLE:
                self._goto(CalibrationStep.IDLE)
        self._join(coll)

    def close(self) -> None:
        """Stop what the flow owns (the app is quitting): same as :meth:`cancel`."""
        self.cancel()

    def _begin(self, kind: str, step: CalibrationStep) -> None:
        ident = self.hub.identities().get(SPECTRUM)
        acc = ReferenceAccumulator(kind, self.n_scans, device_serial=ident.serial if ident else "")
        coll = _Collection(kind, acc)
        pressed_ns = time.monotonic_ns()

        def collect(sample: Sample) -> None:  # on the spectrometer's reader thread
            if coll.ready.is_set() or _scan_started_ns(sample) < pressed_ns:
                return  # a scan begun before Record: the cap or tile may not have been on
            try:
                acc.add(sample.data)
            except SpectrumError as err:
                coll.failed.append(str(err))
                coll.ready.set()
                return
            with self._lock:
                if self._collection is coll:
                    self._progress = acc.progress
                    self._bump()
            if acc.done:
                coll.ready.set()

        self.error = ""
        self._collection = coll
        self._progress = 0.0
        self._goto(step)
        coll.worker = threading.Thread(
            target=self._finish_when_ready,
            args=(coll,),
            name=f"calibration-{kind}",
            daemon=True,  # joined by cancel()/close(); daemon only as a safety net
        )
        coll.worker.start()
        coll.sub = self.hub.subscribe(collect, [SPECTRUM])

    def _finish_when_ready(self, coll: _Collection) -> None:
        """The worker: wait for the reference, then move on (or back, on failure)."""
        coll.ready.wait()
        with self._lock:
            if self._collection is not coll:  # cancelled or restarted meanwhile
                return
            self._detach()
            if coll.failed:
                self._fail(coll.failed[0])
                return
            try:
                ref = coll.acc.result(acquired_at=time.time())
                if self.step is CalibrationStep.DARK_RECORDING:
                    self._dark = ref
                    self._goto(CalibrationStep.WHITE_PROMPT)
                elif self.step is CalibrationStep.WHITE_RECORDING:
                    saturated = white_saturation(ref)
                    if saturated:  # refused: reflectance would read too high there
                        self._fail(saturated)
                        return
                    cal = Calibration(self._dark, ref)
                    if self.path is not None:
                        cal.save(self.path)
                    self.calibration = cal
                    self._goto(CalibrationStep.DONE)
            except (SpectrumError, OSError) as err:
                self._fail(str(err))

    def _detach(self) -> _Collection | None:
        """Stop collecting (under the lock); returns the collection whose worker to join."""
        coll, self._collection = self._collection, None
        if coll is not None:
            if coll.sub is not None:
                coll.sub.close()
            coll.ready.set()
            self._bump()
        return coll

    @staticmethod
    def _join(coll: _Collection | None) -> None:
        worker = coll.worker if coll is not None else None
        if worker is not None and worker is not threading.current_thread():
            worker.join(5.0)

    def _fail(self, message: str) -> None:
        self.error = message
        # Go back to the prompt of the step that failed, so the technician can retry it.
        if self.step is CalibrationStep.WHITE_RECORDING:
            self._goto(CalibrationStep.WHITE_PROMPT)
        elif self.step is CalibrationStep.DARK_RECORDING:
            self._goto(CalibrationStep.DARK_PROMPT)
        else:
            self._bump()

    def _bump(self) -> None:
        with self._changed:
            self._version += 1
            self._changed.notify_all()

    def _goto(self, step: CalibrationStep) -> None:
        # The simulated technician acts before the step shows: whoever sees a prompt (or
        # DONE) finds the cap on, the tile presented, or the object back on the table.
        if self.prepare_step is not None:
            self.prepare_step(step)
        self.step = step
        self._bump()
