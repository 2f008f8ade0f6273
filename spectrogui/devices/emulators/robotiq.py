"""Robotiq 2F-85 emulator: Modbus RTU over TCP (pymodbus server) and the URCap text protocol.

:class:`GripperModel` is the gripper: activation routine, finger motion at the commanded
speed, contact with an object placed between the fingers, object detection (gOBJ), motor
current, faults and the 1 s no-communication watchdog. It is computed from elapsed time
whenever someone asks, so it needs no thread of its own.

:class:`RobotiqEmulator` serves that model

* as Modbus RTU frames over TCP (what UR's tool-communication forwarder, or a serial-to-TCP
  bridge, carries), using pymodbus's ``ModbusTcpServer`` with ``framer=FramerType.RTU`` and
  a ``SimDevice`` whose ``action`` hook computes the status registers on every read and
  applies every write of the command registers (pymodbus 3.16: the old datastore
  ``getValues``/``setValues`` hooks no longer fire, the ``SimDevice`` action does);
* optionally as the URCap's ASCII protocol (``SET POS n SPE n FOR n GTO 1`` -> ``ack``,
  ``GET POS`` -> ``POS n``) on a second TCP port.

A client on ``socket://127.0.0.1:<modbus_port>`` through ``pymodbus.client.ModbusSerialClient``
(pyserial's socket URL) speaks to it exactly as it would to a gripper on ``/dev/ttyUSB0``.

Run standalone::

    python -m spectrogui.devices.emulators.robotiq --host 127.0.0.1 --port 54321 \
        [--socket-port 63352] [--object-width 60] [--hardness 0.5]

It prints ``modbus-rtu-over-tcp HOST:PORT (device id 9)`` (and ``urcap-text HOST:PORT``) once
listening and runs until Ctrl+C or SIGTERM.
"""

from __future__ import annotations

import argparse
import asyncio
import math
import signal
import sys
import threading
import time
from dataclasses import dataclass, replace

from spectrogui.devices.robotiq.registers import (
    COMMAND_ADDRESS,
    FAULT_MESSAGES,
    MAJOR_FAULTS,
    REGISTER_COUNT,
    STATUS_ADDRESS,
    Command,
    Status,
    decode_command,
    encode_status,
)

__all__ = ["GripperModel", "EmulatorState", "RobotiqEmulator", "main"]

_EPS_MM = 1e-6

# The unit's physics, from the 2F-85 manual (kept here, not borrowed from the driver's
# conversions, so that the driver is checked against the manual rather than itself).
MAX_OPENING_MM = 85.0
MIN_SPEED_MM_S, MAX_SPEED_MM_S = 20.0, 150.0  # rSP 0..255
MIN_FORCE_N, MAX_FORCE_N = 20.0, 235.0  # rFR 0..255; 0 is the minimum force, not zero
#: gPO of a typical activated unit fully open / fully closed (each unit differs a little).
OPEN_COUNT, CLOSED_COUNT = 3, 230


def _force_n(rfr: int) -> float:
    return MIN_FORCE_N + (MAX_FORCE_N - MIN_FORCE_N) * rfr / 255.0


def _speed_mm_s(rsp: int) -> float:
    return MIN_SPEED_MM_S + (MAX_SPEED_MM_S - MIN_SPEED_MM_S) * rsp / 255.0


@dataclass(frozen=True)
class _Motion:
    """Linear finger motion from ``start_mm`` to ``end_mm`` at ``speed`` mm/s from ``t0`` s."""

    start_mm: float
    end_mm: float
    t0: float
    speed: float

    @classmethod
    def still(cls, mm: float, t: float = 0.0) -> _Motion:
        return cls(mm, mm, t, 0.0)

    @property
    def end_t(self) -> float:
        dist = abs(self.end_mm - self.start_mm)
        return self.t0 if dist == 0 or self.speed <= 0 else self.t0 + dist / self.speed

    def at(self, t: float) -> float:
        if t >= self.end_t:
            return self.end_mm
        travel = self.speed * max(0.0, t - self.t0)
        return self.start_mm + math.copysign(travel, self.end_mm - self.start_mm)

    def moving(self, t: float) -> bool:
        return t < self.end_t


