"""The dark/white calibration workflow, as a Qt-free state machine.

Steps a technician goes through::

    IDLE --start()--> DARK_PROMPT --record()--> DARK_RECORDING --(N scans)--> WHITE_PROMPT
         --record()--> WHITE_RECORDING --(N scans)--> DONE (calibration stored)

``cancel()`` goes back to IDLE from anywhere and keeps the previous calibration. A white
reference with saturated pixels, or one too little above the dark, is refused: the step goes
back to its prompt with :attr:`CalibrationFlow.error` saying why. Scans are
collected by a hub subscription on the spectrometer's reader thread; the GUI calls
:meth:`CalibrationFlow.poll` from its timer to advance, so nothing blocks the GUI thread.

``prepare_step`` lets the composition root act for the technician on the simulated rig
(cover the simulated probe, present the simulated tile); on a real rig it is not set and the
prompts ask a person to do it.
"""

from __future__ import annotations

import enum
import time
from collections.abc import Callable
from pathlib import Path
from typing import Protocol

from spectrogui.core.acquisition.hub import SPECTRUM, AcquisitionHub, Sample, Subscription
from spectrogui.core.spectra.calibration import (
    Calibration,
    ReferenceAccumulator,
    white_saturation,
)
from spectrogui.core.spectra.spectrum import SpectrumError

__all__ = ["CalibrationStep", "CalibrationFlow", "CalibrationSource"]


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


class CalibrationFlow:
    """Runs the calibration steps against ``hub`` and keeps the current :class:`Calibration`.

    ``n_scans`` readings are averaged per reference. The result is saved to ``path`` (JSON,
    atomic) when given, and loaded from it at construction, so references survive a restart.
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
        self._acc: ReferenceAccumulator | None = None
        self._failed: list[str] = []
        self._sub: Subscription | None = None
        self.load_error = ""
        if self.path is not None and self.path.exists():
            try:
                self.calibration = Calibration.load(self.path)
            except SpectrumError as err:
                self.load_error = str(err)

    # -- what the panel shows ---------------------------------------------------------------
    @property
    def prompt(self) -> str:
        """The instruction for the current step."""
        return PROMPTS[self.step]

    @property
    def progress(self) -> float:
        """0..1 progress of the reference being recorded (0 when not recording)."""
        return self._acc.progress if self._acc is not None else 0.0

    @property
    def recording(self) -> bool:
        """True while scans are being collected."""
        return self.step in (CalibrationStep.DARK_RECORDING, CalibrationStep.WHITE_RECORDING)

    def staleness(self, *, max_age_s: float = 1800.0, now: float | None = None) -> list[str]:
        """Why the stored references should be retaken (empty when fresh or uncalibrated)."""
        if self.calibration is None:
            return []
        it, n = self.hub.spectrometer_settings()
        return self.calibration.staleness(
            now=now, integration_time_ms=it, scans_to_average=n, max_age_s=max_age_s
        )

    # -- transitions -------------------------------------------------------------------------
    def start(self) -> None:
        """Begin a new calibration at the dark step."""
        self.cancel()
        self.error = ""
        self._goto(CalibrationStep.DARK_PROMPT)

    def record(self) -> None:
        """Start collecting the reference the current prompt asks for."""
        if self.step is CalibrationStep.DARK_PROMPT:
            self._begin("dark", CalibrationStep.DARK_RECORDING)
        elif self.step is CalibrationStep.WHITE_PROMPT:
            self._begin("white", CalibrationStep.WHITE_RECORDING)

    def cancel(self) -> None:
        """Abandon the workflow; the previous calibration stays in force."""
        self._stop_collecting()
        if self.step is not CalibrationStep.IDLE:
            self._goto(CalibrationStep.IDLE)

    def poll(self) -> None:
        """Advance when a reference is complete or failed. Call often (the GUI's timer does)."""
        acc = self._acc
        if acc is None:
            return
        if self._failed:
            message = self._failed[0]
            self._stop_collecting()
            self._fail(message)
            return
        if not acc.done:
            return
        self._stop_collecting()
        try:
            ref = acc.result(acquired_at=time.time())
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

    def _begin(self, kind: str, step: CalibrationStep) -> None:
        ident = self.hub.identities().get(SPECTRUM)
        acc = ReferenceAccumulator(kind, self.n_scans, device_serial=ident.serial if ident else "")
        failed: list[str] = []

        def collect(sample: Sample) -> None:
            if acc.done or failed:
                return
            try:
                acc.add(sample.data)
            except SpectrumError as err:
                failed.append(str(err))

        self.error = ""
        self._acc, self._failed = acc, failed
        self._goto(step)
        self._sub = self.hub.subscribe(collect, [SPECTRUM])

    def _stop_collecting(self) -> None:
        if self._sub is not None:
            self._sub.close()
            self._sub = None
        self._acc = None
        self._failed = []

    def _fail(self, message: str) -> None:
        self.error = message
        # Go back to the prompt of the step that failed, so the technician can retry it.
        if self.step is CalibrationStep.WHITE_RECORDING:
            self._goto(CalibrationStep.WHITE_PROMPT)
        elif self.step is CalibrationStep.DARK_RECORDING:
            self._goto(CalibrationStep.DARK_PROMPT)

    def _goto(self, step: CalibrationStep) -> None:
        self.step = step
        if self.prepare_step is not None:
            self.prepare_step(step)
