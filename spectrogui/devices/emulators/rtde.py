"""A UR e-Series controller emulator that the real ``ur_rtde`` client connects to: the
servers and the command line. The controller itself (motion, the control script's register
protocol, robot and safety modes, safety limits, the watchdog) is
:class:`~spectrogui.devices.emulators.rtde_robot.RobotModel`.

What it serves on one host address (``127.0.0.x`` so that tests run several in parallel;
the client's ports are fixed):

* **29999 dashboard server**: greeting line, ``PolyscopeVersion`` (default 5.15; any
  version with ``--polyscope-version``), ``is in remote control`` and ``get serial number``
  (PolyScope 5.6 and later 5.x only; older and other major versions answer "could not
  understand", as real ones do), ``robotmode``, ``safetystatus``, ``safetymode``,
  ``programState``, ``running``, ``stop``, ``unlock protective stop``, ``power on|off``,
  ``brake release``, ``restart safety``, ``close safety popup``, ``get robot model``,
  ``quit``; anything else gets "could not understand".
* **30004 RTDE** (protocol version 2): ``V`` version, ``v`` controller version (the
  PolyScope version), ``O`` output recipes (any variable of the table below; others answer
  ``NOT_FOUND``), ``I`` input recipes, ``S``/``P`` start and pause, ``U`` data packages.
* **30001-30003 script sinks**: whatever a client sends is dropped; receiving anything on
  them counts as "a program was sent" and starts the emulated control script. On PolyScope
  X (10.x) ur_rtde 1.6.5 sends no script (it expects the External Control program started
  on the pendant): there the control script starts when a control client's RTDE session
  starts, standing in for the operator pressing play.

Fault injection through a **line-based control port** (default 29998 on the same host,
one command per line, one reply line each): ``protective_stop``, ``emergency_stop``,
``safeguard on|off``, ``reduced on|off``, ``violation``, ``fault``, ``power_off``,
``halt_script`` (the program halts mid-move), ``safety_box x0 y0 z0 x1 y1 z1``, ``version
5.4.3.77777`` (what the next connections are told), ``clear``
(releases every stop), ``drop [seconds]`` (closes every client connection and refuses new
ones for ``seconds``, default 2), ``mute [seconds]`` (sends no RTDE data and accepts no
connection for ``seconds`` while keeping the open ones: a silent link), ``remote on|off``
(what ``is in remote control`` answers), ``reset`` (a fresh controller, for tests sharing
one emulator), ``state`` (a JSON line: pose, moving, counters), ``ping``.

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

from spectrogui.devices.emulators.rtde_motion import fake_pose
from spectrogui.devices.emulators.rtde_robot import RobotModel, parse_version

__all__ = ["CONTROL_PORT", "DASHBOARD_PORT", "RTDE_PORT", "RTDEEmulator", "fake_pose", "main"]

RTDE_PORT = 30004
DASHBOARD_PORT = 29999
SCRIPT_PORTS = (30001, 30002, 30003)
CONTROL_PORT = 29998
#: The PolyScope version emulated unless told otherwise.
DEFAULT_VERSION = "5.15.0.12345"
SERIAL_NUMBER = "20235300042"
#: Longest dashboard/control line accepted (bytes); a longer one closes the connection.
MAX_LINE_BYTES = 65_536
#: Connections served at once over all ports (one thread each); more are closed at accept.
MAX_CONNECTIONS = 64

# RTDE message types
_V, _v, _M, _U, _O, _I, _S, _P = (ord(c) for c in "VvMUOISP")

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


def _zero(type_name: str):
    fmt = _FMT[type_name]
    n = int(fmt[:-1]) if len(fmt) > 1 else 1
    return [0] * n if n > 1 else 0


class RTDEEmulator:
    """The emulator's servers on one host; :meth:`start` listens, :meth:`stop` closes all.

    ``RTDEEmulator(host="127.0.0.2", *, control_port=29998, max_rate_hz=125.0,
    initial_pose=None, polyscope_version="5.15.0.12345", safety_box=None)``. ``max_rate_hz`` caps how often data packages are sent (the client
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
        polyscope_version: str = DEFAULT_VERSION,
        safety_box=None,
    ) -> None:
        self.host = host
        self.control_port = int(control_port)
        self.max_rate_hz = float(max_rate_hz)
        pose = [0.30, -0.10, 0.20, 0.0, math.pi, 0.0] if initial_pose is None else initial_pose
        self.robot = RobotModel(pose, safety_box=safety_box)
        self.version = self._start_version = parse_version(polyscope_version)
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
            with self._conns_lock:
                self._threads = [x for x in self._threads if x.is_alive()]
                serving = sum(x.name == "rtde-emu-conn" for x in self._threads)
                full = serving >= MAX_CONNECTIONS
            if full:  # one thread per connection: a flood of connections must not exhaust it
                conn.close()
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

    def reset(self) -> None:
        """Back to a fresh controller (between tests sharing one emulator): the robot model
        resets, stops and silences end, remote control is on, the version is the one it
        started with, client links are closed."""
        self.version = self._start_version
        self._refuse_until = 0.0
        self._mute_until = 0.0
        self.robot.remote = True
        self._close_clients()
        self.robot.reset()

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

    def _lines(self, conn: socket.socket):
        """Lines received on ``conn`` (without the newline) until it closes; a line longer
        than ``MAX_LINE_BYTES`` ends the connection (linear time, bounded memory)."""
        buf = bytearray()
        while not self._stop.is_set():
            data = conn.recv(4096)
            if not data:
                return
            start = len(buf)
            buf += data
            nl = buf.find(b"\n", start)
            while nl >= 0:
                yield bytes(buf[:nl])
                del buf[: nl + 1]
                nl = buf.find(b"\n")
            if len(buf) > MAX_LINE_BYTES:
                conn.sendall(b"line too long\n")
                return

    def _serve_dashboard(self, conn: socket.socket) -> None:
        conn.sendall(b"Connected: Universal Robots Dashboard Server\n")
        for line in self._lines(conn):
            reply = self._dashboard_reply(line.decode("utf-8", "replace").strip())
            conn.sendall(reply.encode() + b"\n")
            if reply == "Disconnected":
                return

    _MODE_NAMES = {3: "POWER_OFF", 5: "IDLE", 7: "RUNNING"}
    _SAFETY_NAMES = {
        1: "NORMAL",
        2: "REDUCED",
        3: "PROTECTIVE_STOP",
        5: "SAFEGUARD_STOP",
        7: "ROBOT_EMERGENCY_STOP",
        8: "VIOLATION",
        9: "FAULT",
    }

    @property
    def has_remote_control_query(self) -> bool:
        """``is in remote control`` and ``get serial number`` exist from PolyScope 5.6 on
        (5.x only); older and other major versions do not understand them."""
        major, minor = self.version[:2]
        return major == 5 and minor >= 6

    def _dashboard_reply(self, cmd: str) -> str:
        r = self.robot
        low = cmd.lower()
        major, minor, bugfix, build = self.version
        if low == "polyscopeversion":
            return f"URSoftware {major}.{minor}.{bugfix}.{build} (Oct 02 2023)"
        if low in ("is in remote control", "get serial number") and (
            not self.has_remote_control_query
        ):
            return f"could not understand: '{cmd}'"
        if low == "is in remote control":
            return "true" if r.remote else "false"
        if low == "get serial number":
            return SERIAL_NUMBER
        if low == "get robot model":
            return "UR3"
        if low == "robotmode":
            return "Robotmode: " + self._MODE_NAMES.get(r.robot_mode, str(r.robot_mode))
        if low in ("safetystatus", "safetymode"):
            name = self._SAFETY_NAMES.get(r.safety()[0], "UNDEFINED_SAFETY_MODE")
            return ("Safetystatus: " if low == "safetystatus" else "Safetymode: ") + name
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
            r.power_on()
            return "Powering on"
        if low == "power off":
            r.power_off()
            return "Powering off"
        if low == "brake release":
            r.brake_release()
            return "Brake releasing"
        if low == "restart safety":
            r.restart_safety()
            return "Restarting safety"
        if low == "quit":
            return "Disconnected"
        return f"could not understand: '{cmd}'"

    def _serve_control(self, conn: socket.socket) -> None:
        for line in self._lines(conn):
            reply = self._control_reply(line.decode("utf-8", "replace").strip())
            conn.sendall(reply.encode() + b"\n")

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
        if cmd in ("safeguard", "reduced") and args and args[0] in ("on", "off"):
            on = args[0] == "on"
            (self.robot.safeguard_stop if cmd == "safeguard" else self.robot.set_reduced)(on)
            return "ok"
        simple = {
            "violation": self.robot.safety_violation,
            "fault": self.robot.safety_fault,
            "power_off": self.robot.power_off,
            "halt_script": self.robot.halt_script,
            "reset": self.reset,
        }
        if cmd in simple and not args:
            simple[cmd]()
            return "ok"
        if cmd == "version" and len(args) == 1:
            try:
                self.version = parse_version(args[0])
            except ValueError as err:
                return f"error: {err}"
            return "ok"
        if cmd == "safety_box":
            try:
                lo_hi = [float(a) for a in args]
                self.robot.set_safety_box(lo_hi[:3], lo_hi[3:])
            except ValueError as err:
                return f"error: safety_box takes 6 numbers (x y z x y z): {err}"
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
                    send(_v, struct.pack(">IIII", *self.version))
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
                    if "input_int_register_24" in names:
                        self.robot.register_offset = 24  # the client uses the upper range
                    elif "input_int_register_0" in names:
                        self.robot.register_offset = 0
                    if "NOT_FOUND" in types:
                        send(_I, b"\x00" + ",".join(types).encode())
                    else:
                        rid = len(in_recipes) + 1
                        in_recipes[rid] = (names, types)
                        send(_I, bytes([rid]) + ",".join(types).encode())
                elif kind == _S:
                    send(_S, b"\x01")
                    if self.version[0] >= 10 and any(
                        "input_int_register_0" in n or "input_int_register_24" in n
                        for n, _ in in_recipes.values()
                    ):
                        # PolyScope X: ur_rtde 1.6.5 uploads no script there; the operator
                        # runs it with the External Control program on the pendant, which
                        # this stands in for as soon as a control client is in sync.
                        self.robot.script_received()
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
    parser.add_argument(
        "--polyscope-version",
        default=DEFAULT_VERSION,
        help=f"PolyScope version the dashboard and RTDE report (default {DEFAULT_VERSION}; "
        "e.g. 5.4.3.77777 or 10.7.0.1234)",
    )
    parser.add_argument(
        "--safety-box",
        type=float,
        nargs=6,
        metavar=("X0", "Y0", "Z0", "X1", "Y1", "Z1"),
        default=None,
        help="TCP box of the safety limits (m); the 0.5 m reach always applies",
    )
    args = parser.parse_args(argv)
    try:
        version = parse_version(args.polyscope_version)
    except ValueError as err:
        print(f"RTDE emulator: {err}", file=sys.stderr)
        return 2
    box = (args.safety_box[:3], args.safety_box[3:]) if args.safety_box else None
    emu = RTDEEmulator(
        args.host,
        control_port=args.control_port,
        max_rate_hz=args.max_rate,
        polyscope_version=".".join(map(str, version)),
        safety_box=box,
    )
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
