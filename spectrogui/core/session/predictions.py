"""Records of the live classifier's output as stored in a session (schema 2).

One :class:`Prediction` per classified spectrum: the classifier's class probabilities, the
Bayes filter's belief after the update and the decision in force, with the model's id so a
review knows which classifier said it. Vectors are stored as float32 blobs in the order of
the model's classes (:class:`ModelRecord`). :class:`LivePrediction` is one on its way from
the live classifier into a recording, through a :class:`PredictionSink`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

__all__ = [
    "Prediction",
    "ModelRecord",
    "LivePrediction",
    "PredictionSink",
    "to_blob",
    "from_blob",
]


@dataclass(frozen=True)
class ModelRecord:
    """A classifier named in a session: ``model_id``, ``name`` and its ``classes`` (ids, the
    order of every probability/belief vector)."""

    model_id: str
    name: str
    classes: tuple[str, ...]


@dataclass(frozen=True)
class Prediction:
    """One classified spectrum.

    ``trial_id``: the trial it arrived in (None outside trials). ``t_ns``: the spectrum's
    arrival time (monotonic ns); ``spectrum_seq``: its hub sequence number.
    ``probabilities`` and ``belief``: float32 ``(k,)`` in the model's class order, each
    summing to 1. ``decision``: the class id decided so far in the trial, or None.
    """

    id: int
    trial_id: int | None
    t_ns: int
    spectrum_seq: int
    model_id: str
    probabilities: np.ndarray
    belief: np.ndarray
    decision: str | None


def to_blob(values) -> bytes:
    """A 1-D vector as little-endian float32 bytes."""
    return np.asarray(values, dtype="<f4").reshape(-1).tobytes()


def from_blob(blob: bytes) -> np.ndarray:
    """The float32 vector stored by :func:`to_blob` (a read-only array)."""
    return np.frombuffer(blob, dtype="<f4")


@dataclass(frozen=True)
class LivePrediction:
    """The live classifier's output for one spectrum, on its way into a recording.

    ``t_ns``: the spectrum's arrival time on the hub's clock (monotonic ns), which decides
    the trial it belongs to; ``spectrum_seq``: its hub sequence number. ``model``: the
    classifier (its id, name and class order). ``probabilities`` / ``belief``: ``(k,)`` in
    that class order; ``decision``: the class id decided so far, or None.
    """

    t_ns: int
    spectrum_seq: int
    model: ModelRecord
    probabilities: np.ndarray
    belief: np.ndarray
    decision: str | None = None


@runtime_checkable
class PredictionSink(Protocol):
    """Where the live classifier puts its predictions (the recorder's prediction intake,
    or :class:`~spectrogui.core.session.recording.RecordingControl` for whatever recording
    runs). ``add_prediction`` returns at once and never raises because a recording ended:
    a sink that is not recording drops the prediction."""

    def add_prediction(self, prediction: LivePrediction) -> None:
        """Store ``prediction`` (in the trial in force at ``prediction.t_ns``)."""
        ...
