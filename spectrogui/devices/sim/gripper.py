"""Simulated Robotiq 2F-85: activation, motion at speed, contact detection, faults.

No thread: the finger position is computed from the elapsed time whenever anyone asks
(:meth:`SimGripper.status`, or the world on behalf of the spectrometer and cameras).
"""

from __future__ import annotations

import math
import threading
import time

from spectrogui.devices.base import (
    PAPER_GRIP_FORCE_N,
    DeviceFault,
    DeviceIdentity,
    DeviceState,
    DeviceTimeout,
    Gripper,
    GripperStatus,
    ObjectDetection,
)
from spectrogui.devices.robotiq.registers import FAULT_MESSAGES, MAX_SPEED_MM_S, MIN_SPEED_MM_S
from spectrogui.devices.robotiq.status import check_move_args
from spectrogui.devices.sim.motion import Motion
from spectrogui.devices.sim.world import SimWorld

__all__ = ["SimGripper", "FAULT_MESSAGES"]

# The simulated gripper is a Robotiq 2F-85: fault codes, speeds and limits come from the
# real driver's register map (robotiq/registers.py).
_FORCE_RAMP_S = 0.15  # time for the grip force to build up after contact


class SimGripper(Gripper):
    """A simulated Robotiq 2F-85 acting on a :class:`SimWorld`.

    ``SimGripper(world, *, name="gripper", seed=0, activation_s=0.5, initial_opening_mm=None,
    time_scale=1.0)`` (default: the world's current finger opening). ``time_scale`` > 1 runs
    the fingers' motion and the force ramp that many times faster (tests run simulated grasps
    faster than real time; 1 is the real gripper's timing; ``activation_s`` is as given).

    * :meth:`activate` takes ``activation_s`` (the status says activated afterwards); moving
      before that raises :class:`DeviceFault` code 0x07 "activate first".
    * :meth:`move` runs at ``20 + 130 * speed`` mm/s (speed 0..1, full speed 150 mm/s).
      Closing on an object between the fingers stops at its width with
      ``ObjectDetection.CONTACT_CLOSING``, and the force ramps to the requested force over
      0.15 s; otherwise the fingers reach the request with ``AT_POSITION``.
    * ``current_ma`` follows the motion and the grip force.
    * :meth:`slip` lets a held object slip out (the fingers close on to the request).
    * :meth:`inject_fault` sets a Robotiq fault code for tests (0x0A-0x0F are major faults
      that also deactivate the gripper); :meth:`clear_fault` clears it, re-activating if
      needed.
    """

    def __init__(
        self,
        world: SimWorld,
        *,
        name: str = "gripper",
        seed: int = 0,
        activation_s: float = 0.5,
        initial_opening_mm: float | None = None,
        time_scale: float = 1.0,
    ) -> None:
        super().__init__(name)
        if not (math.isfinite(time_scale) and time_scale > 0):
            raise ValueError(f"time_scale must be a positive number, not {time_scale!r}")
        self._world = world
        self._time_scale = float(time_scale)
        self._activation_ns = int(activation_s * 1e9)
        self._lock = threading.RLock()
        opening = (
            world.finger_opening_mm if initial_opening_mm is None else float(initial_opening_mm)
        )
        self._motion = Motion.still([opening])
        world.set_finger_motion(self._motion)
        self._contact_ns: int | None = None  # when the current motion meets the object
        self._requested = opening
        self._force_req = 0.0
        self._speed = 1.0
        self._activated_at_ns: int | None = None  # activation completes at this time
        self._fault = 0
        self._identity = DeviceIdentity(
            kind="gripper",
            model="Robotiq 2F-85 (simulated)",
            serial=f"SIM-2F85-{int(seed) % 9999 + 1:04d}",
            backend="sim",
            firmware="sim-1",
        )

    @property
    def identity(self) -> DeviceIdentity:
        """Model "Robotiq 2F-85 (simulated)", backend "sim"."""
        return self._identity

    def open(self) -> None:
        """Connect (the gripper keeps its activation state across reconnects)."""
        with self._lock:
            self._state = DeviceState.FAULT if self._fault else DeviceState.OPEN

    def close(self) -> None:
        """Disconnect. Like the real gripper, a motion under way runs to its end."""
        with self._lock:
            self._state = DeviceState.CLOSED

    # ------------------------------------------------------------------ activation
    def _is_activated(self, now: int) -> bool:
        return self._activated_at_ns is not None and now >= self._activated_at_ns

    def activate(self, timeout_s: float = 5.0) -> None:
        """Run the activation routine (``activation_s``); blocks until activated.

        Raises :class:`DeviceTimeout` if ``timeout_s`` is shorter than the routine (it keeps
        running: the status shows activated once done), :class:`DeviceFault` while a major
        fault is active.
        """
        with self._lock:
            self._require_open()
            now = time.monotonic_ns()
            if self._fault >= 0x0A:
                raise self._fault_error(self._fault)
            if self._activated_at_ns is None:
                self._activated_at_ns = now + self._activation_ns
            if self._fault in (0x05, 0x07):
                self._fault = 0
                self._state = DeviceState.OPEN
            wait_ns = self._activated_at_ns - now
        if wait_ns <= 0:
            return
        if wait_ns > timeout_s * 1e9:
            time.sleep(max(0.0, timeout_s))
            raise DeviceTimeout(
                f"activation did not finish within {timeout_s:g} s.",
                device=self.name,
                hint="Wait for it, then check the status.",
            )
        time.sleep(wait_ns / 1e9)

    # ------------------------------------------------------------------ motion
    def _speed_mm_s(self, speed: float) -> float:
        """Finger speed of the simulation (mm/s): the Robotiq's at ``speed``, time-scaled."""
        return (MIN_SPEED_MM_S + (MAX_SPEED_MM_S - MIN_SPEED_MM_S) * speed) * self._time_scale

    def _freeze(self, now: int) -> None:
        """(lock held) Stop the fingers where they are at ``now``, keeping a grip."""
        pos = float(self._motion.at(now)[0])
        holding = self._contact_ns is not None and now >= self._contact_ns
        self._motion = Motion.still([pos], now)
        self._requested = pos if not holding else self._requested
        if not holding:
            self._contact_ns = None
        self._world.set_finger_motion(self._motion, contact_ns=self._contact_ns)

    def move(
        self, opening_mm: float, *, speed: float = 1.0, force_n: float = PAPER_GRIP_FORCE_N
    ) -> None:
        """Start moving to ``opening_mm`` (0..85 mm) at ``speed`` (0..1) with grip force
        ``force_n`` (20..235 N); returns at once. Raises :class:`DeviceConfigError` for values
        out of range, :class:`DeviceFault` while faulted or not activated (code 0x07)."""
        check_move_args(self.name, opening_mm, speed, force_n)
        target = float(opening_mm)
        with self._lock:
            self._require_open()
            now = time.monotonic_ns()
            if self._fault:
                raise self._fault_error(self._fault)
            if not self._is_activated(now):
                self._fault = 0x07
                self._state = DeviceState.FAULT
                raise self._fault_error(0x07)
            start = float(self._motion.at(now)[0])
            v = self._speed_mm_s(float(speed))
            end = target
            contact_ns = None
            width = self._world.contact_width_mm(now)
            if width is not None and target < width <= start:
                end = width  # the object stops the fingers
            motion = Motion.linear([start], [end], v, now)
            if end != target:
                contact_ns = motion.end_ns
            self._motion = motion
            self._contact_ns = contact_ns
            self._requested = target
            self._force_req = float(force_n)
            self._speed = float(speed)
            self._world.set_finger_motion(motion, contact_ns=contact_ns)

    def slip(self) -> None:
        """Let a held object slip out (for tests of the held check): the fingers go on to
        the requested opening, as a Robotiq's do (``MOVING``, then ``AT_POSITION``), and the
        object falls back onto the table. Raises ``RuntimeError`` when nothing is held."""
        with self._lock:
            now = time.monotonic_ns()
            if self._contact_ns is None or now < self._contact_ns:
                raise RuntimeError("the simulated gripper holds no object")
            pos = float(self._motion.at(now)[0])
            self._motion = Motion.linear(
                [pos], [self._requested], self._speed_mm_s(self._speed), now
            )
            self._contact_ns = None
            self._world.set_finger_motion(self._motion, contact_ns=None)

    def stop(self) -> None:
        """Stop the fingers where they are (a grip already made is kept)."""
        with self._lock:
            self._require_open()
            self._freeze(time.monotonic_ns())

    # ------------------------------------------------------------------ status, faults
    def status(self) -> GripperStatus:
        """Decoded state now: position from the elapsed time of the current motion."""
        with self._lock:
            self._require_open()
            now = time.monotonic_ns()
            pos = float(self._motion.at(now)[0])
            activated = self._is_activated(now)
            moving = self._motion.moving(now)
            contact = self._contact_ns is not None and now >= self._contact_ns
            force = 0.0
            if contact:
                obj = ObjectDetection.CONTACT_CLOSING
                ramp = min(1.0, (now - self._contact_ns) * self._time_scale / (_FORCE_RAMP_S * 1e9))
                force = self._force_req * ramp
                moving = False
            elif moving:
                obj = ObjectDetection.MOVING
            else:
                obj = ObjectDetection.AT_POSITION
            if moving:
                current = 120.0 + 150.0 * self._speed
            elif contact:
                current = 20.0 + 1.6 * force
            else:
                current = 0.0
            return GripperStatus(
                activated=activated,
                moving=moving,
                object=obj,
                position_mm=pos,
                requested_mm=self._requested,
                force_n=force,
                current_ma=current,
                fault=self._fault,
                fault_message=FAULT_MESSAGES.get(self._fault, "fault"),
                device_time_ns=now,
            )

    def _fault_error(self, code: int) -> DeviceFault:
        msg = FAULT_MESSAGES.get(code, f"fault 0x{code:02X}")
        hint = (
            "Activate the gripper first."
            if code in (0x05, 0x07)
            else "Clear the fault, then try again."
        )
        return DeviceFault(f"fault 0x{code:02X}: {msg}.", code=code, device=self.name, hint=hint)

    def inject_fault(self, code: int) -> None:
        """Make the gripper report Robotiq fault ``code`` (e.g. 0x08 over temperature,
        0x0E overcurrent). The fingers stop; 0x0A-0x0F also deactivate the gripper. Moves
        raise :class:`DeviceFault` until :meth:`clear_fault`."""
        code = int(code)
        if code not in FAULT_MESSAGES or code == 0:
            raise ValueError(f"unknown Robotiq fault code 0x{code:02X}")
        with self._lock:
            self._freeze(time.monotonic_ns())
            self._fault = code
            if code >= 0x0A:
                self._activated_at_ns = None
            if self._state is not DeviceState.CLOSED:
                self._state = DeviceState.FAULT

    def clear_fault(self) -> None:
        """Clear the fault; re-activates (blocking ``activation_s``) after a major fault or
        when the gripper is not activated."""
        with self._lock:
            self._require_open()
            self._fault = 0
            self._state = DeviceState.OPEN
            need_activation = not self._is_activated(time.monotonic_ns())
        if need_activation:
            self.activate()
