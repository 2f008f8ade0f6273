"""Grasp and release edges from the gripper's polled statuses, for the live engine
(:mod:`.live_engine`): a hold shorter than the poll period is never seen as held, so a
closing move followed by opening counts as a grasp and its release. Qt-free."""

from __future__ import annotations

__all__ = ["GripEdges"]


class GripEdges:
    """Grasp and release edges from the gripper's polled statuses (one thread only).

    ``update(status, t_ns)`` returns the edges the status shows, as ``(t_ns, held)``
    pairs: ``(t, True)`` a grasp (the object held, :attr:`GripperStatus.object_held`),
    ``(t, False)`` a release (the first status without it after one with it).

    Polled statuses miss a hold shorter than the poll period: the fingers are seen
    closing, then opening, never holding. So a closing move (the request below the
    fingers' opening) is remembered until it holds something or stops (at its request:
    nothing between the fingers, or stopped by hand); when, instead, the next status asks
    the fingers to open past where they were, the move held something unseen: a grasp just
    after the previous status and its release at this one. The request a hold was made
    with counts no more once it held (fingers that close on to it after a slip are no new
    grasp) until the fingers are asked to open. Statuses without ``position_mm`` and
    ``requested_mm`` give the held edges only.
    """

    #: Finger travel (mm) below which a request is no move (the registers' resolution).
    TOLERANCE_MM = 1.0

    def __init__(self) -> None:
        self.held = False
        self._closing = False  # a closing move seen that has neither held nor stopped
        self._spent: float | None = None  # the request of the last hold (no new closing)
        self._position: float | None = None  # the previous status's opening, mm
        self._t_ns = 0  # the previous status's arrival

    def update(self, status, t_ns: int) -> list[tuple[int, bool]]:
        held = bool(getattr(status, "object_held", False))
        pos = getattr(status, "position_mm", None)
        req = getattr(status, "requested_mm", None)
        tol = self.TOLERANCE_MM
        edges: list[tuple[int, bool]] = []
        if held != self.held:
            edges.append((t_ns, held))
        if pos is not None and req is not None:
            pos, req = float(pos), float(req)
            last = self._position
            if held:
                self._closing = False
                self._spent = req
            elif last is not None and req > last + tol:  # asked to open past where they were
                if self._closing and not self.held:  # the hold fell between two polls
                    edges += [(min(self._t_ns + 1, t_ns), True), (t_ns, False)]
                self._closing = False
                self._spent = None
            elif not getattr(status, "moving", True):
                self._closing = False  # stopped without holding: nothing was held
            elif req < pos - tol and (self._spent is None or abs(req - self._spent) > tol):
                self._closing = True
            self._position = pos
        self.held = held
        self._t_ns = t_ns
        return edges
