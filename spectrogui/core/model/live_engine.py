"""Live classification: every spectrum through the model into a discrete Bayes filter.

:class:`LiveClassification` owns one worker thread. The hub calls it on the spectrometer's
reader thread for every spectrum; that callback only puts the sample into a small bounded
queue (the newest ``queue_size`` samples are kept; older ones are dropped and counted), so
classification never slows acquisition. The worker, for each spectrum:

1. turns raw counts into reflectance with the current calibration (none, or references that
   do not match the spectrum: state ``"needs calibration"``, nothing is classified);
2. decides whether an object is *in view* (the gate, below); out of view nothing is
   classified and the belief is left as it is;
3. resamples the reflectance onto the model's wavelength axis when the axes differ, asks the
   model for class probabilities (``LiveClassifier.predict_proba_one``) and updates the
   Bayes filter (the training prior at trial start, floored likelihoods with the model's
   training prior divided out and its fitted temper applied, spectra the model's open set
   calls unknown left out - mostly unknown: the snapshot's ``unknown`` -, decision once one
   class passes ``kappa`` or after ``max_samples`` updates);
4. hands the prediction to its prediction sink, if it has one (a
   :class:`~spectrogui.core.session.predictions.PredictionSink`: the recorder, or the app's
   recording control for whatever recording runs), which stores it with the model's id in
   the trial in force when the spectrum arrived.

The gate (documented choice). The default is :class:`~.bayes.PresenceGate`: an object is in
view when the reading departs from the *empty probe's* (room light only) - it reflects the
probe's lamp, diffusely or as a glint, or shadows the room light. That sees bare metal,
glass and clear plastic, which reflect as little diffuse light as the empty probe
(SLURP: aluminium and steel ~0.01-0.02, glass and PET ~0.02-0.04 - the NIR-level rule
:class:`SignalGate` missed all of the metal and most of the glass). The empty readings are
learnt from the spectra of the HOME and PRE_GRASP phases (fingers open, nothing between
them: the probe sees the room; one signature each, an object must depart from both) when a
phase lookup is set, or on request (:meth:`learn_empty`: the next spectrum). Until it has one the gate uses the level rule: median reflectance over
450-1000 nm >= ``min_level`` (0.1; the empty probe reads ~0.01 on the simulated rig, 100 mm
above an object ~0.03, an object under the lamp 0.1-0.8). When a phase lookup is set (``phases=``, a
:class:`~spectrogui.core.session.timeline.PhaseLookup` such as the recording's
:class:`~spectrogui.core.session.timeline.TrialTimeline`), each spectrum's grasp phase is
looked up by the spectrum's own arrival time ``t_ns``, never "the phase now" (the worker may
run behind the reader thread), and when it has one, updates are further limited to the
phases CLOSE..RELEASE; a spectrum outside any grasp phase is left to the spectral gate.

Trial start (the prior again): :meth:`on_trial_start` (call it when a trial starts or
the sequence enters CLOSE); with a phase lookup the engine also resets by itself at the
start of the trial a spectrum arrived in, when that trial started after the current belief
did. Spectra taken before the reset (device timestamp where there is one, else hub arrival)
do not update the new belief. Without trials (a demonstrator moving the fingers by hand) an
object coming into view after ``rearm_s`` out of view starts a new belief too.

Grasps and releases (gripper stream, when the hub has one). The hub calls
:meth:`LiveClassification._on_gripper` on the gripper's reader thread for every status it
polls (50 Hz); that callback keeps its own state (that thread only, no lock), turns the
statuses into grasp and release edges (:class:`GripEdges`) and only takes the engine's lock
to queue an edge, with the status's arrival time. The worker applies the queued edges in
order with the first spectrum taken at or after them, so spectra taken earlier still count
for the state before; one that no spectrum has applied within :data:`GRIP_GRACE_S` (the
spectrometer stopped) the worker applies alone. A release (the fingers let go: the
decision is the last object's, spectra wait for a new approach) follows the first status
without the object held after one with it; a grasp after a release starts a new belief. A hold shorter than the poll
period (the fingers closed on the object and were opened again between two polls) is
never seen as held: a closing move that neither stopped on its own nor held anything and
is followed by the fingers being opened past where they were counts as a grasp and its
release.

The UI pulls :meth:`snapshot` on its timer; ``version`` tells it whether anything changed.
Latency per classified spectrum (hub arrival to belief updated, and compute only) is kept
over the last 1024 spectra, as p50/p99 in ms. Qt-free.
"""

