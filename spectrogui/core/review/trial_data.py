"""Everything the trial view shows of one trial, read from a session in one go.

:func:`load_trial` runs on the review's worker thread and returns an immutable
:class:`TrialData` snapshot that the GUI only reads. Handing it the previous snapshot of the
same trial makes a live trial cheap to follow: only spectra recorded since are read.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from spectrogui.core.review.timeline import (
    Band,
    Waterfall,
    excluded_intervals,
    phase_bands,
    to_seconds,
    waterfall,
)
from spectrogui.core.review.values import RAW, display_values
from spectrogui.core.session.models import Exclusion, LabelEvent, Note, SpectraTable, TrialInfo
from spectrogui.core.session.store import Session
from spectrogui.core.spectra.calibration import Calibration

__all__ = ["TrialData", "load_trial", "SPECTRUM_STREAM", "CAMERA_STREAMS"]

SPECTRUM_STREAM = "spectrometer"
#: Camera streams the trial view shows, in order.
CAMERA_STREAMS = ("scene", "endoscope")


@dataclass(frozen=True)
class TrialData:
    """One trial on its own timeline (seconds from ``trial.start_ns``).

    ``spectra``: the raw table; ``t_s`` its times; ``values`` what is plotted (``kind``
    ``"raw"`` or ``"reflectance"``, ``note`` why not as asked). ``gripper``: arrays ``t_s``,
    ``position_mm``, ``force_n``; ``arm``: ``t_s``, ``z_mm``. ``frames``: per camera stream
    ``(frame ids, t_s)``. ``excluded_spans``: seconds, for shading.
    """

    trial: TrialInfo
    wavelengths: np.ndarray
    spectra: SpectraTable
    t_s: np.ndarray
    values: np.ndarray
    kind: str
    note: str
    waterfall: Waterfall | None
    phases: list[Band]
    excluded_spans: list[tuple[float, float]]
    gripper: dict[str, np.ndarray]
    arm: dict[str, np.ndarray]
    frames: dict[str, tuple[np.ndarray, np.ndarray]]
    history: list[LabelEvent]
    exclusions: list[Exclusion]
    notes: list[Note]
    end_s: float
    requested_kind: str = RAW
    annotations_key: tuple = field(default=(), compare=False)
    #: An adaptive grasp's decision: ``{"class", "belief", "opening_mm", "t_s",
    #: "before_contact", "grip_force_n"}`` (``t_s`` from the trial start), else None.
    decision: dict | None = None

    @property
    def trial_id(self) -> int:
        """The trial's id."""
        return self.trial.id

    @property
    def n_spectra(self) -> int:
        """Spectra in the trial (excluded ones too)."""
        return len(self.spectra)

    @property
    def last_spectrum_id(self) -> int:
        """Row id of the newest spectrum read (0 when none)."""
        return int(self.spectra.ids[-1]) if len(self.spectra) else 0


def _concat(a: SpectraTable, b: SpectraTable) -> SpectraTable:
    if not len(a):
        return b
    if not len(b):
        return a
    return SpectraTable(
        np.concatenate([a.ids, b.ids]),
        np.concatenate([a.trial_id, b.trial_id]),
        np.concatenate([a.t_ns, b.t_ns]),
        np.concatenate([a.counts, b.counts]),
        np.concatenate([a.integration_ms, b.integration_ms]),
        np.concatenate([a.scans, b.scans]),
        a.phase + b.phase,
        np.concatenate([a.excluded, b.excluded]),
    )


def _sorted_by_time(table: SpectraTable) -> SpectraTable:
    order = np.argsort(table.t_ns, kind="stable")
    if np.array_equal(order, np.arange(order.size)):
        return table
    return SpectraTable(
        table.ids[order],
        table.trial_id[order],
        table.t_ns[order],
        table.counts[order],
        table.integration_ms[order],
        table.scans[order],
        [table.phase[i] for i in order],
        table.excluded[order],
    )


