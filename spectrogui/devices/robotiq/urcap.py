"""Robotiq 2F-85 through the Robotiq URCap on a UR controller (ASCII over TCP, port 63352).

The URCap is the gripper's Modbus master; it exposes the gripper's variables as text:
``SET POS 128 SPE 255 FOR 6 GTO 1`` answers ``ack``, ``GET POS`` answers ``POS 128``.
Variables: ACT, GTO, ATR, ARD, POS (request on SET, actual position on GET), SPE, FOR, and
read-only STA, OBJ, FLT, PRE (the position request echo).

The protocol does not report the motor current, so ``GripperStatus.current_ma`` is always
0 with this driver, and the URCap hides some faults. Use
:class:`~spectrogui.devices.robotiq.modbus.RobotiqModbusGripper` where current matters.
"""

from __future__ import annotations

import re
import select
import socket
import time

from spectrogui.devices.base import (
    DeviceConfigError,
    DeviceDisconnected,
    DeviceError,
    DeviceIdentity,
    DeviceNotFound,
    DeviceTimeout,
)
from spectrogui.devices.robotiq.driver import PolledRobotiqGripper
from spectrogui.devices.robotiq.registers import Command, OpeningScale, Status

__all__ = ["RobotiqSocketGripper", "URCAP_PORT"]

#: Port the Robotiq URCap listens on.
URCAP_PORT = 63352

_VARS = {
    "rACT": "ACT",
    "rGTO": "GTO",
    "rATR": "ATR",
    "rARD": "ARD",
    "rPR": "POS",
    "rSP": "SPE",
    "rFR": "FOR",
}
_REPLY = re.compile(rb"\s*([A-Z]{3})\s+(\d+)\s*")
_PARTIAL = re.compile(rb"\s*[A-Z]{0,3}(\s+\d*)?")  # what a GET reply looks like half-read
_ESTOP_REPLY = re.compile(rb"\s*[A-Z]{3}\s+\?\s*")  # "VAR ?": the robot is e-stopped
_STATUS_VARS = ("ACT", "GTO", "STA", "OBJ", "FLT", "PRE", "POS")