from __future__ import annotations

import dataclasses
import logging
import threading
import time
from collections import deque
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from spectrogui.core.acquisition.hub import GRIPPER, SPECTRUM, AcquisitionHub, Sample
from spectrogui.core.model.bayes import PresenceGate
from spectrogui.core.model.grip_edges import GripEdges
from spectrogui.core.model.live_snapshot import LatencyStats, LiveSnapshot
from spectrogui.core.session.predictions import LivePrediction, ModelRecord, PredictionSink
from spectrogui.core.session.timeline import PhaseLookup
from spectrogui.core.spectra.spectrum import SpectrumError

if TYPE_CHECKING:
    from spectrogui.core.spectra.calibration import Calibration
    from spectrogui.core.spectra.calibration_procedure import CalibrationSource

log = logging.getLogger(__name__)

__all__ = [
    "LiveClassification",
    "GripEdges",
    "LiveSnapshot",
    "LatencyStats",
    "SignalGate",
    "CLASSIFY_PHASES",
    "EMPTY_PHASES",
    "STATES",
]

#: Grasp phases whose spectra update the belief when a phase lookup is set.
CLASSIFY_PHASES = frozenset({"CLOSE", "LIFT", "HOLD", "LOWER", "RELEASE"})
#: Grasp phases whose spectra the default gate learns as the empty probe's reading (HOME,
#: and 100 mm above the object with the fingers open: the probe sees the room, not the
#: object), one signature per phase.
EMPTY_PHASES = frozenset({"HOME", "PRE_GRASP"})
#: Every value of :attr:`LiveSnapshot.state`.
STATES = ("stopped", "no model", "needs calibration", "waiting", "classifying", "decided", "error")

#: Start of the message while most of a trial's spectra are unlike the training data.
#: Seconds a queued finger change waits for a spectrum taken after it (which applies it in
#: step with the spectra) before the worker applies it alone.
GRIP_GRACE_S = 0.5

UNKNOWN_MESSAGE = "Unknown material: unlike anything the model was trained on"

_MESSAGES = {
    "stopped": "Live classification is not running.",
    "no model": "No model: train one or load a model file, then choose "
    '"Use for live classification".',
    "needs calibration": "Calibrate first: live classification needs reflectance (dark and "
    "white references).",
    "waiting": "Waiting for an object between the fingers.",
}
#: Why nothing is classified while waiting (the hint under the banner).
BELOW_LEVEL = (
    "Waiting for an object: the NIR level is below the in-view level {level:g} (a small or "
    "dark object may need a lower in-view level)."
)
OUT_OF_PHASE = "Waiting for the grasp: spectra count from CLOSE to RELEASE."
RELEASED = (
    "Object released: waiting for the next one (classifying again once the probe saw "
    "nothing, or the fingers grasp again)."
)


class SignalGate:
    """Default in-view test: mean reflectance over ``band_nm`` (nm) >= ``min_level``.

    Called as ``gate(wavelengths (n,), reflectance (n,)) -> bool`` (NaN pixels ignored; a
    band with no usable pixel is "not in view").
    """

    def __init__(
        self, band_nm: tuple[float, float] = (780.0, 1000.0), min_level: float = 0.1
    ) -> None:
        lo, hi = float(band_nm[0]), float(band_nm[1])
        if not hi > lo:
            raise ValueError(f"gate band must be (low, high) nm with high > low, got {band_nm}")
        self.band_nm = (lo, hi)
        self.min_level = float(min_level)
        self._cache: tuple[int, np.ndarray] | None = None

    def level(self, wavelengths: np.ndarray, reflectance: np.ndarray) -> float:
        """Mean reflectance in the band (NaN when no pixel there is usable)."""
        key = id(wavelengths)
        if self._cache is None or self._cache[0] != key:
            wl = np.asarray(wavelengths, dtype=float)
            self._cache = (key, (wl >= self.band_nm[0]) & (wl <= self.band_nm[1]))
        vals = np.asarray(reflectance)[self._cache[1]]
        vals = vals[np.isfinite(vals)]
        return float(vals.mean()) if vals.size else float("nan")

    def __call__(self, wavelengths: np.ndarray, reflectance: np.ndarray) -> bool:
        level = self.level(wavelengths, reflectance)
        return bool(np.isfinite(level) and level >= self.min_level)


