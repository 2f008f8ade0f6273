"""Operator jog commands (gripper, arm) run on one owned worker thread.

Device commands can take a round trip to the device (Modbus, RTDE), so the GUI hands them to
:class:`ManualControl`, which runs them in order on its own thread and reports failures as
messages. The grasp sequence (a later layer) drives devices itself; this is for the jog
panel and the simulated table.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from spectrogui.devices.base import PAPER_GRIP_FORCE_N, Arm, DeviceError, Gripper

log = logging.getLogger(__name__)

__all__ = ["ManualControl", "MoveTicket", "ARRIVED_M"]

_STOP = object()

#: A move has arrived when the TCP stands within this distance of its target (m), as the
#: grasp sequence's moves do.
ARRIVED_M = 2e-3
#: A move counts as stopped short once the arm stood still off its target this long (s):
#: STOP (or a safeguard) halted it.
_STOPPED_SHORT_S = 0.3
_POLL_S = 0.02  # 50 Hz, like the grasp sequence


@dataclass
class MoveTicket:
    """How one move the operator asked for is going, for the screen to poll.

    ``what``: what was asked ("move to HOME"); ``state``: "queued", "moving", "arrived"
    (ended where asked, fingers opened too for a place-back), "stopped" (STOP or a
    safeguard halted it short of its target) or "failed" (the device refused or timed out);
    ``message``: one line for the operator. Written by the worker thread only.
    """

    what: str
    state: str = "queued"
    message: str = ""

    @property
    def done(self) -> bool:
        """True once the move ended, one way or another."""
        return self.state in ("arrived", "stopped", "failed")


class ManualControl:
    """Queue of jog commands for ``gripper`` and ``arm``; :meth:`stop` ends the worker."""

    def __init__(self, gripper: Gripper, arm: Arm) -> None:
        self.gripper = gripper
        self.arm = arm
        self._queue: queue.Queue = queue.Queue()
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()
        self.messages: deque[str] = deque(maxlen=100)
        self._jog_target: list[float] | None = None  # worker thread only

    def _submit(self, fn: Callable[[], None], what: str) -> None:
        with self._lock:
            if self._thread is None:
                self._thread = threading.Thread(
                    target=self._run, name="manual-control", daemon=False
                )
                self._thread.start()
        self._queue.put((fn, what))

    def _run(self) -> None:
        while True:
            item = self._queue.get()
            if item is _STOP:
                return
            fn, what = item
            try:
                fn()
            except DeviceError as err:
                self.messages.append(f"Could not {what}: {err}")
            except Exception as err:  # a backend bug must not kill the worker
                log.exception("manual command %s failed", what)
                self.messages.append(f"Could not {what}: {err}")

    def move_gripper(
        self, opening_mm: float, *, speed: float = 0.5, force_n: float = PAPER_GRIP_FORCE_N
    ) -> None:
        """Move the fingers to ``opening_mm`` (activating the gripper first if needed)."""

        def go() -> None:
            if not self.gripper.status().activated:
                self.gripper.activate()
            self.gripper.move(opening_mm, speed=speed, force_n=force_n)

        self._submit(go, f"move the gripper to {opening_mm:.0f} mm")

    def move_arm(self, pose, *, speed: float = 0.05) -> None:
        """Move the TCP linearly to ``pose`` (6,), metres and radians, at ``speed`` m/s."""
        target = [float(x) for x in pose]

        def go() -> None:
            self.arm.move_linear(target, speed=speed)

        self._submit(go, "move the arm")

    def go_to(
        self,
        pose,
        *,
        name: str,
        speed: float = 0.05,
        open_after: bool = False,
        timeout_s: float = 60.0,
    ) -> MoveTicket:
        """Move the TCP linearly to ``pose`` (6,) at ``speed`` m/s and follow it to the end;
        ``name`` says where ("HOME", "GRASP"). With ``open_after`` the fingers open once the
        arm arrived (placing a held object back), never when it stopped short. Returns the
        :class:`MoveTicket` the screen polls for "arrived"."""
        target = np.array([float(x) for x in pose], dtype=float)
        what = f"place the object back at {name}" if open_after else f"move to {name}"
        ticket = MoveTicket(what)

        def go() -> None:
            ticket.state = "moving"
            ticket.message = f"Moving to {name}…"
            try:
                self.arm.move_linear(list(target), speed=speed)
                ok, why = self._follow(target, timeout_s)
                if not ok:
                    ticket.state, ticket.message = why
                    return
                if open_after:
                    ticket.message = f"At {name}: opening the fingers…"
                    self.gripper.open_fingers()
                    end = time.monotonic() + 10.0
                    time.sleep(_POLL_S)
                    while self.gripper.status().moving:
                        if time.monotonic() > end:
                            ticket.state = "failed"
                            ticket.message = f"At {name}, but the fingers did not open in 10 s."
                            return
                        time.sleep(_POLL_S)
                    ticket.message = f"Placed back: the arm is at {name}, the fingers are open."
                else:
                    ticket.message = f"Arrived at {name}."
                ticket.state = "arrived"
            except DeviceError as err:
                ticket.state, ticket.message = "failed", f"Could not {what}: {err}"
                raise

        self._submit(go, what)
        return ticket

    def open_fingers(self) -> MoveTicket:
        """Open the fingers fully (activating the gripper first if needed) and follow them
        until they stand still; returns the :class:`MoveTicket`."""
        ticket = MoveTicket("open the gripper")

        def go() -> None:
            ticket.state, ticket.message = "moving", "Opening the fingers…"
            try:
                if not self.gripper.status().activated:
                    self.gripper.activate()
                self.gripper.open_fingers()
                end = time.monotonic() + 10.0
                time.sleep(_POLL_S)
                while self.gripper.status().moving:
                    if time.monotonic() > end:
                        ticket.state = "failed"
                        ticket.message = "The fingers did not open within 10 s."
                        return
                    time.sleep(_POLL_S)
                st = self.gripper.status()
                ticket.state = "arrived"
                ticket.message = f"The fingers are open ({st.position_mm:.0f} mm)."
            except DeviceError as err:
                ticket.state, ticket.message = "failed", f"Could not open the gripper: {err}"
                raise

        self._submit(go, "open the gripper")
        return ticket

    def _follow(self, target: np.ndarray, timeout_s: float) -> tuple[bool, tuple[str, str]]:
        """Poll the arm until it stands at ``target`` (True), or stood still elsewhere, was
        stopped for safety or ran out of time (False, with the ticket's state and message)."""
        end = time.monotonic() + timeout_s
        still_since = None
        while True:
            st = self.arm.state()
            off = float(np.linalg.norm(np.asarray(st.tcp_pose[:3], dtype=float) - target[:3]))
            if not st.moving and off < ARRIVED_M:
                return True, ("arrived", "")
            if st.stop_reason or st.protective_stop or st.emergency_stop:
                why = st.stop_reason or (
                    "emergency stop" if st.emergency_stop else "protective stop"
                )
                return False, ("failed", f"The arm stopped {off * 1000:.0f} mm short: {why}")
            now = time.monotonic()
            if st.moving:
                still_since = None
            elif still_since is None:
                still_since = now
            elif now - still_since >= _STOPPED_SHORT_S:
                return False, ("stopped", f"Stopped {off * 1000:.0f} mm before the target.")
            if now > end:
                return False, ("failed", f"The arm did not arrive within {timeout_s:g} s.")
            time.sleep(_POLL_S)

    def jog_arm(
        self, dx_m: float = 0.0, dy_m: float = 0.0, dz_m: float = 0.0, *, speed: float = 0.02
    ) -> None:
        """Move the TCP by (``dx_m``, ``dy_m``, ``dz_m``) metres from where it is now."""

        def go() -> None:
            state = self.arm.state()
            # Jogs pressed in a row add up: while the last jog still moves, start from its
            # target rather than from wherever the arm is on its way.
            base = (
                self._jog_target
                if state.moving and self._jog_target is not None
                else state.tcp_pose
            )
            pose = [float(x) for x in base]
            pose[0] += dx_m
            pose[1] += dy_m
            pose[2] += dz_m
            self.arm.move_linear(pose, speed=speed)
            self._jog_target = pose

        self._submit(
            go, f"jog the arm by ({dx_m * 1000:+.0f}, {dy_m * 1000:+.0f}, {dz_m * 1000:+.0f}) mm"
        )

    def stop_all(self) -> None:
        """Stop the arm and the fingers where they are."""

        def go() -> None:
            self.arm.stop()
            self.gripper.stop()

        self._submit(go, "stop")

    def drain_messages(self) -> list[str]:
        """Failure messages since the last call."""
        out = []
        while self.messages:
            out.append(self.messages.popleft())
        return out

    def stop(self, timeout_s: float = 5.0) -> None:
        """Finish queued commands and end the worker thread."""
        with self._lock:
            thread, self._thread = self._thread, None
        if thread is not None:
            self._queue.put(_STOP)
            thread.join(timeout_s)
