"""A UR e-Series controller emulator that the real ``ur_rtde`` client connects to.

What it serves on one host address (``127.0.0.x`` so that tests run several in parallel;
the client's ports are fixed):

* **29999 dashboard server**: greeting line, ``PolyscopeVersion`` (5.15), ``is in remote
  control``, ``get serial number``, ``robotmode``, ``safetystatus``, ``safetymode``,
  ``programState``, ``running``, ``stop``, ``unlock protective stop``, ``close safety
  popup``, ``get robot model``, ``quit``; anything else gets "could not understand".
* **30004 RTDE** (protocol version 2): ``V`` version, ``v`` controller version, ``O``
  output recipes (any variable of the table below; others answer ``NOT_FOUND``), ``I``
  input recipes, ``S``/``P`` start and pause, ``U`` data packages both ways.
* **30001-30003 script sinks**: whatever a client sends is dropped; receiving anything on
  them counts as "a program was sent" and starts the emulated control script.

The control script ur_rtde uploads is not interpreted; its register protocol is emulated:
``output_int_register_0`` is 1 when ready for a command, 0 while a blocking command runs and
2 when done (until the client writes command 0); ``input_int_register_0`` carries the
command id (1 moveJ, 3 moveL, 33 stopL, 34 stopJ, 35 set watchdog, 255 stop script; other
ids are acknowledged without effect), ``input_double_register_0..7`` its arguments and
``input_int_register_1`` the asynchronous flag; ``output_int_register_2`` is the async
operation status word (bit 15 running, bits 0-14 progress, bits 24-30 operation id).

Motion: moveL interpolates the pose linearly in Cartesian space (position and the
axis-angle vector, component-wise) with a trapezoidal speed profile at the commanded speed
and acceleration; a move that is only a rotation uses the speed as rad/s. moveJ interpolates
joints linearly (leading axis at the commanded speed) and the pose follows from them.
Joints are the simulated arm's :func:`~spectrogui.devices.sim.arm.fake_joints` of the pose.
stopL/stopJ decelerate along the path at the given deceleration. The watchdog (armed by
``setWatchdog(hz)``): when ``input_int_register_0`` goes unwritten for longer than 1/hz
(the client's ``kickWatchdog`` writes it), the program stops and the arm brakes, as a
controller's ``rtde_set_watchdog(..., "stop")`` does.

Fault injection through a **line-based control port** (default 29998 on the same host,
one command per line, one reply line each): ``protective_stop``, ``emergency_stop``,
``clear`` (releases both), ``drop [seconds]`` (closes every client connection and refuses
new ones for ``seconds``, default 2), ``mute [seconds]`` (sends no RTDE data and accepts no
connection for ``seconds`` while keeping the open ones: a silent link), ``remote on|off`` (what ``is in remote control``
answers), ``state`` (a JSON line: pose, moving, counters), ``ping``. A protective stop halts
the arm at once and stops the control script, as on a real controller: the client must
release the stop (dashboard ``unlock protective stop``) and send the script again.

Run standalone: ``python -m spectrogui.devices.emulators.rtde --host 127.0.0.2`` prints
``RTDE emulator ready on 127.0.0.2`` once listening and runs until Ctrl+C or SIGTERM.
"""

from __future__ import annotations

import argparse
import json
import math
import signal
import socket
import struct
import sys
import threading
import time

import numpy as np

from spectrogui.devices.emulators.rtde_motion import Motion as _Motion
from spectrogui.devices.emulators.rtde_motion import Profile as _Profile
from spectrogui.devices.emulators.rtde_motion import fake_pose
from spectrogui.devices.emulators.rtde_motion import path_length as _path_length

__all__ = ["CONTROL_PORT", "DASHBOARD_PORT", "RTDE_PORT", "RTDEEmulator", "fake_pose", "main"]

RTDE_PORT = 30004
DASHBOARD_PORT = 29999
SCRIPT_PORTS = (30001, 30002, 30003)
CONTROL_PORT = 29998
CONTROLLER_VERSION = (5, 15, 0, 12345)
POLYSCOPE_VERSION = "URSoftware 5.15.0.12345 (Oct 02 2023)"
SERIAL_NUMBER = "20235300042"

# RTDE message types
_V, _v, _M, _U, _O, _I, _S, _P = (ord(c) for c in "VvMUOISP")

# Command ids of ur_rtde's control script (rtde.h RobotCommand::Type)
CMD_NONE, CMD_MOVEJ, CMD_MOVEL, CMD_STOPL, CMD_STOPJ, CMD_STOP_SCRIPT = 0, 1, 3, 33, 34, 255
CMD_SET_WATCHDOG = 35  # rtde_set_watchdog on input_int_register_0, action "stop"
READY, BUSY, DONE = 1, 0, 2

