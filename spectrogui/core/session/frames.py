"""Which camera frames the recorder stores, and their JPEG encoding.

Cameras deliver more frames than a session needs: :class:`FrameDecimator` keeps one frame
per period of the stored frame rate per camera (counting the frames it skips, which are
skipped on purpose, not lost) and still lets a snapshot frame through whatever the rate
(:meth:`FrameDecimator.keep`). :class:`JpegEncoder` turns an image into the JPEG bytes the
session file stores. Both are used by the recorder's writer thread only.
"""

from __future__ import annotations

import logging
import math
from collections import deque
from collections.abc import Iterable, Mapping

import numpy as np

from spectrogui.core.acquisition.hub import Sample

log = logging.getLogger(__name__)

__all__ = ["FrameDecimator", "JpegEncoder", "frame_period_ns"]

_NEVER = -(2**63)
#: Frames asked for (keep) before they arrived, remembered at most.
_MAX_PENDING_KEEPS = 64


def frame_period_ns(rate: float | Mapping[str, float] | None, stream: str) -> int:
    """The stored-frame period of ``stream`` in ns for ``rate`` (Hz, one number for every
    camera or ``{stream: hz}``); 0 stores every frame (``rate`` None or 0).

    ValueError for a negative, NaN or infinite rate.
    """
    if isinstance(rate, Mapping):
        rate = rate.get(stream)
    if rate is None or rate == 0:
        return 0
    if not rate > 0 or not math.isfinite(rate):
        raise ValueError(
            f"frame rate for {stream} must be > 0 Hz (or 0 for every frame), not {rate!r}"
        )
    return int(round(1e9 / float(rate)))


class FrameDecimator:
    """Keeps ``frame_rate_hz`` frames per second per camera stream (see
    :func:`frame_period_ns`); :attr:`decimated` counts the frames skipped per stream."""

    def __init__(
        self, streams: Iterable[str], frame_rate_hz: float | Mapping[str, float] | None
    ) -> None:
        streams = list(streams)
        self._period_ns = {s: frame_period_ns(frame_rate_hz, s) for s in streams}
        self._next_ns: dict[str, int] = dict.fromkeys(streams, _NEVER)
        #: Frames skipped on purpose per stream (writer thread only; read from any).
        self.decimated: dict[str, int] = dict.fromkeys(streams, 0)
        # Frames skipped lately, and frames asked for before they arrived, so keep() can
        # store a snapshot frame whatever the stored frame rate.
        self._dropped: dict[str, deque[Sample]] = {s: deque(maxlen=4) for s in streams}
        self._keep: set[tuple[str, int]] = set()

    def admit(self, sample: Sample) -> bool:
        """True to store this frame; False when the rate skips it (counted in
        :attr:`decimated`, and remembered a while for :meth:`keep`)."""
        stream = sample.stream
        period = self._period_ns.get(stream, 0)
        if (stream, sample.seq) in self._keep:
            self._keep.discard((stream, sample.seq))
            period = 0
        if not period:
            return True
        # Frames are kept on a schedule of one per period, with a quarter period of slack so
        # camera jitter does not skip the frame that is due (the stored rate is exact on
        # average). A frame that arrives late (after a stall) moves the schedule on, so two
        # stored frames are never less than half a period apart.
        due = self._next_ns.get(stream, _NEVER)
        slack = period // 4
        if sample.t_ns < due - slack:
            self.decimated[stream] = self.decimated.get(stream, 0) + 1
            self._dropped.setdefault(stream, deque(maxlen=4)).append(sample)
            return False
        self._next_ns[stream] = max(due + period, sample.t_ns + period - period // 2 + slack)
        return True

    def wanted(self, stream: str, seq: int) -> bool:
        """True for a frame asked for with :meth:`keep` that has not arrived yet."""
        return (stream, seq) in self._keep

    def keep(self, stream: str, seq: int) -> Sample | None:
        """Store frame ``seq`` of ``stream`` whatever the rate (a snapshot).

        Returns the frame if it was skipped lately (no longer counted as decimated: store it
        now); None otherwise, and :meth:`admit` lets it through when it arrives.
        """
        key = (str(stream), int(seq))
        dropped = self._dropped.get(key[0], ())
        for sample in dropped:
            if sample.seq == key[1]:
                dropped.remove(sample)
                self.decimated[key[0]] -= 1
                self._keep.add(key)
                return sample
        if len(self._keep) < _MAX_PENDING_KEEPS:
            self._keep.add(key)
        return None


class JpegEncoder:
    """Encodes RGB (h, w, 3) or grey (h, w) uint8 images as JPEG at ``quality`` (0-100)."""

    def __init__(self, quality: int = 90) -> None:
        if not 0 <= int(quality) <= 100:
            raise ValueError(f"jpeg_quality must be 0..100, not {quality!r}")
        self.quality = int(quality)
        self._cv2 = None

    def load(self) -> None:
        """Import OpenCV now (so the writer thread does not stall on the first frame)."""
        if self._cv2 is None:
            import cv2

            self._cv2 = cv2

    def encode(self, image: np.ndarray) -> bytes | None:
        """The JPEG bytes of ``image``, or None when OpenCV cannot encode it (logged)."""
        self.load()
        cv2 = self._cv2
        try:
            img = np.asarray(image)
            bgr = cv2.cvtColor(img, cv2.COLOR_RGB2BGR) if img.ndim == 3 else img
            ok, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, self.quality])
        except cv2.error as err:
            log.warning("recorder: JPEG encoding failed: %s", " ".join(str(err).split()))
            return None
        return buf.tobytes() if ok else None