class RobotiqSocketGripper(PolledRobotiqGripper):
    """Robotiq 2F-85 driven through the URCap's text protocol on ``host:port``.

    ``timeout_s`` bounds each exchange; ``poll_hz`` is the rate of the poll thread (each poll
    is seven ``GET`` round trips). ``current_ma`` is always 0: the protocol hides it.
    Same conventions as :class:`~spectrogui.devices.robotiq.modbus.RobotiqModbusGripper`.
    """

    reports_current = False

    def __init__(
        self,
        host: str,
        port: int = URCAP_PORT,
        *,
        name: str = "gripper",
        timeout_s: float = 0.5,
        poll_hz: float = 20.0,
        scale: OpeningScale | None = None,
    ) -> None:
        if not isinstance(host, str) or not host.strip():
            raise DeviceConfigError(
                f"host {host!r} is not a host name or address.",
                device=name,
                hint="Give the UR controller's address.",
            )
        if isinstance(port, bool) or not isinstance(port, int) or not 0 < port < 65536:
            raise DeviceConfigError(
                f"port {port!r} is outside 1-65535.",
                device=name,
                hint=f"The URCap listens on {URCAP_PORT}.",
            )
        self.host = host.strip()
        self.port = port
        super().__init__(
            name, timeout_s=timeout_s, poll_hz=poll_hz, where=f"{self.host}:{port}", scale=scale
        )
        self._sock: socket.socket | None = None
        self._identity = DeviceIdentity(
            kind="gripper",
            model="Robotiq 2F-85",
            serial=f"URCap at {self.host}:{port}",
            backend="robotiq-urcap",
        )

    @property
    def identity(self) -> DeviceIdentity:
        """Model "Robotiq 2F-85", backend "robotiq-urcap"."""
        return self._identity

    # ------------------------------------------------------------------ transport
    def _open_socket(self) -> socket.socket:
        try:
            sock = socket.create_connection((self.host, self.port), timeout=self.timeout_s)
        except OSError as err:
            raise DeviceNotFound(
                f"cannot connect to the Robotiq URCap at {self.host}:{self.port} "
                f"({err.strerror or err}).",
                device=self.name,
                hint="Is the robot on and the Robotiq Grippers URCap installed? (It cannot "
                "run beside UR's Tool Communication Forwarder: with that one, use the "
                "modbus backend on socket://<robot>:54321.)",
            ) from None
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        sock.settimeout(self.timeout_s)
        return sock

    def _connect(self) -> None:
        self._sock = self._open_socket()

    def _disconnect(self) -> None:
        sock, self._sock = self._sock, None
        if sock is not None:
            try:
                sock.close()
            except OSError:
                pass

    def _exchange(self, line: str, *, expect_var: str | None) -> int | None:
        """Send one command line (``_io`` held) and read its reply: ``ack`` for a SET, the
        variable's value for a GET. A timed-out connection is dropped (a late reply would
        desynchronise it) and re-made on the next exchange."""
        if self._sock is None:
            try:
                self._sock = self._open_socket()
            except DeviceNotFound as err:
                raise DeviceDisconnected(err.detail, device=self.name, hint=err.hint) from None
        sock = self._sock
        try:
            sock.sendall(line.encode("ascii") + b"\n")
            reply = self._read_reply(sock, expect_var)
        except TimeoutError:
            self._disconnect()
            raise DeviceTimeout(
                f"no answer from the URCap at {self.host}:{self.port} within "
                f"{self.timeout_s:g} s to {line.split()[0]} "
                f"{line.split()[1]}.",
                device=self.name,
                hint="Is the gripper connected to the robot's tool port?",
            ) from None
        except OSError as err:
            self._disconnect()
            raise DeviceDisconnected(
                f"lost the link to {self.host}:{self.port} ({err}).",
                device=self.name,
                hint="Check the network cable.",
            ) from None
        if expect_var is None:
            if reply.strip() != b"ack":
                raise DeviceError(
                    f"the URCap refused {line!r} (reply {reply!r}).", device=self.name
                )
            return None
        if _ESTOP_REPLY.fullmatch(reply):
            raise DeviceError(
                f"the URCap answers {reply.strip().decode(errors='replace')!r} to {line!r}: "
                "the robot is in an emergency stop, so the gripper's state is unknown.",
                device=self.name,
                hint="Release the emergency stop and re-enable the arm on the teach pendant.",
            )
        m = _REPLY.fullmatch(reply)
        if m is None or m.group(1).decode() != expect_var:
            raise DeviceError(f"unexpected reply {reply!r} to {line!r}.", device=self.name)
        return int(m.group(2))

    def _read_reply(self, sock: socket.socket, expect_var: str | None) -> bytes:
        # Replies have no common terminator ("ack" has none, "POS 12" may end in "\n").
        buf = b""
        deadline = time.monotonic() + self.timeout_s
        while True:
            stripped = buf.strip()
            if expect_var is None:
                if stripped == b"ack" or (stripped and not b"ack".startswith(stripped)):
                    return buf
            elif _REPLY.fullmatch(buf):
                if buf.endswith(b"\n"):
                    return buf
                ready, _, _ = select.select([sock], [], [], 0.005)  # digits still coming?
                if not ready:
                    return buf
            elif stripped and not _PARTIAL.fullmatch(buf):
                return buf  # not a reply to a GET: let the caller report it
            if time.monotonic() > deadline:
                raise TimeoutError()
            chunk = sock.recv(256)
            if not chunk:
                raise ConnectionResetError("the URCap closed the connection")
            buf += chunk

    def _read_registers(self) -> Status:
        v = {name: self._exchange(f"GET {name}", expect_var=name) for name in _STATUS_VARS}
        return Status(
            gACT=bool(v["ACT"]),
            gGTO=bool(v["GTO"]),
            gSTA=v["STA"] & 3,
            gOBJ=v["OBJ"] & 3,
            gFLT=v["FLT"] & 0x0F,
            gPR=v["PRE"] & 0xFF,
            gPO=v["POS"] & 0xFF,
            gCU=0,
        )

    def _write_command(self, cmd: Command, fields: tuple[str, ...]) -> None:
        parts = []
        for field in fields:
            value = getattr(cmd, field)
            parts.append(f"{_VARS[field]} {int(value)}")
        self._exchange("SET " + " ".join(parts), expect_var=None)