# Robot/safety constants (RTDE guide)
ROBOT_MODE_RUNNING = 7
SAFETY_NORMAL, SAFETY_PROTECTIVE, SAFETY_ROBOT_ESTOP = 1, 3, 7
RUNTIME_STOPPED, RUNTIME_PLAYING = 1, 2

_FMT = {
    "DOUBLE": "d",
    "UINT64": "Q",
    "UINT32": "I",
    "INT32": "i",
    "VECTOR6D": "6d",
    "VECTOR3D": "3d",
    "VECTOR6INT32": "6i",
    "VECTOR6UINT32": "6I",
    "BOOL": "?",
    "UINT8": "B",
}

_OUTPUT_TYPES = {
    "timestamp": "DOUBLE",
    "target_q": "VECTOR6D",
    "target_qd": "VECTOR6D",
    "target_qdd": "VECTOR6D",
    "target_current": "VECTOR6D",
    "target_moment": "VECTOR6D",
    "actual_q": "VECTOR6D",
    "actual_qd": "VECTOR6D",
    "actual_current": "VECTOR6D",
    "actual_current_window": "VECTOR6D",
    "joint_control_output": "VECTOR6D",
    "actual_TCP_pose": "VECTOR6D",
    "actual_TCP_speed": "VECTOR6D",
    "actual_TCP_force": "VECTOR6D",
    "target_TCP_pose": "VECTOR6D",
    "target_TCP_speed": "VECTOR6D",
    "actual_digital_input_bits": "UINT64",
    "joint_temperatures": "VECTOR6D",
    "actual_execution_time": "DOUBLE",
    "robot_mode": "INT32",
    "joint_mode": "VECTOR6INT32",
    "safety_mode": "INT32",
    "safety_status": "INT32",
    "actual_tool_accelerometer": "VECTOR3D",
    "speed_scaling": "DOUBLE",
    "target_speed_fraction": "DOUBLE",
    "actual_momentum": "DOUBLE",
    "actual_main_voltage": "DOUBLE",
    "actual_robot_voltage": "DOUBLE",
    "actual_robot_current": "DOUBLE",
    "actual_joint_voltage": "VECTOR6D",
    "actual_digital_output_bits": "UINT64",
    "runtime_state": "UINT32",
    "elbow_position": "VECTOR3D",
    "elbow_velocity": "VECTOR3D",
    "robot_status_bits": "UINT32",
    "safety_status_bits": "UINT32",
    "analog_io_types": "UINT32",
    "standard_analog_input0": "DOUBLE",
    "standard_analog_input1": "DOUBLE",
    "standard_analog_output0": "DOUBLE",
    "standard_analog_output1": "DOUBLE",
    "io_current": "DOUBLE",
    "tool_mode": "UINT32",
    "tool_analog_input_types": "UINT32",
    "tool_analog_input0": "DOUBLE",
    "tool_analog_input1": "DOUBLE",
    "tool_output_voltage": "INT32",
    "tool_output_current": "DOUBLE",
    "tool_temperature": "DOUBLE",
    "tcp_force_scalar": "DOUBLE",
    "output_bit_registers0_to_31": "UINT32",
    "output_bit_registers32_to_63": "UINT32",
    "input_bit_registers0_to_31": "UINT32",
    "input_bit_registers32_to_63": "UINT32",
    "ft_raw_wrench": "VECTOR6D",
    "payload": "DOUBLE",
    "payload_cog": "VECTOR3D",
    "payload_inertia": "VECTOR6D",
    "script_control_line": "UINT32",
    "actual_current_as_torque": "VECTOR6D",
    "target_speed_fraction_limit": "DOUBLE",
}
for _i in range(48):
    _OUTPUT_TYPES[f"output_int_register_{_i}"] = "INT32"
    _OUTPUT_TYPES[f"output_double_register_{_i}"] = "DOUBLE"
    _OUTPUT_TYPES[f"input_int_register_{_i}"] = "INT32"
    _OUTPUT_TYPES[f"input_double_register_{_i}"] = "DOUBLE"