class LiveClassification:
    """The live classifier of one :class:`AcquisitionHub`.

    ``calibration``: a ``CalibrationFlow`` (its ``.calibration`` is read for every
    spectrum) or a callable returning the current ``Calibration`` or None. ``predictions``:
    a :class:`PredictionSink` that stores each prediction (None: not stored). ``phases``: a
    :class:`PhaseLookup` (the trial timeline) giving each spectrum's grasp phase and trial
    by its arrival time (None: the spectral gate alone, resets by hand only).
    ``gate``: ``gate(wavelengths, reflectance) -> bool``, default
    :class:`~.bayes.PresenceGate` (its level rule at ``min_level`` 0.1 until it has the
    empty probe's reading: see the module docstring).
    ``floor``,
    ``kappa``, ``max_samples``: the Bayes filter's. ``queue_size``: spectra waiting at
    most. ``history_len``: belief history kept per trial. ``top_k``: classes in the
    history. ``rearm_s``: out-of-view time after which a new approach starts a new belief
    (None: only trial starts reset). ``taxonomy``: for display names in messages.

    Life cycle: :meth:`start` (subscribe, start the worker), :meth:`stop` (owner calls it;
    idempotent). :meth:`set_model`, :meth:`reset`, :meth:`on_trial_start` and
    :meth:`snapshot` may be called from any thread.
    """

    def __init__(
        self,
        hub: AcquisitionHub,
        calibration: CalibrationSource | Callable[[], Calibration | None] | None,
        *,
        predictions: PredictionSink | None = None,
        phases: PhaseLookup | None = None,
        gate: Callable[[np.ndarray, np.ndarray], bool] | None = None,
        floor: float = 1e-3,
        kappa: float = 0.95,
        max_samples: int = 30,
        queue_size: int = 64,
        history_len: int = 3000,
        top_k: int = 5,
        rearm_s: float | None = 1.0,
        taxonomy=None,
    ) -> None:
        if queue_size < 1:
            raise ValueError(f"queue_size must be at least 1, not {queue_size}")
        self.hub = hub
        self._calibration_source = calibration
        self._sink = predictions
        self.gate = gate if gate is not None else PresenceGate(min_level=0.1)
        self._learn_next = False
        self._phases = phases
        self.floor, self.kappa, self.max_samples = float(floor), float(kappa), int(max_samples)
        self.history_len = int(history_len)
        self.top_k = int(top_k)
        self.rearm_s = rearm_s
        self.taxonomy = taxonomy
        # queue (reader thread -> worker)
        self._cv = threading.Condition()
        self._queue: deque[Sample] = deque(maxlen=int(queue_size))
        self._dropped = 0
        self._stopping = False
        self._thread: threading.Thread | None = None
        self._subscription = None
        # model and filter state (under _lock; mutated by the worker and by reset/set_model)
        self._lock = threading.RLock()
        self._model = None
        self._clf = None
        self._classes: tuple[str, ...] = ()
        self._filter = None
        self._wl_cache: tuple[int, bool] | None = None
        self._reset_at_ns = 0
        self._last_in_view_ns: int | None = None
        self._probabilities: np.ndarray | None = None
        self._belief: np.ndarray | None = None
        self._decision: int | None = None
        self._confidence: float | None = None
        self._decided_by: str | None = None
        self._decided_at_s: float | None = None
        self._decided_after = 0
        self._hist_t = np.zeros(0)
        self._hist_b = np.zeros((0, 0))
        self._hist_n = 0
        self._state = "stopped"
        self._message = ""
        self._in_view = False
        self._version = 0
        self._processed = 0
        self._out_of_view = 0
        self._errors = 0
        self._latency: deque[float] = deque(maxlen=1024)
        self._compute: deque[float] = deque(maxlen=1024)
        self._snapshot_cache: LiveSnapshot | None = None
        self._pending_starts: deque[int] = deque()  # trial_starts_at(), in order
        # (t_ns, held, queued at: monotonic ns) changes of the fingers, in order
        self._pending_grips: deque[tuple[int, bool, int]] = deque()
        self._grips = GripEdges()  # the gripper's statuses so far (its reader thread only)
        self._released = False  # since a release: in-view spectra wait for a new approach
        self._ended = False  # the decided object left (fingers let go / out of view)
        self._level = float("nan")
        self._gripper_subscription = None
        self._last_calibration = None  # the references the belief was built on

    # -- life cycle ------------------------------------------------------------------------
    @property
    def running(self) -> bool:
        """True between :meth:`start` and :meth:`stop`."""
        return self._thread is not None and self._thread.is_alive()

    def start(self) -> None:
        """Subscribe to the hub's spectra and start the worker thread (idempotent)."""
        if self._thread is not None:
            return
        with self._cv:
            self._stopping = False
        self._set_state("no model" if self._clf is None else "waiting")
        self._thread = threading.Thread(target=self._run, name="live-classification", daemon=False)
        self._thread.start()
        self._subscription = self.hub.subscribe(self._on_sample, [SPECTRUM])
        if GRIPPER in getattr(self.hub, "streams", ()):
            self._gripper_subscription = self.hub.subscribe(self._on_gripper, [GRIPPER])

    def stop(self, timeout_s: float = 5.0) -> None:
        """Unsubscribe, end the worker thread and wait for it. Safe to call twice."""
        if self._subscription is not None:
            self._subscription.close()
            self._subscription = None
        if self._gripper_subscription is not None:
            self._gripper_subscription.close()
            self._gripper_subscription = None
        thread = self._thread
        if thread is None:
            return
        with self._cv:
            self._stopping = True
            self._queue.clear()
            self._cv.notify_all()
        thread.join(timeout_s)
        if thread.is_alive():  # pragma: no cover - only a hung model gets here
            log.warning("live classification worker did not stop within %.1f s", timeout_s)
        self._thread = None
        self._set_state("stopped")

    # -- configuration (any thread) ------------------------------------------------------------
    @property
    def model(self):
        """The ``TrainedModel`` in use, or None."""
        return self._model

    def set_model(self, model) -> None:
        """Classify with ``model`` (a ``TrainedModel``) from now on; None stops classifying.

        Builds its live classifier here, so a model that cannot classify raises here (its
        own error) and the previous model stays in use. The belief starts again uniform.
        """
        clf = None if model is None else model.live_classifier()
        with self._lock:
            self._model = model
            self._clf = clf
            self._classes = () if clf is None else tuple(str(c) for c in clf.classes)
            self._wl_cache = None
            self._filter = None if clf is None else self._new_filter(len(self._classes))
            self._clear_trial(time.monotonic_ns())
            self._latency.clear()
            self._compute.clear()
            self._bump()
            if self.running:
                self._set_state("no model" if clf is None else "waiting")

    def configure(
        self,
        *,
        kappa: float | None = None,
        max_samples: int | None = None,
        floor: float | None = None,
        min_level: float | None = None,
    ) -> None:
        """Change the decision threshold ``kappa`` (0..1], the sample limit ``max_samples``,
        the likelihood ``floor`` or the default gate's ``min_level`` (mean NIR
        reflectance). A change starts a new belief; ValueError for bad values (the old
        settings stay)."""
        from spectrogui.core.model.bayes import BayesFilter

        with self._lock:
            k = self.kappa if kappa is None else float(kappa)
            n = self.max_samples if max_samples is None else int(max_samples)
            f = self.floor if floor is None else float(floor)
            BayesFilter(2, floor=f, kappa=k, max_samples=n)  # validates, says what is wrong
            changed = (k, n, f) != (self.kappa, self.max_samples, self.floor)
            if min_level is not None:
                if not float(min_level) > 0:
                    raise ValueError(f"in-view level must be above 0, got {min_level}.")
                if (
                    isinstance(self.gate, (SignalGate, PresenceGate))
                    and self.gate.min_level != min_level
                ):
                    self.gate.min_level = float(min_level)
                    changed = True
            if changed:
                self.kappa, self.max_samples, self.floor = k, n, f
                if self._classes:
                    self._filter = self._new_filter(len(self._classes))
                self._clear_trial(time.monotonic_ns())
                if self._state == "decided":
                    self._set_state("waiting")
            self._bump()

    def learn_empty(self) -> None:
        """The next spectrum is the empty probe's (nothing between the fingers): the default
        gate calls an object in view when a reading departs from it (any thread)."""
        self._learn_next = True

    def set_phase_lookup(self, phases: PhaseLookup | None) -> None:
        """Look each spectrum's grasp phase and trial up in ``phases`` from now on (None:
        the spectral gate alone)."""
        self._phases = phases

    def _new_filter(self, n: int):
        from spectrogui.core.model.bayes import BayesFilter

        model = self._model  # likelihoods with its training prior divided out, tempered
        return BayesFilter(
            n,
            floor=self.floor,
            kappa=self.kappa,
            max_samples=self.max_samples,
            prior=getattr(model, "class_prior", None),
            temper=float(getattr(model, "temper", 1.0)),
        )

    # -- trial boundaries (any thread) ---------------------------------------------------------
    def reset(self, t_ns: int | None = None) -> None:
        """Start a new belief (the model's training prior) now, or at ``t_ns`` (monotonic ns): spectra that
        arrived earlier no longer update it. Clears the decision."""
        with self._lock:
            self._clear_trial(time.monotonic_ns() if t_ns is None else int(t_ns))
            if self._state == "decided":
                self._set_state("waiting")
            else:
                self._bump()

    def on_trial_start(self, t_ns: int | None = None) -> None:
        """A trial (grasp) starts: the hook for the recorder's trial start or the sequence
        entering CLOSE. Same as :meth:`reset`."""
        self.reset(t_ns)

    def decision_since(self, t_ns: int) -> tuple[str, float] | None:
        """``(class id, belief at decision)`` if the filter has decided on a belief started
        at or after ``t_ns`` (monotonic ns), else None: an adaptive grasp asks this while
        its fingers close, so a decision left over from the previous trial never counts."""
        with self._lock:
            if self._decision is None or self._reset_at_ns < int(t_ns):
                return None
            return self._classes[self._decision], float(self._confidence or 0.0)

    def trial_starts_at(self, t_ns: int) -> None:
        """A trial starts at ``t_ns`` (monotonic ns), in step with the spectra: those taken
        earlier, even if still queued, update the old belief; the first one taken at or
        after ``t_ns`` starts the new one. For sources that announce a trial ahead of the
        spectra that reach the worker (a replay at 10x)."""
        with self._lock:
            self._pending_starts.append(int(t_ns))

    def _on_gripper(self, sample: Sample) -> None:
        """The gripper's state (its reader thread): when the fingers let go of the object
        the decision on it is over (shown as the last one; spectra from then on wait for
        a new approach); a grasp after that starts a new belief (see :class:`GripEdges`:
        also a hold too short for the poll to see)."""
        edges = self._grips.update(sample.data, int(sample.t_ns))
        if edges:  # the lock only for a change: a busy worker must not hold up the reader
            with self._lock:
                now = time.monotonic_ns()
                self._pending_grips.extend((t, held, now) for t, held in edges)

    def _clear_trial(self, t_ns: int) -> None:
        self._released = self._ended = False
        self._reset_at_ns = t_ns
        if self._filter is not None:
            self._filter.reset()
        k = len(self._classes)
        self._probabilities = None
        self._belief = None
        self._decision = None
        self._confidence = None
        self._decided_by = None
        self._decided_at_s = None
        self._decided_after = 0
        self._hist_t = np.zeros(self.history_len)
        self._hist_b = np.zeros((self.history_len, k))
        self._hist_n = 0
        self._last_in_view_ns = None
        if k:
            prior = getattr(self._model, "class_prior", None)
            start = np.full(k, 1.0 / k) if prior is None else np.asarray(prior, float)
            self._append_history(0.0, start / start.sum())  # the history starts at the prior

    # -- the hub's callback (reader thread): enqueue only ----------------------------------
    def _on_sample(self, sample: Sample) -> None:
        if self._clf is None:
            return
        with self._cv:
            if self._stopping:
                return
            if len(self._queue) == self._queue.maxlen:
                self._dropped += 1
            self._queue.append(sample)
            self._cv.notify()

    # -- worker ------------------------------------------------------------------------------
    def _run(self) -> None:
        while True:
            with self._cv:
                if not self._queue and not self._stopping:
                    self._cv.wait(GRIP_GRACE_S)
                if self._stopping:
                    return
                batch = list(self._queue)
                self._queue.clear()
            if not batch:
                self._apply_stale_grips()
                continue
            for sample in batch:
                try:
                    self._process(sample)
                except Exception as err:  # a model bug must not end live classification
                    self._errors += 1
                    if self._errors == 1:
                        log.exception("live classification failed on a spectrum")
                    with self._lock:
                        self._set_state("error", f"Classification failed: {err}")

    def _calibration(self):
        src = self._calibration_source
        if src is None:
            return None
        return src() if callable(src) else getattr(src, "calibration", None)

    def _process(self, sample: Sample) -> None:
        t0 = time.perf_counter_ns()
        with self._lock:
            clf = self._clf
            if clf is None:
                return
            phases = self._phases
            # The spectrum's trial and grasp phase at its arrival, whenever it is processed.
            trial_start = None if phases is None else phases.trial_start_at(sample.t_ns)
            if trial_start is not None and trial_start > self._reset_at_ns:
                self._clear_trial(trial_start)  # it arrived in a new trial: uniform again
                self._bump()
            # a scan buffered in the device arrives late but shows the world before the reset
            taken = sample.taken_ns
            started = None
            while self._pending_starts and self._pending_starts[0] <= taken:
                started = self._pending_starts.popleft()
            if started is not None and started > self._reset_at_ns:
                self._clear_trial(started)  # the announced trial starts with this spectrum
                if self._state == "decided":
                    self._set_state("waiting")
                self._bump()
            self._apply_grips(lambda t_grip, _queued: t_grip <= taken)
            if taken < self._reset_at_ns:
                return  # taken before the trial started
            cal = self._calibration()
            reading = sample.data
            if cal is None:
                self._set_state("needs calibration")
                return
            if cal is not self._last_calibration:  # new references: a new belief
                had = self._last_calibration is not None
                self._last_calibration = cal
                if had and (self._decision is not None or self._filter.n_updates):
                    self._clear_trial(sample.t_ns)
                    self._set_state("waiting")
                    self._bump()
            try:
                refl = cal.reflectance(
                    reading.counts, integration_time_ms=reading.integration_time_ms
                )
            except SpectrumError as err:
                self._set_state("needs calibration", str(err))
                return
            wl = self.hub.wavelengths
            phase = None if phases is None else phases.phase_at(sample.t_ns)
            learn = getattr(self.gate, "learn_empty", None)
            if learn is not None and (self._learn_next or phase in EMPTY_PHASES):
                # the empty probe's reading: what "in view" departs from
                learn(wl, refl, "manual" if self._learn_next else phase)
                self._learn_next = False
            level = getattr(self.gate, "level", None)
            self._level = float(level(wl, refl)) if level is not None else float("nan")
            seen = bool(self.gate(wl, refl))
            in_phase = phase is None or phase in CLASSIFY_PHASES
            if not seen and self._released:
                self._released = False  # the probe saw nothing: a new approach may start
                self._bump()
            in_view = seen and in_phase and not self._released
            if not in_view:
                self._out_of_view += 1
                if self._in_view:
                    self._in_view = False
                    self._bump()
                last = self._last_in_view_ns
                if (
                    self._decision is not None
                    and not self._ended
                    and self.rearm_s is not None
                    and last is not None
                    and sample.t_ns - last > self.rearm_s * 1e9
                ):
                    self._ended = True  # the object left the view a while ago
                    self._bump()
                if self._decision is None or self._ended:
                    self._set_state("waiting", self._why_waiting(seen, in_phase))
                return
            last = self._last_in_view_ns
            if (
                self.rearm_s is not None
                and last is not None
                and self._filter.n_updates
                and sample.t_ns - last > self.rearm_s * 1e9
            ):
                self._clear_trial(sample.t_ns)  # a new approach after a while out of view
            self._last_in_view_ns = sample.t_ns
            self._in_view = True
            x = self._on_model_axis(wl, refl)
            p = np.asarray(clf.predict_proba_one(x), dtype=float)
            belief = np.asarray(
                self._filter.update(p, unknown=bool(getattr(clf, "last_unknown", False))),
                dtype=float,
            )
            self._probabilities = p
            self._belief = belief
            t_rel = (sample.t_ns - self._reset_at_ns) / 1e9
            self._append_history(t_rel, belief)
            if self._decision is None and self._filter.decided:
                dec = self._filter.decision
                if dec is not None:
                    self._decision = int(dec)
                    self._confidence = float(belief[dec])
                    self._decided_by = "kappa" if belief[dec] >= self.kappa else "samples"
                    self._decided_at_s = t_rel
                    self._decided_after = int(self._filter.n_updates)
            self._processed += 1
            done = time.monotonic_ns()
            self._latency.append((done - sample.t_ns) / 1e6)
            self._compute.append((time.perf_counter_ns() - t0) / 1e6)
            decision = None if self._decision is None else self._classes[self._decision]
            self._bump()
            if decision is not None:
                self._set_state(
                    "decided",
                    f"Decided: {self._name(decision)} ({100 * (self._confidence or 0):.0f}%)",
                )
            elif self._filter.is_unknown:
                self._set_state(
                    "classifying", f"{UNKNOWN_MESSAGE} ({self._filter.n_unknown} spectra)."
                )
            else:
                self._set_state(
                    "classifying", f"Classifying: {self._filter.n_updates} spectra so far."
                )
            model = self._model
            classes = self._classes
        sink = self._sink
        if sink is not None:
            record = ModelRecord(
                str(getattr(model, "model_id", "")), str(getattr(model, "name", "")), classes
            )
            sink.add_prediction(
                LivePrediction(sample.t_ns, sample.seq, record, p, belief, decision)
            )

    def _apply_grips(self, due) -> None:
        """Apply the queued finger changes, oldest first, while ``due(t_ns, queued_at_ns)``
        (the lock held): a grasp after a release starts a new belief, a release ends the
        decision."""
        while self._pending_grips:
            t_grip, held, queued = self._pending_grips[0]
            if not due(t_grip, queued):
                break
            self._pending_grips.popleft()
            if t_grip <= self._reset_at_ns:
                continue
            if held and self._released:  # a new grasp after a release: a new belief
                self._clear_trial(t_grip)
                self._set_state("waiting")
                self._bump()
            elif not held:  # the object left the fingers: its decision is over
                self._released = self._ended = True
                self._set_state("waiting", RELEASED)
                self._bump()

    def _apply_stale_grips(self) -> None:
        """Apply finger changes queued more than :data:`GRIP_GRACE_S` ago that no spectrum
        has come to apply (the spectrometer stopped or was unplugged after the fingers
        opened): the banner must not show a released object as held."""
        with self._lock:
            if not self._pending_grips:
                return
            oldest = time.monotonic_ns() - int(GRIP_GRACE_S * 1e9)
            self._apply_grips(lambda _t, queued: queued <= oldest)

    def _why_waiting(self, seen: bool, in_phase: bool) -> str:
        """The hint of the waiting state: released, out of the grasp's phases, or nothing
        in view (below the in-view level)."""
        if self._released:
            return RELEASED
        if self._ended and not seen:
            return "The object left the view: waiting for the next one."
        if not in_phase:
            return OUT_OF_PHASE
        if not seen and not np.isnan(self._level_rule()):
            return BELOW_LEVEL.format(level=self._level_rule())
        return _MESSAGES["waiting"]

    def _level_rule(self) -> float:
        """The in-view level the gate decides by now (NaN when it does not: a presence gate
        that has learnt the empty probe decides by change from it, not by level)."""
        if isinstance(self.gate, SignalGate) or (
            isinstance(self.gate, PresenceGate) and not self.gate.signatures
        ):
            return float(self.gate.min_level)
        return float("nan")

    def _on_model_axis(self, wl: np.ndarray, refl: np.ndarray) -> np.ndarray:
        """The reflectance on the model's wavelength axis (interpolated when they differ)."""
        model_wl = getattr(self._clf, "wavelengths", None)
        if model_wl is None and self._model is not None:
            model_wl = getattr(self._model, "wavelengths", None)
        if model_wl is None:
            return refl
        key = id(wl)
        if self._wl_cache is None or self._wl_cache[0] != key:
            m = np.asarray(model_wl, dtype=float)
            same = m.shape == np.shape(wl) and np.allclose(m, wl, rtol=0, atol=1e-6)
            self._wl_cache = (key, same)
        if self._wl_cache[1]:
            return refl
        ok = np.isfinite(refl)
        if ok.sum() < 2:
            return np.full(np.shape(model_wl), np.nan)
        out = np.interp(
            np.asarray(model_wl, dtype=float),
            np.asarray(wl)[ok],
            refl[ok],
            left=np.nan,
            right=np.nan,
        )
        return out

    def _append_history(self, t: float, belief: np.ndarray) -> None:
        n = self._hist_n
        if n == self._hist_t.size:  # full: keep the newer half
            half = n // 2
            self._hist_t[: n - half] = self._hist_t[half:n]
            self._hist_b[: n - half] = self._hist_b[half:n]
            n -= half
        self._hist_t[n] = t
        self._hist_b[n] = belief
        self._hist_n = n + 1

    # -- state for the UI ----------------------------------------------------------------------
    def _name(self, class_id: str) -> str:
        return self.taxonomy.display_name(class_id) if self.taxonomy is not None else class_id

    def _bump(self) -> None:
        self._version += 1

    def _set_state(self, state: str, message: str = "") -> None:
        with self._lock:
            message = message or _MESSAGES.get(state, "")
            if state != self._state or message != self._message:
                self._state, self._message = state, message
                self._bump()

    def latency(self) -> LatencyStats:
        """p50/p99 latency of the live path over the last 1024 classified spectra (ms)."""
        with self._lock:
            total = np.fromiter(self._latency, float, len(self._latency))
            compute = np.fromiter(self._compute, float, len(self._compute))
        if total.size == 0:
            return LatencyStats()
        p50, p99 = np.percentile(total, [50, 99])
        c50, c99 = np.percentile(compute, [50, 99])
        return LatencyStats(float(p50), float(p99), float(c50), float(c99), int(total.size))

    def snapshot(self) -> LiveSnapshot:
        """Everything the live panel shows (cheap when nothing changed since the last call)."""
        with self._lock:
            cached = self._snapshot_cache
            if cached is not None and cached.version == self._version:
                counts = (self._processed, self._dropped, self._out_of_view)
                if counts != (cached.processed, cached.dropped, cached.out_of_view):
                    cached = dataclasses.replace(
                        cached,
                        processed=counts[0],
                        dropped=counts[1],
                        out_of_view=counts[2],
                        level=self._level,
                    )
                    self._snapshot_cache = cached
                return cached
            belief = None if self._belief is None else np.array(self._belief)
            n = self._hist_n
            classes = self._classes
            if n:
                # the classes believed most at any time of the trial, highest now first
                peak = self._hist_b[:n].max(axis=0)
                ranked = np.lexsort((-self._hist_b[n - 1], -peak))
                top = [
                    i
                    for i in ranked[: max(1, self.top_k)]
                    if peak[i] > 1.5 / max(1, len(classes)) or i == ranked[0]
                ]
                top = sorted(top, key=lambda i: -self._hist_b[n - 1, i])
                history = np.array(self._hist_b[:n][:, top])
                history_classes = tuple(classes[i] for i in top)
            else:
                history, history_classes = np.zeros((0, 0)), ()
            model = self._model
            snap = LiveSnapshot(
                version=self._version,
                state=self._state,
                message=self._message,
                model_name=str(getattr(model, "name", "")) if model is not None else "",
                model_id=str(getattr(model, "model_id", "")) if model is not None else "",
                classes=classes,
                probabilities=None
                if self._probabilities is None
                else np.array(self._probabilities),
                belief=belief,
                decision=None if self._decision is None else classes[self._decision],
                confidence=self._confidence,
                decided_by=self._decided_by,
                decided_at_s=self._decided_at_s,
                decided_after=self._decided_after,
                n_updates=0 if self._filter is None else int(self._filter.n_updates),
                unknown=bool(self._filter is not None and self._filter.is_unknown),
                n_unknown=0 if self._filter is None else int(self._filter.n_unknown),
                kappa=self.kappa,
                max_samples=self.max_samples,
                in_view=self._in_view,
                history_t=np.array(self._hist_t[:n]),
                history_classes=history_classes,
                history=history,
                latency=self.latency(),
                processed=self._processed,
                dropped=self._dropped,
                out_of_view=self._out_of_view,
                released=self._ended,
                level=self._level,
                min_level=self._level_rule(),
            )
            self._snapshot_cache = snap
            return snap
