"""What travels through the recorder's queue besides samples, and how it is written.

Control requests (trial start/stop, phases, events, label changes, metadata, calibrations,
models, predictions) become :class:`Control` items in the sample queue, so they are ordered
with the samples by time; the writer thread turns them into operations and
:func:`run_op` writes each into the session inside the batch's transaction. A trial
(:class:`~spectrogui.core.session.timeline.TimelineTrial`) or :class:`CalibrationRef` stands
for a row whose id is known only once the batch that creates it is committed.
"""

from __future__ import annotations

from concurrent.futures import Future
from dataclasses import dataclass
from typing import Any

from spectrogui.core.session.store import Session

__all__ = ["CalibrationRef", "Control", "run_op"]


class CalibrationRef:
    """A calibration queued for the file: ``id`` once committed."""

    __slots__ = ("id",)

    def __init__(self) -> None:
        self.id: int | None = None


@dataclass(slots=True)
class Control:
    """A control request travelling through the sample queue."""

    op: str  # "start" | "stop" | "phase" | "event" | "calibration" | "label" | "meta" | ...
    t_ns: int
    args: dict
    ref: Any = None
    future: Future | None = None


def run_op(s: Session, op: tuple, new_ids: dict) -> None:
    """Write one queued operation ``op`` into session ``s`` (the writer thread, inside its
    transaction). ``new_ids`` maps refs created in this batch to their new row ids."""

    def tid(ref):
        if ref is None:
            return None
        return ref.id if ref.id is not None else new_ids[ref]

    kind = op[0]
    if kind == "start":
        _, ref, t, args, cal = op
        new_ids[ref] = s.begin_trial(t_ns=t, calibration_id=tid(cal), **args)
        ref.fields = {k: args.get(k) for k in ("label", "object_id", "rotation_deg")}
    elif kind == "stop":
        _, ref, t, status, reason = op
        s.end_trial(tid(ref), t_ns=t, status=status, reason=reason)
    elif kind == "phase":
        _, ref, name, t = op
        s.add_phase(tid(ref), name, t)
    elif kind == "event":
        _, ref, ev_kind, message, stream, t = op
        s.add_event(ev_kind, message, t_ns=t, stream=stream, trial_id=tid(ref))
    elif kind == "calibration":
        _, ref, data, t = op
        new_ids[ref] = s.add_calibration(data, t)
    elif kind == "label":
        _, ref, args = op
        old = ref.fields.get(args["field"])
        s.add_label_event(
            tid(ref),
            args["new"],
            old=old,
            field=args["field"],
            reason=args["reason"],
            author=args["author"],
        )
        ref.fields[args["field"]] = args["new"]
    elif kind == "attributes":
        _, ref, values = op
        from spectrogui.core.session.importers.common import TRIAL_ATTRIBUTES_KEY

        attrs = s.meta.get(TRIAL_ATTRIBUTES_KEY) or {}
        attrs.setdefault(str(tid(ref)), {}).update(values)
        s.set_meta(TRIAL_ATTRIBUTES_KEY, attrs)
    elif kind == "meta":
        _, key, value = op
        s.set_meta(key, value)
    elif kind == "model":
        _, model_id, name, classes = op
        s.add_model(model_id, name, classes)
    elif kind == "prediction":
        _, ref, *row = op
        s.add_predictions([(tid(ref), *row)])
    elif kind == "stream":
        _, name, stream_kind, identity, wl = op
        s.register_stream(name, stream_kind, identity=identity, wavelengths=wl)