_INPUT_TYPES = {
    "speed_slider_mask": "UINT32",
    "speed_slider_fraction": "DOUBLE",
    "standard_digital_output_mask": "UINT8",
    "standard_digital_output": "UINT8",
    "configurable_digital_output_mask": "UINT8",
    "configurable_digital_output": "UINT8",
    "tool_digital_output_mask": "UINT8",
    "tool_digital_output": "UINT8",
    "standard_analog_output_mask": "UINT8",
    "standard_analog_output_type": "UINT8",
    "standard_analog_output_0": "DOUBLE",
    "standard_analog_output_1": "DOUBLE",
    "input_bit_registers0_to_31": "UINT32",
    "input_bit_registers32_to_63": "UINT32",
    "external_force_torque": "VECTOR6D",
}
for _i in range(48):
    _INPUT_TYPES[f"input_int_register_{_i}"] = "INT32"
    _INPUT_TYPES[f"input_double_register_{_i}"] = "DOUBLE"


class _Robot:
    """The emulated controller state and control-script register protocol."""

    def __init__(self, initial_pose) -> None:
        self.lock = threading.RLock()
        pose = np.array(initial_pose, dtype=np.float64)
        self.motion = _Motion("pose", pose, pose, _Profile(0, 0, 1, 1, 1), time.monotonic())
        self.t_start = time.monotonic()
        self.out_int = [0] * 48
        self.out_double = [0.0] * 48
        self.in_int = [0] * 48
        self.in_double = [0.0] * 48
        self.script_running = False
        self.protective = False
        self.estop = False
        self.remote = True
        self.op_id = 0
        self.async_change = 0
        self.async_running = False
        self.async_motion: _Motion | None = None
        self.sync_done_at_end: _Motion | None = None
        self.moves_started = 0
        self.commands: list[int] = []
        self.scripts_received = 0
        self.watchdog_hz: float | None = None  # armed by the client's setWatchdog
        self.watchdog_seen = 0.0  # last update of input_int_register_0 (monotonic s)
        self.watchdog_trips = 0

    # -- motion ---------------------------------------------------------------------
    def sample(self, now: float | None = None):
        """(pose, joints, path speed, moving) now; also finishes commands whose move ended."""
        now = time.monotonic() if now is None else now
        with self.lock:
            pose, q, v, moving = self.motion.at(now)
            if not moving:
                if self.async_running and self.async_motion is self.motion:
                    self._set_async(False)
                if self.sync_done_at_end is self.motion:
                    self.sync_done_at_end = None
                    self.out_int[0] = DONE if self.in_int[0] != CMD_NONE else READY
            return pose, q, v, moving

    def _set_async(self, running: bool, progress: float = 0.0) -> None:
        self.async_running = running
        self.async_change = (self.async_change + 1) & 0xFF
        word = ((self.op_id & 0x7F) << 24) | (self.async_change << 16)
        if running:
            word |= 0x8000 | (int(max(0.0, min(1.0, progress)) * 0x7FFF) & 0x7FFF)
        self.out_int[2] = word

    def _start(self, space: str, target, speed: float, acc: float) -> _Motion:
        now = time.monotonic()
        pose, q, v, _ = self.motion.at(now)
        start = q if space == "joints" else pose
        length = _path_length(space, np.asarray(target) - start)
        # Carry on at the current speed only when continuing in the same direction.
        same = (
            self.motion.space == space
            and self.motion.length > 0
            and length > 0
            and float(np.dot(self.motion.unit, (np.asarray(target) - start) / length)) > 0.99
        )
        profile = _Profile(length, v if same else 0.0, speed, acc, acc)
        self.motion = _Motion(space, start, target, profile, now, rx_ry=(pose[3], pose[4]))
        self.moves_started += 1
        return self.motion

    def _decelerate(self, dec: float) -> _Motion:
        now = time.monotonic()
        pose, q, v, moving = self.motion.at(now)
        m = self.motion
        if not moving or v <= 0 or m.length <= 0:
            here = q if m.space == "joints" else pose
            self.motion = _Motion(m.space, here, here, _Profile(0, 0, 1, 1, 1), now, m.rx_ry)
            return self.motion
        s_now = m.profile.sample(now - m.t0)[0]
        brake = v * v / (2 * max(1e-6, dec))
        start, end = m.point(s_now), m.point(min(m.length, s_now + brake))
        self.motion = _Motion(
            m.space,
            start,
            end,
            _Profile(_path_length(m.space, end - start), v, v, dec, dec),
            now,
            m.rx_ry,
        )
        return self.motion

    def _halt(self) -> None:
        now = time.monotonic()
        pose, q, _, _ = self.motion.at(now)
        here = q if self.motion.space == "joints" else pose
        self.motion = _Motion(
            self.motion.space, here, here, _Profile(0, 0, 1, 1, 1), now, self.motion.rx_ry
        )

    # -- control script ---------------------------------------------------------------
    def script_received(self) -> None:
        """A program arrived on a script port: the control script starts and is ready."""
        with self.lock:
            self.scripts_received += 1
            if self.protective or self.estop:
                return  # a real controller refuses to run a program in a stop
            self.script_running = True
            self.out_int[0] = READY if self.in_int[0] == CMD_NONE else DONE
            self.sync_done_at_end = None

    def stop_script(self) -> None:
        """The control script ends (stop command, dashboard stop, safety stop)."""
        with self.lock:
            self.script_running = False
            self.out_int[0] = 0
            self.sync_done_at_end = None
            self.watchdog_hz = None  # the watchdog belongs to the program
            if self.async_running:
                self._set_async(False)

    def check_watchdog(self, now: float) -> None:
        """The controller's RTDE watchdog: when input_int_register_0 has not been written
        for longer than its period, the program stops and so does the arm."""
        with self.lock:
            hz = self.watchdog_hz
            if hz is None or not self.script_running or now - self.watchdog_seen <= 1.0 / hz:
                return
            self.watchdog_trips += 1
            self._decelerate(10.0)
            self.stop_script()

    def write_inputs(self, values: dict[str, object]) -> None:
        """Apply one input data package and run the command it carries, if any."""
        with self.lock:
            for name, value in values.items():
                if name.startswith("input_int_register_"):
                    self.in_int[int(name.rsplit("_", 1)[1])] = int(value)
                elif name.startswith("input_double_register_"):
                    self.in_double[int(name.rsplit("_", 1)[1])] = float(value)
            if "input_int_register_0" in values:
                self.watchdog_seen = time.monotonic()  # any write kicks the watchdog
                self._on_command(int(values["input_int_register_0"]))

    def _on_command(self, cmd: int) -> None:
        if not self.script_running:
            return
        if cmd == CMD_NONE:
            if self.out_int[0] == DONE:
                self.out_int[0] = READY
            return
        if self.out_int[0] != READY:
            return  # busy or done: the client clears (command 0) before the next one
        self.commands.append(cmd)
        d = self.in_double
        asynchronous = self.in_int[1] == 1
        if cmd in (CMD_MOVEL, CMD_MOVEJ):
            target = np.array(d[0:6], dtype=np.float64)
            speed, acc = max(1e-6, d[6]), max(1e-6, d[7])
            if cmd == CMD_MOVEJ:
                motion = self._start("joints", target, speed, acc)
            else:
                motion = self._start("pose", target, speed, acc)
            if asynchronous:
                self.op_id = (self.op_id + 1) & 0x7F
                self.async_motion = motion
                self._set_async(True, 0.0)
                self.out_int[0] = DONE
            else:
                if self.async_running:
                    self._set_async(False)
                self.out_int[0] = BUSY
                self.sync_done_at_end = motion
        elif cmd in (CMD_STOPL, CMD_STOPJ):
            dec = d[0] if d[0] > 0 else (10.0 if cmd == CMD_STOPL else 2.0)
            motion = self._decelerate(dec)
            if self.async_running:
                self._set_async(False)
            if asynchronous or motion.profile.duration <= 0:
                self.out_int[0] = DONE
            else:
                self.out_int[0] = BUSY
                self.sync_done_at_end = motion
        elif cmd == CMD_STOP_SCRIPT:
            self._decelerate(10.0)
            self.stop_script()
        elif cmd == CMD_SET_WATCHDOG:
            self.watchdog_hz = d[0] if d[0] > 0 else None  # min frequency, Hz
            self.watchdog_seen = time.monotonic()
            self.out_int[0] = DONE
        else:
            self.out_int[0] = DONE  # acknowledged, no effect in the emulator

    # -- safety ---------------------------------------------------------------------
    def protective_stop(self) -> None:
        """Protective stop: halt at once, stop the program, flag the safety state."""
        with self.lock:
            self._halt()
            self.protective = True
            self.stop_script()

    def emergency_stop(self) -> None:
        """Emergency stop: as a protective stop, with the e-stop flags."""
        with self.lock:
            self._halt()
            self.estop = True
            self.stop_script()

    def unlock_protective_stop(self) -> bool:
        """Release a protective stop (not an e-stop); True if one was released."""
        with self.lock:
            was = self.protective
            self.protective = False
            return was

    def clear(self) -> None:
        """Release both protective and emergency stops (the operator's reset)."""
        with self.lock:
            self.protective = False
            self.estop = False

    # -- RTDE outputs -----------------------------------------------------------------
    def outputs(self) -> dict[str, object]:
        """The values of every output variable the emulator knows, now."""
        now = time.monotonic()
        pose, q, v, moving = self.sample(now)
        with self.lock:
            if self.async_running and self.async_motion is self.motion:
                self._set_async(True, self.motion.progress(now))
            m = self.motion
            speed6 = (m.unit * v) if m.length > 0 else np.zeros(6)
            if m.space == "joints":
                qd, tcp_speed = speed6, np.zeros(6)
            else:
                qd, tcp_speed = np.zeros(6), speed6
            safety_bits = 0
            if self.protective:
                safety_bits |= 1 << 2
                safety_mode = SAFETY_PROTECTIVE
            elif self.estop:
                safety_bits |= (1 << 6) | (1 << 7)
                safety_mode = SAFETY_ROBOT_ESTOP
            else:
                safety_bits |= 1
                safety_mode = SAFETY_NORMAL
            if self.estop and self.protective:
                safety_bits |= (1 << 6) | (1 << 7)
            robot_status = 1 | (2 if self.script_running else 0)
            values = {
                "timestamp": now - self.t_start,
                "actual_q": q,
                "target_q": q,
                "actual_qd": qd,
                "target_qd": qd,
                "actual_TCP_pose": pose,
                "target_TCP_pose": pose,
                "actual_TCP_speed": tcp_speed,
                "target_TCP_speed": tcp_speed,
                "robot_mode": ROBOT_MODE_RUNNING,
                "joint_mode": [253] * 6,
                "safety_mode": safety_mode,
                "safety_status": safety_mode,
                "runtime_state": RUNTIME_PLAYING if self.script_running else RUNTIME_STOPPED,
                "robot_status_bits": robot_status,
                "safety_status_bits": safety_bits,
                "speed_scaling": 1.0,
                "target_speed_fraction": 1.0,
                "actual_main_voltage": 48.0,
                "actual_robot_voltage": 48.0,
                "actual_robot_current": 0.8 if moving else 0.4,
                "joint_temperatures": [30.0] * 6,
                "actual_joint_voltage": [47.5] * 6,
                "actual_tool_accelerometer": [0.0, 0.0, -9.81],
                "elbow_position": [0.0, 0.0, 0.0],
                "elbow_velocity": [0.0, 0.0, 0.0],
                "actual_execution_time": 0.5,
                "payload": 0.9,
                "payload_cog": [0.0, 0.0, 0.05],
                "tool_temperature": 32.0,
            }
            for i in range(48):
                values[f"output_int_register_{i}"] = self.out_int[i]
                values[f"output_double_register_{i}"] = self.out_double[i]
                values[f"input_int_register_{i}"] = self.in_int[i]
                values[f"input_double_register_{i}"] = self.in_double[i]
            return values

    def summary(self) -> dict[str, object]:
        """What the control port's ``state`` command reports."""
        pose, q, v, moving = self.sample()
        with self.lock:
            return {
                "pose": [float(x) for x in pose],
                "joints": [float(x) for x in q],
                "moving": bool(moving),
                "speed": float(v),
                "protective_stop": self.protective,
                "emergency_stop": self.estop,
                "script_running": self.script_running,
                "moves_started": self.moves_started,
                "commands": list(self.commands[-50:]),
                "scripts_received": self.scripts_received,
                "remote": self.remote,
                "watchdog_hz": self.watchdog_hz,
                "watchdog_trips": self.watchdog_trips,
            }