def load_trial(
    session: Session,
    trial_id: int,
    *,
    kind: str = RAW,
    calibration: Calibration | None = None,
    calibration_note: str = "",
    previous: TrialData | None = None,
    trial: TrialInfo | None = None,
) -> TrialData:
    """Read trial ``trial_id`` for the trial view.

    ``kind`` ``"reflectance"`` uses ``calibration`` (else raw counts, with
    ``calibration_note``). ``previous``: an earlier snapshot of this trial; its spectra are
    kept and only newer ones read, unless the exclusions changed. ``trial``: its
    :class:`TrialInfo` when the caller has it already (saves a query).
    """
    info = trial if trial is not None and trial.id == trial_id else session.trial(trial_id)
    exclusions = session.exclusions(trial_id)
    history = session.label_history(trial_id)
    notes = session.notes(trial_id)
    key = (len(exclusions), len(history), len(notes))
    reuse = (
        previous is not None and previous.trial_id == trial_id and previous.exclusions == exclusions
    )
    if reuse:
        new = session.spectra(trial_id, stream=SPECTRUM_STREAM, since_id=previous.last_spectrum_id)
        table = _sorted_by_time(_concat(previous.spectra, new))
    else:
        table = _sorted_by_time(session.spectra(trial_id, stream=SPECTRUM_STREAM))
    origin = info.start_ns
    t_s = to_seconds(table.t_ns, origin)
    wl = session.wavelengths(SPECTRUM_STREAM)
    npx = table.counts.shape[1] if table.counts.ndim == 2 else 0
    if wl is None or (npx and wl.size != npx):  # unknown axis: pixel numbers
        wl = np.arange(npx, dtype=float)
    if reuse and previous.requested_kind == kind and previous.n_spectra == len(table):
        shown_values, shown_kind, note, wf = (
            previous.values,
            previous.kind,
            previous.note,
            previous.waterfall,
        )
    else:
        shown = display_values(
            table.counts, table.integration_ms, kind, calibration, calibration_note
        )
        shown_values, shown_kind, note = shown.values, shown.kind, shown.note
        wf = waterfall(t_s, wl, shown_values)

    grip = session.gripper_states(trial_id)
    arm = session.arm_states(trial_id)
    frames = {}
    for stream in CAMERA_STREAMS:
        index = session.frame_index(trial_id, stream)
        ids = np.array([i for i, _t in index], dtype=np.int64)
        frames[stream] = (ids, to_seconds([t for _i, t in index], origin))

    last = [origin]
    for arr in (table.t_ns, grip["t_ns"], arm["t_ns"]):
        if len(arr):
            last.append(int(arr[-1]))
    for _stream, (_ids, ts) in frames.items():
        if len(ts):
            last.append(origin + int(round(ts[-1] * 1e9)))
    phases = session.phases(trial_id)
    if phases:
        last.append(int(phases[-1][1]))
    end_ns = info.stop_ns if info.stop_ns is not None else max(last)
    spans = [
        (float(to_seconds(a, origin)), float(to_seconds(b, origin)))
        for a, b in excluded_intervals(exclusions, origin, end_ns)
    ]
    return TrialData(
        trial=info,
        wavelengths=np.asarray(wl, dtype=float),
        spectra=table,
        t_s=t_s,
        values=shown_values,
        kind=shown_kind,
        note=note,
        waterfall=wf,
        phases=phase_bands(phases, origin, end_ns),
        excluded_spans=spans,
        gripper={
            "t_s": to_seconds(grip["t_ns"], origin),
            "position_mm": grip["position_mm"],
            "force_n": grip["force_n"],
        },
        arm={"t_s": to_seconds(arm["t_ns"], origin), "z_mm": arm["z"] * 1000.0},
        frames=frames,
        history=history,
        exclusions=exclusions,
        notes=notes,
        end_s=float(to_seconds(end_ns, origin)),
        requested_kind=kind,
        annotations_key=key,
        decision=decision_point(session, info),
    )


def decision_point(session: Session, info: TrialInfo) -> dict | None:
    """The adaptive grasp's decision in trial ``info`` from its attributes (None when the
    trial was not adaptive or never decided)."""
    from spectrogui.core.session.importers import trial_attributes

    a = trial_attributes(session).get(info.id, {})
    if a.get("decision_t_ns") is None:
        return None
    return {
        "class": a.get("decided_class"),
        "belief": a.get("decision_belief"),
        "opening_mm": a.get("decision_opening_mm"),
        "t_s": (int(a["decision_t_ns"]) - info.start_ns) / 1e9,
        "before_contact": bool(a.get("decided_before_contact")),
        "grip_force_n": a.get("grip_force_n"),
    }