@dataclass(frozen=True)
class EmulatorState:
    """A snapshot of the emulated gripper, for tests.

    ``position_mm``/``requested_mm`` are finger openings (0 closed .. 85 open); ``object`` is
    gOBJ (0 moving, 1 contact opening, 2 contact closing, 3 at position); ``fault`` is gFLT;
    ``requests`` counts Modbus requests heard; ``command`` the last command registers.
    """

    activated: bool
    activating: bool
    moving: bool
    position_mm: float
    requested_mm: float
    object: int
    fault: int
    fault_message: str
    current_ma: float
    command: Command
    object_width_mm: float | None
    requests: int
    silent: bool


class GripperModel:
    """The emulated 2F-85, driven by command registers and read as status registers.

    ``GripperModel(*, activation_s=0.5, comm_timeout_s=1.0, object_width_mm=None,
    hardness=1.0, initial_opening_mm=85.0, open_count=3, closed_count=230,
    clock=time.monotonic)``.

    * Positions: gPO runs linearly from ``open_count`` (85 mm) to ``closed_count`` (0 mm,
      fingertips touching), this unit's ends; a request beyond an end (rPR 0 or 255) stops
      at that end with gOBJ=3, as on a real 2F-85.
    * A rising edge of rACT clears any fault and starts activation: gSTA=1 for
      ``activation_s`` while the fingers travel to fully open, then gSTA=3. rACT=0 resets.
    * A motion starts on a rising edge of rGTO, or when rPR, rSP or rFR change while
      rGTO=1 (writing the same command again moves nothing). The fingers travel towards rPR
      at ``20 + 130 * rSP/255`` mm/s. Closing on the object stops at its width (less a
      little for soft objects: ``hardness`` 1 rigid .. 0 very soft, squeezed more at higher
      force) with gOBJ=2; opening inside a hollow object (``inside=True``) stops at its
      inner width with gOBJ=1; otherwise gOBJ=3 on arrival, 0 while moving. rGTO=0 stops
      the fingers where they are (a grip already made is kept).
    * Force: rFR 0..255 is 20..235 N. gCU (10 mA units): 120 + 150 * speed mA while moving,
      20 + 1.6 mA/N * force while holding, 0 at rest.
    * Faults: rGTO=1 without rACT -> 0x07; rGTO=1 while activating -> 0x05 (the move runs
      once activation completes); :meth:`inject_fault` sets any code (0x08 and up stop the
      fingers; 0x0A-0x0F also deactivate); rATR=1 runs the automatic release (0x0B, then
      0x0F). Major faults (0x0A-0x0F) block motion until a rising edge of rACT. The minor
      ones need no reset (the manual only asks a reset for the major faults; how a minor
      one ends it leaves open, so this model keeps each until a sign the cause is gone):
      0x08 until :meth:`cool_down`, 0x09 until the master writes a command again; 0x05 /
      0x07 on an activated gripper clear at the next command.
    * Watchdog: once it has heard a first request, a gap of more than ``comm_timeout_s``
      between two requests sets 0x09 (``None`` disables it).

    Thread-safe: the servers call it from their event loop, tests from their own thread.
    """

    def __init__(
        self,
        *,
        activation_s: float = 0.5,
        comm_timeout_s: float | None = 1.0,
        object_width_mm: float | None = None,
        hardness: float = 1.0,
        initial_opening_mm: float = MAX_OPENING_MM,
        open_count: int = OPEN_COUNT,
        closed_count: int = CLOSED_COUNT,
        clock=time.monotonic,
    ) -> None:
        if not 0 <= open_count < closed_count <= 255:
            raise ValueError(
                f"need 0 <= open_count < closed_count <= 255, got {open_count}, {closed_count}"
            )
        self.open_count, self.closed_count = int(open_count), int(closed_count)
        if activation_s < 0:
            raise ValueError(f"activation_s must be >= 0, got {activation_s!r}")
        if comm_timeout_s is not None and comm_timeout_s <= 0:
            raise ValueError(f"comm_timeout_s must be > 0 or None, got {comm_timeout_s!r}")
        if not 0.0 <= initial_opening_mm <= MAX_OPENING_MM:
            raise ValueError(
                f"initial_opening_mm must be 0-{MAX_OPENING_MM:g}, got {initial_opening_mm!r}"
            )
        self.activation_s = float(activation_s)
        self.comm_timeout_s = comm_timeout_s
        self._clock = clock
        #: The model's clock (seconds, monotonic); the servers stamp requests with it.
        self.clock = clock
        self._lock = threading.RLock()
        now = clock()
        self._cmd = Command()
        self._act_done: float | None = None  # activation completes at this time
        self._pending_move = False  # rGTO arrived while activating
        self._release = False  # automatic release running
        self._fault = 0
        self._motion = _Motion.still(float(initial_opening_mm), now)
        self._contact = 0  # gOBJ the current motion ends with if it stops short (1 or 2)
        self._force_n = 0.0
        self._speed = 0.0
        self._last_request: float | None = None
        self._requests = 0
        self._silent = False
        self._hot = False  # over temperature (0x08) until cool_down()
        self._object_width: float | None = None
        self._hardness = 1.0
        self._inside = False
        self.place_object(object_width_mm, hardness)

    # ------------------------------------------------------------------ this unit's counts
    def _count(self, mm: float) -> int:
        """gPO for an opening of ``mm``."""
        span = self.closed_count - self.open_count
        return int(round(self.closed_count - mm / MAX_OPENING_MM * span))

    def _target_mm(self, rpr: int) -> float:
        """Where a request rPR takes the fingers (clamped to the unit's ends)."""
        span = self.closed_count - self.open_count
        count = min(self.closed_count, max(self.open_count, rpr))
        return (self.closed_count - count) / span * MAX_OPENING_MM

    # ------------------------------------------------------------------ scene, faults
    def place_object(
        self, width_mm: float | None, hardness: float = 1.0, *, inside: bool = False
    ) -> None:
        """Put an object of ``width_mm`` between the fingers (None removes it).

        ``hardness`` 0..1 (1 rigid). ``inside=True`` means the fingers sit inside a hollow
        object of that inner width (opening stops at it). Takes effect on the next motion.
        """
        if width_mm is not None and not 0.0 < float(width_mm) < MAX_OPENING_MM:
            raise ValueError(
                f"object width must be between 0 and {MAX_OPENING_MM:g} mm, got {width_mm!r}"
            )
        if not 0.0 <= float(hardness) <= 1.0:
            raise ValueError(f"hardness must be from 0 (soft) to 1 (rigid), got {hardness!r}")
        with self._lock:
            self._object_width = None if width_mm is None else float(width_mm)
            self._hardness = float(hardness)
            self._inside = bool(inside)

    def slip(self, now: float | None = None) -> None:
        """The held object slips out and is gone: the fingers go on to the requested
        position (gOBJ 0 while they move, then 3), as a real 2F-85's do. Raises
        ``RuntimeError`` when nothing is gripped."""
        with self._lock:
            now = self._clock() if now is None else now
            self._advance(now)
            if self._contact == 0 or self._motion.moving(now):
                raise RuntimeError("the emulated gripper holds no object")
            pos = self._motion.at(now)
            self._object_width = None
            self._motion = _Motion(
                pos, self._target_mm(self._cmd.rPR), now, _speed_mm_s(self._cmd.rSP)
            )
            self._contact = 0

    def inject_fault(self, code: int) -> None:
        """Report gFLT ``code`` (1..15) from now on; 0x08 and up stop the fingers, 0x0A-0x0F
        also deactivate the gripper. Cleared by a rising edge of rACT or :meth:`clear`."""
        code = int(code)
        if not 0 < code <= 0x0F:
            raise ValueError(f"fault code must be 0x01-0x0F, got 0x{code:02X}")
        with self._lock:
            now = self._clock()
            self._advance(now)
            if code >= 0x08:
                self._stop(now)
            if code in MAJOR_FAULTS:
                self._act_done = None
                self._pending_move = False
            self._hot = code == 0x08
            self._fault = code

    def cool_down(self) -> None:
        """The over-temperature condition ends: fault 0x08 clears by itself."""
        with self._lock:
            self._hot = False
            if self._fault == 0x08:
                self._fault = 0

    def clear(self) -> None:
        """Clear any fault and re-arm the watchdog from the next request (test helper; does
        not re-activate a gripper a major fault deactivated)."""
        with self._lock:
            self._fault = 0
            self._hot = False
            self._release = False
            self._last_request = None

    def set_silent(self, silent: bool) -> None:
        """Only recorded here (for :attr:`state`); the servers stop answering."""
        with self._lock:
            self._silent = bool(silent)

    # ------------------------------------------------------------------ protocol side
    def note_request(self, now: float | None = None) -> None:
        """A request arrived: runs the no-communication watchdog, counts the request."""
        with self._lock:
            now = self._clock() if now is None else now
            last, self._last_request = self._last_request, now
            self._requests += 1
            if (
                self.comm_timeout_s is not None
                and last is not None
                and now - last > self.comm_timeout_s
                and self._fault == 0
            ):
                self._fault = 0x09

    @property
    def command(self) -> Command:
        """The command registers as last written."""
        with self._lock:
            return self._cmd

    def write_command(self, cmd: Command, now: float | None = None) -> None:
        """Apply a write of the command registers (the whole block, decoded)."""
        with self._lock:
            now = self._clock() if now is None else now
            self._advance(now)
            old, self._cmd = self._cmd, cmd
            if not cmd.rACT:
                if old.rACT:  # reset
                    self._stop(now)
                    self._act_done = None
                    self._pending_move = False
                    self._release = False
                if cmd.rGTO and self._fault == 0:
                    self._fault = 0x07
                return
            if not old.rACT:  # rising edge: clear faults, run the activation routine
                self._fault = 0x08 if self._hot else 0
                self._release = False
                pos = self._motion.at(now)
                if self.activation_s > 0 and pos < MAX_OPENING_MM:
                    self._motion = _Motion(
                        pos, MAX_OPENING_MM, now, (MAX_OPENING_MM - pos) / self.activation_s
                    )
                else:
                    self._motion = _Motion.still(MAX_OPENING_MM, now)
                self._contact = 0
                self._speed = 0.5
                self._act_done = now + self.activation_s
                self._pending_move = cmd.rGTO
                if cmd.rGTO and self.activation_s > 0:
                    self._fault = 0x05
                self._advance(now)
                return
            if cmd.rATR and not old.rATR and self._fault not in MAJOR_FAULTS:
                self._start_release(now, cmd)
                return
            if self._release or self._fault in MAJOR_FAULTS or self._fault == 0x08:
                return
            if not self._activated(now):
                if cmd.rGTO:
                    if self._act_done is None:
                        self._fault = 0x07
                    else:
                        self._pending_move = True
                        self._fault = 0x05
                return
            if self._fault in (0x05, 0x07, 0x09):
                self._fault = 0  # the master is heard again / a new, valid command
            if not cmd.rGTO:
                self._stop(now)
            elif not old.rGTO or (cmd.rPR, cmd.rSP, cmd.rFR) != (old.rPR, old.rSP, old.rFR):
                self._start_move(now, cmd)

    def read_status(self, now: float | None = None) -> Status:
        """The status registers now, decoded."""
        with self._lock:
            now = self._clock() if now is None else now
            self._advance(now)
            pos = self._motion.at(now)
            moving = self._motion.moving(now)
            if self._activated(now):
                sta = 3
            elif self._act_done is not None:
                sta = 1
            else:
                sta = 0
            holding = not moving and self._contact != 0
            obj = 0 if moving else (self._contact if holding else 3)
            if moving:
                current = 120.0 + 150.0 * self._speed
            elif holding and self._cmd.rGTO:
                current = 20.0 + 1.6 * self._force_n
            else:
                current = 0.0
            return Status(
                gACT=self._cmd.rACT,
                gGTO=self._cmd.rGTO,
                gSTA=sta,
                gOBJ=obj,
                gFLT=self._fault,
                gPR=self._cmd.rPR,
                gPO=self._count(pos),
                gCU=min(255, int(round(current / 10.0))),
            )

    @property
    def state(self) -> EmulatorState:
        """A snapshot for tests (does not count as communication)."""
        with self._lock:
            now = self._clock()
            st = self.read_status(now)
            return EmulatorState(
                activated=st.gSTA == 3,
                activating=st.gSTA == 1,
                moving=self._motion.moving(now),
                position_mm=self._motion.at(now),
                requested_mm=self._target_mm(self._cmd.rPR),
                object=st.gOBJ,
                fault=st.gFLT,
                fault_message=FAULT_MESSAGES.get(st.gFLT, ""),
                current_ma=st.gCU * 10.0,
                command=self._cmd,
                object_width_mm=self._object_width,
                requests=self._requests,
                silent=self._silent,
            )

    # ------------------------------------------------------------------ internals (lock held)
    def _activated(self, now: float) -> bool:
        return self._act_done is not None and now >= self._act_done

    def _advance(self, now: float) -> None:
        """Run what happened on its own since the last call: end of activation (and the
        move that waited for it), end of the automatic release."""
        if self._act_done is not None and now >= self._act_done and self._pending_move:
            self._pending_move = False  # the delayed action (fault 0x05) runs now
            if self._fault == 0x05:
                self._fault = 0
            if self._cmd.rGTO and self._fault < 0x07:
                self._start_move(self._act_done, self._cmd)
        if self._release and not self._motion.moving(now):
            self._release = False
            self._fault = 0x0F

    def _stop_point_mm(self) -> float | None:
        """Where the object stops the fingers at the commanded force (None: no object)."""
        if self._object_width is None:
            return None
        width = self._object_width
        squeeze = (
            (1.0 - self._hardness)
            * min(0.15 * width, 6.0)
            * (0.25 + 0.75 * (self._force_n - MIN_FORCE_N) / (MAX_FORCE_N - MIN_FORCE_N))
        )
        return width + squeeze if self._inside else width - squeeze

    def _start_move(self, t: float, cmd: Command) -> None:
        pos = self._motion.at(t)
        target = self._target_mm(cmd.rPR)
        self._force_n = _force_n(cmd.rFR)
        self._speed = cmd.rSP / 255.0
        end, contact = target, 0
        stop = self._stop_point_mm()
        if stop is not None:
            if not self._inside and target < stop <= pos + _EPS_MM:
                end, contact = stop, 2
            elif self._inside and pos - _EPS_MM <= stop < target:
                end, contact = stop, 1
        self._motion = _Motion(pos, end, t, _speed_mm_s(cmd.rSP))
        self._contact = contact

    def _stop(self, t: float) -> None:
        pos = self._motion.at(t)
        if self._motion.moving(t):
            self._contact = 0  # stopped before reaching the object: no grip
        self._motion = _Motion.still(pos, t)

    def _start_release(self, t: float, cmd: Command) -> None:
        pos = self._motion.at(t)
        end = MAX_OPENING_MM if cmd.rARD else 0.0
        self._motion = _Motion(pos, end, t, MIN_SPEED_MM_S)
        self._contact = 0
        self._speed = 0.0
        self._release = True
        self._fault = 0x0B