def _zero(type_name: str):
    fmt = _FMT[type_name]
    n = int(fmt[:-1]) if len(fmt) > 1 else 1
    return [0] * n if n > 1 else 0


class RTDEEmulator:
    """The emulator's servers on one host; :meth:`start` listens, :meth:`stop` closes all.

    ``RTDEEmulator(host="127.0.0.2", *, control_port=29998, max_rate_hz=125.0,
    initial_pose=None)``. ``max_rate_hz`` caps how often data packages are sent (the client
    asks for 500 Hz on e-Series; every sample is fresh, only fewer are sent). The robot starts
    at ``initial_pose`` (default the simulated world's GRASP-like pose 0.30, -0.10, 0.20 m,
    tool down). The fault-injection methods mirror the control-port commands.
    """

    def __init__(
        self,
        host: str = "127.0.0.2",
        *,
        control_port: int = CONTROL_PORT,
        max_rate_hz: float = 125.0,
        initial_pose=None,
    ) -> None:
        self.host = host
        self.control_port = int(control_port)
        self.max_rate_hz = float(max_rate_hz)
        pose = [0.30, -0.10, 0.20, 0.0, math.pi, 0.0] if initial_pose is None else initial_pose
        self.robot = _Robot(pose)
        self._stop = threading.Event()
        self._listeners: dict[int, socket.socket] = {}
        self._conns: set[socket.socket] = set()
        self._conns_lock = threading.Lock()
        self._threads: list[threading.Thread] = []
        self._refuse_until = 0.0
        self._mute_until = 0.0
        self._reopen_timer: threading.Thread | None = None

    # -- life cycle -------------------------------------------------------------------
    def start(self) -> None:
        """Bind every port and start serving. Raises OSError if a port is taken."""
        try:
            for port in (RTDE_PORT, DASHBOARD_PORT, *SCRIPT_PORTS):
                self._listen(port)
            self._listen(self.control_port, control=True)
        except OSError:
            self.stop()
            raise
        t = threading.Thread(target=self._watch, name="rtde-emu-watchdog", daemon=True)
        t.start()
        self._threads.append(t)

    def _watch(self) -> None:
        """Run the controller's watchdog every 10 ms, clients or not."""
        while not self._stop.wait(0.01):
            self.robot.check_watchdog(time.monotonic())

    def _listen(self, port: int, control: bool = False) -> None:
        srv = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        srv.bind((self.host, port))
        srv.listen(8)
        srv.settimeout(0.2)
        self._listeners[port] = srv
        handler = {RTDE_PORT: self._serve_rtde, DASHBOARD_PORT: self._serve_dashboard}.get(
            port, self._serve_script
        )
        if control:
            handler = self._serve_control
        t = threading.Thread(
            target=self._accept_loop,
            args=(srv, handler, control),
            name=f"rtde-emu-accept-{port}",
            daemon=True,
        )
        t.start()
        self._threads.append(t)

    def stop(self) -> None:
        """Close every socket and join the server threads."""
        self._stop.set()
        for srv in list(self._listeners.values()):
            try:
                srv.close()
            except OSError:
                pass
        self._close_clients()
        with self._conns_lock:
            threads = list(self._threads)
        for t in threads:
            if t is not threading.current_thread():
                t.join(timeout=2.0)

    def wait(self) -> None:
        """Block until :meth:`stop` is called (from a signal handler or another thread)."""
        while not self._stop.wait(0.2):
            pass

    def _close_clients(self) -> None:
        with self._conns_lock:
            conns, self._conns = list(self._conns), set()
        for c in conns:
            try:
                c.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
            try:
                c.close()
            except OSError:
                pass

    def _accept_loop(self, srv: socket.socket, handler, control: bool) -> None:
        while not self._stop.is_set():
            try:
                conn, _ = srv.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            if not control and time.monotonic() < self._refuse_until:
                conn.close()  # link "down": the peer sees its connection closed at once
                continue
            conn.settimeout(None)
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            if not control:
                with self._conns_lock:
                    self._conns.add(conn)
            t = threading.Thread(
                target=self._run_conn, args=(conn, handler), name="rtde-emu-conn", daemon=True
            )
            t.start()
            with self._conns_lock:
                self._threads = [x for x in self._threads if x.is_alive()] + [t]

    def _run_conn(self, conn: socket.socket, handler) -> None:
        try:
            handler(conn)
        except (OSError, ConnectionError, ValueError, struct.error):
            pass
        finally:
            with self._conns_lock:
                self._conns.discard(conn)
            try:
                conn.close()
            except OSError:
                pass

    # -- fault injection ----------------------------------------------------------------
    def protective_stop(self) -> None:
        """Trigger a protective stop."""
        self.robot.protective_stop()

    def emergency_stop(self) -> None:
        """Trigger an emergency stop."""
        self.robot.emergency_stop()

    def clear(self) -> None:
        """Release protective and emergency stops."""
        self.robot.clear()

    def drop(self, seconds: float = 2.0) -> None:
        """Close every client connection and refuse new ones for ``seconds``.

        With ``seconds`` near 0 ur_rtde 1.6.5's control interface reconnects by itself at
        once and then crashes the client process (its receive thread keeps reconnecting
        alongside the new one); a real outage lasts longer than that reconnect attempt.
        """
        self._refuse_until = time.monotonic() + max(0.0, float(seconds))
        self._close_clients()

    def mute(self, seconds: float = 2.0) -> None:
        """Stop sending RTDE data for ``seconds`` with every connection left open, and refuse
        new connections meanwhile: a link that goes silent, like a pulled cable, rather than
        one that closes. (Serving new connections during the silence would be unlike a real
        cable, and ur_rtde's control interface crashes when its automatic reconnect succeeds
        while its old receive thread is still looping.)"""
        until = time.monotonic() + max(0.0, float(seconds))
        self._mute_until = until
        self._refuse_until = max(self._refuse_until, until)

    # -- servers ------------------------------------------------------------------------
    def _serve_script(self, conn: socket.socket) -> None:
        while not self._stop.is_set():
            data = conn.recv(65536)
            if not data:
                return
            self.robot.script_received()

    def _serve_dashboard(self, conn: socket.socket) -> None:
        conn.sendall(b"Connected: Universal Robots Dashboard Server\n")
        buf = b""
        while not self._stop.is_set():
            data = conn.recv(4096)
            if not data:
                return
            buf += data
            while b"\n" in buf:
                line, buf = buf.split(b"\n", 1)
                reply = self._dashboard_reply(line.decode("utf-8", "replace").strip())
                conn.sendall(reply.encode() + b"\n")
                if reply == "Disconnected":
                    return

    def _dashboard_reply(self, cmd: str) -> str:
        r = self.robot
        low = cmd.lower()
        if low == "polyscopeversion":
            return POLYSCOPE_VERSION
        if low == "is in remote control":
            return "true" if r.remote else "false"
        if low == "get serial number":
            return SERIAL_NUMBER
        if low == "get robot model":
            return "UR3"
        if low == "robotmode":
            return "Robotmode: RUNNING"
        if low == "safetystatus":
            return "Safetystatus: " + (
                "PROTECTIVE_STOP"
                if r.protective
                else "ROBOT_EMERGENCY_STOP"
                if r.estop
                else "NORMAL"
            )
        if low == "safetymode":
            return "Safetymode: " + (
                "PROTECTIVE_STOP"
                if r.protective
                else "ROBOT_EMERGENCY_STOP"
                if r.estop
                else "NORMAL"
            )
        if low == "programstate":
            return ("PLAYING" if r.script_running else "STOPPED") + " <unnamed>"
        if low == "running":
            return f"Program running: {'true' if r.script_running else 'false'}"
        if low == "stop":
            r.stop_script()
            return "Stopped"
        if low == "unlock protective stop":
            if r.estop:
                return "Cannot unlock protective stop, emergency stop is active"
            r.unlock_protective_stop()
            return "Protective stop releasing"
        if low == "close safety popup":
            return "closing safety popup"
        if low == "close popup":
            return "closing popup"
        if low == "power on":
            return "Powering on"
        if low == "brake release":
            return "Brake releasing"
        if low == "quit":
            return "Disconnected"
        return f"could not understand: '{cmd}'"

    def _serve_control(self, conn: socket.socket) -> None:
        buf = b""
        while not self._stop.is_set():
            data = conn.recv(4096)
            if not data:
                return
            buf += data
            while b"\n" in buf:
                line, buf = buf.split(b"\n", 1)
                conn.sendall(self._control_reply(line.decode().strip()).encode() + b"\n")

    def _control_reply(self, line: str) -> str:
        parts = line.split()
        if not parts:
            return "error: empty command"
        cmd, args = parts[0].lower(), parts[1:]
        if cmd == "ping":
            return "ok pong"
        if cmd == "protective_stop":
            self.protective_stop()
            return "ok"
        if cmd == "emergency_stop":
            self.emergency_stop()
            return "ok"
        if cmd == "clear":
            self.clear()
            return "ok"
        if cmd == "drop":
            try:
                seconds = float(args[0]) if args else 2.0
            except ValueError:
                return f"error: drop takes seconds, got {args[0]!r}"
            self.drop(seconds)
            return "ok"
        if cmd == "mute":
            try:
                seconds = float(args[0]) if args else 2.0
            except ValueError:
                return f"error: mute takes seconds, got {args[0]!r}"
            self.mute(seconds)
            return "ok"
        if cmd == "remote" and args and args[0] in ("on", "off"):
            self.robot.remote = args[0] == "on"
            return "ok"
        if cmd == "state":
            return "ok " + json.dumps(self.robot.summary())
        return f"error: unknown command {line!r}"

    def _serve_rtde(self, conn: socket.socket) -> None:
        out_recipes: dict[int, tuple[list[str], list[str], float]] = {}
        in_recipes: dict[int, tuple[list[str], list[str]]] = {}
        send_lock = threading.Lock()
        streaming = threading.Event()
        closed = threading.Event()
        sender: threading.Thread | None = None

        def send(kind: int, payload: bytes) -> None:
            with send_lock:
                conn.sendall(struct.pack(">HB", 3 + len(payload), kind) + payload)

        def read_exact(n: int) -> bytes:
            buf = b""
            while len(buf) < n:
                chunk = conn.recv(n - len(buf))
                if not chunk:
                    raise ConnectionError("peer closed")
                buf += chunk
            return buf

        def stream() -> None:
            if not out_recipes:
                return
            rid, (names, types, freq) = next(iter(out_recipes.items()))
            fmt = ">B" + "".join(_FMT[t] for t in types)
            period = 1.0 / max(1.0, min(freq, self.max_rate_hz))
            next_t = time.monotonic()
            while streaming.is_set() and not closed.is_set() and not self._stop.is_set():
                if time.monotonic() < self._mute_until:  # a silent link: nothing arrives
                    time.sleep(0.01)
                    next_t = time.monotonic()
                    continue
                values = self.robot.outputs()
                flat: list = [rid]
                for name, t in zip(names, types):
                    v = values.get(name, None)
                    if v is None:
                        v = _zero(t)
                    if isinstance(v, (list, tuple, np.ndarray)):
                        flat.extend(float(x) if _FMT[t][-1] == "d" else int(x) for x in v)
                    elif _FMT[t] == "d":
                        flat.append(float(v))
                    else:
                        flat.append(int(v))
                try:
                    send(_U, struct.pack(fmt, *flat))
                except OSError:
                    closed.set()
                    return
                next_t += period
                delay = next_t - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                else:
                    next_t = time.monotonic()

        try:
            while not self._stop.is_set():
                size, kind = struct.unpack(">HB", read_exact(3))
                payload = read_exact(size - 3) if size > 3 else b""
                if kind == _V:
                    send(_V, b"\x01")
                elif kind == _v:
                    send(_v, struct.pack(">IIII", *CONTROLLER_VERSION))
                elif kind == _O:
                    freq = struct.unpack(">d", payload[:8])[0]
                    names = [n for n in payload[8:].decode().split(",") if n]
                    types = [_OUTPUT_TYPES.get(n, "NOT_FOUND") for n in names]
                    if "NOT_FOUND" in types:
                        send(_O, b"\x00" + ",".join(types).encode())
                    else:
                        rid = len(out_recipes) + 1
                        out_recipes[rid] = (names, types, freq)
                        send(_O, bytes([rid]) + ",".join(types).encode())
                elif kind == _I:
                    names = [n for n in payload.decode().split(",") if n]
                    types = [_INPUT_TYPES.get(n, "NOT_FOUND") for n in names]
                    if "NOT_FOUND" in types:
                        send(_I, b"\x00" + ",".join(types).encode())
                    else:
                        rid = len(in_recipes) + 1
                        in_recipes[rid] = (names, types)
                        send(_I, bytes([rid]) + ",".join(types).encode())
                elif kind == _S:
                    send(_S, b"\x01")
                    if not streaming.is_set():
                        streaming.set()
                        sender = threading.Thread(
                            target=stream, name="rtde-emu-stream", daemon=True
                        )
                        sender.start()
                elif kind == _P:
                    streaming.clear()
                    if sender is not None:
                        sender.join(timeout=1.0)
                        sender = None
                    send(_P, b"\x01")
                elif kind == _U and payload:
                    rid = payload[0]
                    if rid in in_recipes:
                        names, types = in_recipes[rid]
                        fmt = ">" + "".join(_FMT[t] for t in types)
                        flat = struct.unpack_from(fmt, payload, 1)
                        values, i = {}, 0
                        for name, t in zip(names, types):
                            n = int(_FMT[t][:-1]) if len(_FMT[t]) > 1 else 1
                            values[name] = flat[i] if n == 1 else flat[i : i + n]
                            i += n
                        self.robot.write_inputs(values)
        finally:
            closed.set()
            streaming.clear()
            if sender is not None:
                sender.join(timeout=1.0)


