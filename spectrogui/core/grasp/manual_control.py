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
from collections import deque
from collections.abc import Callable

from spectrogui.devices.base import PAPER_GRIP_FORCE_N, Arm, DeviceError, Gripper

log = logging.getLogger(__name__)

__all__ = ["ManualControl"]

_STOP = object()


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