class RobotiqEmulator:
    """The gripper model served over loopback (or any address) from a thread it owns.

    ``RobotiqEmulator(host="127.0.0.1", modbus_port=0, socket_port=None, *, device_id=9,
    object_width_mm=None, hardness=1.0, activation_s=0.5, comm_timeout_s=1.0,
    initial_opening_mm=85.0, open_count=3, closed_count=230, fc04=True)``.
    ``open_count``/``closed_count``: this unit's gPO at its ends (see :class:`GripperModel`).
    ``fc04=False``: a gripper of the 2016 manual, which lists FC03/06/16/23 only: FC04
    requests get no answer. Port 0 picks a free port (read :attr:`modbus_port` /
    :attr:`socket_port` after :meth:`start`); ``socket_port=None`` does not serve the URCap
    text protocol, ``modbus_port=None`` does not serve Modbus. Use as a context manager or
    call :meth:`start` / :meth:`stop` (a stopped emulator can be started again; the gripper
    model keeps its state). Only Modbus requests feed the 1 s watchdog: behind the URCap
    the URCap itself polls the gripper, so text-protocol clients never trip it.
    """

    def __init__(
        self,
        host: str = "127.0.0.1",
        modbus_port: int | None = 0,
        socket_port: int | None = None,
        *,
        device_id: int = 9,
        object_width_mm: float | None = None,
        hardness: float = 1.0,
        activation_s: float = 0.5,
        comm_timeout_s: float | None = 1.0,
        initial_opening_mm: float = MAX_OPENING_MM,
        open_count: int = OPEN_COUNT,
        closed_count: int = CLOSED_COUNT,
        fc04: bool = True,
    ) -> None:
        if not 1 <= int(device_id) <= 247:
            raise ValueError(f"device id must be 1-247, got {device_id!r}")
        if modbus_port is None and socket_port is None:
            raise ValueError("serve at least one protocol: give modbus_port or socket_port")
        self.host = host
        self.device_id = int(device_id)
        self._want_modbus_port = modbus_port
        self._want_socket_port = socket_port
        self.model = GripperModel(
            activation_s=activation_s,
            comm_timeout_s=comm_timeout_s,
            object_width_mm=object_width_mm,
            hardness=hardness,
            initial_opening_mm=initial_opening_mm,
            open_count=open_count,
            closed_count=closed_count,
        )
        self.fc04 = bool(fc04)
        self._estop = False
        self.modbus_port: int | None = None
        self.socket_port: int | None = None
        self._silent = False
        self._deaf = False
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread: threading.Thread | None = None
        self._modbus_server = None
        self._text_server: asyncio.AbstractServer | None = None
        self._text_writers: set[asyncio.StreamWriter] = set()

    # ------------------------------------------------------------------ life cycle
    def start(self, timeout_s: float = 5.0) -> RobotiqEmulator:
        """Start serving; returns once listening. Raises ``OSError`` if a port is taken."""
        if self._thread is not None:
            return self
        ready = threading.Event()
        failure: list[BaseException] = []
        loop = asyncio.new_event_loop()

        def run() -> None:
            asyncio.set_event_loop(loop)
            try:
                loop.run_until_complete(self._listen())
            except BaseException as err:  # reported to start() below
                failure.append(err)
                ready.set()
                loop.close()
                return
            ready.set()
            try:
                loop.run_forever()
            finally:
                loop.close()

        self._loop = loop
        self._thread = threading.Thread(target=run, name="robotiq-emulator", daemon=True)
        self._thread.start()
        if not ready.wait(timeout_s):
            raise TimeoutError(f"Robotiq emulator did not start within {timeout_s:g} s")
        if failure:
            self._thread.join(1.0)
            self._thread = None
            self._loop = None
            err = failure[0]
            raise OSError(f"Robotiq emulator cannot listen on {self.host}: {err}") from err
        return self

    async def _listen(self) -> None:
        from pymodbus import FramerType
        from pymodbus.server import ModbusTcpServer
        from pymodbus.simulator import DataType, SimData, SimDevice

        if self._want_modbus_port is not None:
            device = SimDevice(
                id=self.device_id,
                simdata=[
                    SimData(COMMAND_ADDRESS, count=REGISTER_COUNT, datatype=DataType.REGISTERS),
                    SimData(
                        STATUS_ADDRESS,
                        count=REGISTER_COUNT,
                        datatype=DataType.REGISTERS,
                        readonly=True,
                    ),
                ],
                action=self._modbus_action,
            )
            server = ModbusTcpServer(
                device,
                framer=FramerType.RTU,
                address=(self.host, int(self._want_modbus_port)),
                trace_packet=self._trace_packet,
            )
            await server.serve_forever(background=True)
            self._modbus_server = server
            self.modbus_port = int(server.transport.sockets[0].getsockname()[1])
        if self._want_socket_port is not None:
            self._text_server = await asyncio.start_server(
                self._serve_text, self.host, int(self._want_socket_port)
            )
            self.socket_port = int(self._text_server.sockets[0].getsockname()[1])

    def stop(self, timeout_s: float = 5.0) -> None:
        """Stop serving, drop the connections and end the thread. Safe to call twice."""
        thread, loop = self._thread, self._loop
        if thread is None or loop is None:
            return
        try:
            asyncio.run_coroutine_threadsafe(self._shutdown(), loop).result(timeout_s)
        except Exception:  # noqa: BLE001 - stopping must not fail; the loop is stopped below
            pass
        loop.call_soon_threadsafe(loop.stop)
        thread.join(timeout_s)
        self._thread = None
        self._loop = None

    async def _shutdown(self) -> None:
        if self._modbus_server is not None:
            await self._modbus_server.shutdown()
            self._modbus_server = None
        if self._text_server is not None:
            self._text_server.close()
            for writer in list(self._text_writers):
                writer.close()
            self._text_server = None
        await asyncio.sleep(0)

    def __enter__(self) -> RobotiqEmulator:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    # ------------------------------------------------------------------ test controls
    def place_object(
        self, width_mm: float | None, hardness: float = 1.0, *, inside: bool = False
    ) -> None:
        """See :meth:`GripperModel.place_object`."""
        self.model.place_object(width_mm, hardness, inside=inside)

    def slip(self) -> None:
        """See :meth:`GripperModel.slip`."""
        self.model.slip()

    def inject_fault(self, code: int) -> None:
        """See :meth:`GripperModel.inject_fault`."""
        self.model.inject_fault(code)

    def cool_down(self) -> None:
        """See :meth:`GripperModel.cool_down`."""
        self.model.cool_down()

    def set_emergency_stop(self, on: bool) -> None:
        """The robot's e-stop: the URCap answers every GET with ``VAR ?`` meanwhile."""
        self._estop = bool(on)

    def clear(self) -> None:
        """Clear faults and silence (see :meth:`GripperModel.clear`)."""
        self.set_silent(False)
        self.model.clear()

    def set_silent(self, silent: bool, *, deaf: bool = False) -> None:
        """Stop answering (``silent``), like a gripper whose reply line is broken. With
        ``deaf=True`` requests are not even heard (a cut cable): writes are lost and the
        watchdog raises 0x09 once the link returns after more than 1 s."""
        self._silent = bool(silent)
        self._deaf = bool(silent and deaf)
        self.model.set_silent(silent)

    @property
    def state(self) -> EmulatorState:
        """Snapshot of the emulated gripper (see :class:`EmulatorState`)."""
        return self.model.state

    # ------------------------------------------------------------------ Modbus side
    def _trace_packet(self, sending: bool, data: bytes) -> bytes:
        # An empty reply frame is simply not written: the client waits and times out.
        if sending and self._silent:
            return b""
        if sending and not self.fc04 and len(data) > 1 and data[1] & 0x7F == 0x04:
            return b""  # no FC04 on this gripper: no answer at all
        return data

    async def _modbus_action(
        self,
        function_code: int,
        start_address: int,
        address: int,
        count: int,
        registers: list[int],
        set_values,
    ) -> None:
        """pymodbus SimDevice hook, called on every request before it is served."""
        if self._deaf:
            if set_values:  # keep the registers as they are: the write never arrived
                off = address - start_address
                set_values[:] = registers[off : off + len(set_values)]
            return None
        now = self.model.clock()
        self.model.note_request(now)
        cmd_off = COMMAND_ADDRESS - start_address
        if set_values:
            block = list(registers[cmd_off : cmd_off + REGISTER_COUNT])
            off = address - COMMAND_ADDRESS
            block[off : off + len(set_values)] = [int(v) for v in set_values]
            self.model.write_command(decode_command(block), now)
        elif address < STATUS_ADDRESS + REGISTER_COUNT and address + count > STATUS_ADDRESS:
            st_off = STATUS_ADDRESS - start_address
            registers[st_off : st_off + REGISTER_COUNT] = encode_status(self.model.read_status(now))
        return None

    # ------------------------------------------------------------------ URCap text side
    _SET_FIELDS = {
        "ACT": "rACT",
        "GTO": "rGTO",
        "ATR": "rATR",
        "ARD": "rARD",
        "POS": "rPR",
        "SPE": "rSP",
        "FOR": "rFR",
    }

    def _text_reply(self, line: str) -> bytes:
        words = line.split()
        if len(words) >= 3 and words[0].upper() == "SET" and len(words) % 2 == 1:
            changes = {}
            for name, value in zip(words[1::2], words[2::2]):
                name = name.upper()
                if name == "SID":
                    continue
                if name not in self._SET_FIELDS or not value.isdigit() or int(value) > 255:
                    return b"?"
                field = self._SET_FIELDS[name]
                changes[field] = (
                    bool(int(value)) if field in ("rACT", "rGTO", "rATR", "rARD") else int(value)
                )
            self.model.write_command(replace(self.model.command, **changes))
            return b"ack"
        if len(words) == 2 and words[0].upper() == "GET":
            name = words[1].upper()
            if self._estop:
                return f"{name} ?\n".encode()  # what the URCap answers during an e-stop
            st = self.model.read_status()
            cmd = self.model.command
            values = {
                "ACT": int(st.gACT),
                "GTO": int(st.gGTO),
                "STA": st.gSTA,
                "OBJ": st.gOBJ,
                "FLT": st.gFLT,
                "POS": st.gPO,
                "PRE": st.gPR,
                "SPE": cmd.rSP,
                "FOR": cmd.rFR,
                "ATR": int(cmd.rATR),
                "ARD": int(cmd.rARD),
                "CUR": st.gCU,
            }
            if name in values:
                return f"{name} {values[name]}\n".encode()
        return b"?"

    async def _serve_text(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        self._text_writers.add(writer)
        try:
            while True:
                line = await reader.readline()
                if not line:
                    break
                if self._silent:
                    continue
                writer.write(self._text_reply(line.decode("ascii", "replace")))
                await writer.drain()
        except (ConnectionError, OSError):
            pass
        finally:
            self._text_writers.discard(writer)
            writer.close()


# --------------------------------------------------------------------------- command line
def main(argv: list[str] | None = None) -> int:
    """Command line: serve the emulator until Ctrl+C or SIGTERM; returns the exit status."""
    parser = argparse.ArgumentParser(
        prog="python -m spectrogui.devices.emulators.robotiq",
        description="Robotiq 2F-85 emulator: Modbus RTU over TCP and the URCap text protocol.",
    )
    parser.add_argument("--host", default="127.0.0.1", help="address to listen on")
    parser.add_argument(
        "--port",
        type=int,
        default=0,
        help="Modbus RTU-over-TCP port (0 = any free port; UR uses 54321)",
    )
    parser.add_argument(
        "--socket-port",
        type=int,
        default=None,
        help="also serve the URCap text protocol on this port (URCap: 63352)",
    )
    parser.add_argument("--device-id", type=int, default=9, help="Modbus device id")
    parser.add_argument(
        "--object-width",
        type=float,
        default=None,
        metavar="MM",
        help="place an object this wide between the fingers",
    )
    parser.add_argument(
        "--hardness", type=float, default=1.0, help="object hardness, 0 soft .. 1 rigid"
    )
    parser.add_argument(
        "--activation-s",
        type=float,
        default=0.5,
        help="duration of the activation routine in seconds",
    )
    parser.add_argument(
        "--comm-timeout",
        type=float,
        default=1.0,
        help="no-communication fault after this many seconds (0 = never)",
    )
    args = parser.parse_args(argv)
    try:
        emulator = RobotiqEmulator(
            args.host,
            args.port,
            args.socket_port,
            device_id=args.device_id,
            object_width_mm=args.object_width,
            hardness=args.hardness,
            activation_s=args.activation_s,
            comm_timeout_s=args.comm_timeout or None,
        )
        emulator.start()
    except (ValueError, OSError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    done = threading.Event()

    def on_signal(signum, frame) -> None:
        done.set()

    previous = signal.signal(signal.SIGTERM, on_signal)
    try:
        print(
            f"modbus-rtu-over-tcp {args.host}:{emulator.modbus_port} "
            f"(device id {emulator.device_id})",
            flush=True,
        )
        if emulator.socket_port is not None:
            print(f"urcap-text {args.host}:{emulator.socket_port}", flush=True)
        while not done.wait(0.2):
            pass
    except KeyboardInterrupt:
        pass
    finally:
        signal.signal(signal.SIGTERM, previous)
        emulator.stop()
    print("Robotiq emulator stopped.", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