def main(argv: list[str] | None = None) -> int:
    """Command line: run the emulator on ``--host`` until Ctrl+C or SIGTERM."""
    parser = argparse.ArgumentParser(
        prog="python -m spectrogui.devices.emulators.rtde",
        description="UR controller emulator (RTDE 30004, dashboard 29999, script 30001-3) "
        "for the ur_rtde client.",
    )
    parser.add_argument(
        "--host", default="127.0.0.2", help="address to bind (default 127.0.0.2; ports are fixed)"
    )
    parser.add_argument(
        "--control-port",
        type=int,
        default=CONTROL_PORT,
        help=f"line-based fault-injection port (default {CONTROL_PORT})",
    )
    parser.add_argument(
        "--max-rate",
        type=float,
        default=125.0,
        help="highest RTDE data rate sent, Hz (default 125)",
    )
    args = parser.parse_args(argv)
    emu = RTDEEmulator(args.host, control_port=args.control_port, max_rate_hz=args.max_rate)
    try:
        emu.start()
    except OSError as err:
        print(f"RTDE emulator: cannot listen on {args.host}: {err}", file=sys.stderr)
        return 2

    def on_signal(signum, frame):
        emu._stop.set()

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    print(f"RTDE emulator ready on {args.host}", flush=True)
    emu.wait()
    emu.stop()
    print("RTDE emulator stopped", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
