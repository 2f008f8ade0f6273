"""Robotiq 2F-85 over Modbus RTU: a USB-RS485 adapter, or RTU frames carried over TCP.

``RobotiqModbusGripper("/dev/ttyUSB0")`` talks to the gripper on a serial port (115200 8N1,
device id 9 by default). ``RobotiqModbusGripper("socket://192.168.1.10:54321")`` sends the
same RTU frames over TCP through pyserial's socket URL: UR e-Series tool-communication
forwarder, a serial-to-Ethernet bridge, or :class:`~spectrogui.devices.emulators.robotiq.
RobotiqEmulator` on loopback. Both go through ``pymodbus.client.ModbusSerialClient`` with the
RTU framer (status read with FC04 at 0x07D0, commands written with FC16 at 0x03E8). The 2016
manual lists FC03/06/16/23 and no FC04: when FC04 gets no answer (or "illegal function") at
the first read, the driver reads the status with FC03 from then on.

UR tool port (``socket://<robot>:54321``): the relay is UR's Tool Communication Forwarder
URCap, which conflicts with the Robotiq Grippers URCap (the 63352 backend,
:mod:`~spectrogui.devices.robotiq.urcap`): one or the other per robot. Set Tool I/O to
115200 baud, no parity, 1 stop bit, RX idle 1.5 / TX idle 3.5 characters, 24 V; PolyScope's
security settings (inbound connections) can block 54321.

Everything the two drivers share (poll thread, activation, faults, errors) is in
:class:`~spectrogui.devices.robotiq.driver.PolledRobotiqGripper`.
"""

from __future__ import annotations

import logging
import os
import select

from spectrogui.devices.base import (
    DeviceConfigError,
    DeviceDisconnected,
    DeviceError,
    DeviceIdentity,
    DeviceNotFound,
    DeviceTimeout,
)
from spectrogui.devices.robotiq.driver import PolledRobotiqGripper
from spectrogui.devices.robotiq.registers import (
    COMMAND_ADDRESS,
    REGISTER_COUNT,
    STATUS_ADDRESS,
    Command,
    OpeningScale,
    Status,
    decode_status,
    encode_command,
)

try:  # FIONREAD: bytes waiting on a socket (Linux, macOS)
    import fcntl
    import termios

    _FIONREAD = termios.FIONREAD
except (ImportError, AttributeError):  # pragma: no cover - Windows
    fcntl = None
    _FIONREAD = None

__all__ = ["RobotiqModbusGripper", "TOOL_PORT_HINT"]

log = logging.getLogger(__name__)

#: What to check when the UR tool-port relay (port 54321) does not answer.
TOOL_PORT_HINT = (
    "Port 54321 needs UR's Tool Communication Forwarder URCap, which cannot run beside the "
    "Robotiq Grippers URCap (use backend robotiq-urcap, port 63352, with that one). Set Tool "
    "I/O to 115200 baud, no parity, 1 stop bit, RX idle 1.5 / TX idle 3.5 chars, 24 V, and "
    "allow inbound connections on 54321 in PolyScope's security settings."
)


def _quiet_pymodbus() -> None:
    """Every pymodbus failure reaches the user as a DeviceError; pymodbus's own error lines
    (with 20-frame hex dumps, twice a second while a gripper is silent) are noise unless
    the application configured the logger itself."""
    logger = logging.getLogger("pymodbus.logging")
    if logger.level == logging.NOTSET:
        logger.setLevel(logging.CRITICAL)


def _client_class():
    """pymodbus's serial client, tuned for ``socket://`` URLs (imported on first use)."""
    from pymodbus.client import ModbusSerialClient

    class _RobotiqSerialClient(ModbusSerialClient):
        """``ModbusSerialClient`` whose ``socket://`` reads take one wake-up, not one per byte.

        pyserial's socket ``in_waiting`` says 1 whenever anything is waiting, so pymodbus
        reads a reply one byte per 1 ms poll (11 bytes: ~14 ms). Asking the socket how many
        bytes it holds (FIONREAD) gets the whole frame at once. Serial ports are unchanged.
        """

        def __init__(self, port: str, **kw) -> None:
            super().__init__(port, **kw)
            self._url_socket = port.startswith("socket://") and _FIONREAD is not None
            if self._url_socket:
                self._recv_interval = 0.0002

        def _in_waiting(self):
            sock = getattr(self.socket, "_socket", None) if self._url_socket else None
            if sock is None:
                return super()._in_waiting()
            buf = bytearray(4)
            fcntl.ioctl(sock.fileno(), _FIONREAD, buf)
            waiting = int.from_bytes(buf, "little")
            if waiting:
                return waiting
            # Readable with nothing to read is end-of-file: let read() report the disconnect.
            readable, _, _ = select.select([sock], [], [], 0)
            return 1 if readable else 0

    return _RobotiqSerialClient


class RobotiqModbusGripper(PolledRobotiqGripper):
    """Robotiq 2F-85 through pymodbus's serial client (Modbus RTU).

    ``port``: a serial device (``/dev/ttyUSB0``, ``/dev/serial/by-id/...``) or a pyserial URL
    ``socket://host:port`` (RTU over TCP). ``device_id``: the gripper's Modbus id (9).
    ``timeout_s``: how long one exchange may take. ``poll_hz``: status reads per second by
    the driver's own poll thread (keep well above 1 Hz: the gripper faults after 1 s
    without a request).

    Conventions (see :mod:`~spectrogui.devices.robotiq.registers`): opening 0..85 mm maps
    to positions between ``scale``'s open and closed counts (measured per unit with
    :meth:`calibrate`); ``speed`` 0..1 to rSP 0..255 (20..150 mm/s); force 20..235 N to rFR
    0..255 (the paper's "2.5 %" is rFR 6, about 25 N); ``current_ma`` is gCU * 10 mA;
    ``force_n`` is the commanded force while the fingers rest on an object (there is no
    force sensor).
    """

    def __init__(
        self,
        port: str,
        *,
        device_id: int = 9,
        baudrate: int = 115200,
        name: str = "gripper",
        timeout_s: float = 0.5,
        poll_hz: float = 50.0,
        scale: OpeningScale | None = None,
    ) -> None:
        if not isinstance(port, str) or not port.strip():
            raise DeviceConfigError(
                f"serial port {port!r} is not a port name.",
                device=name,
                hint="Use e.g. /dev/ttyUSB0 or socket://host:54321.",
            )
        if (
            isinstance(device_id, bool)
            or not isinstance(device_id, int)
            or not 1 <= device_id <= 247
        ):
            raise DeviceConfigError(
                f"Modbus device id {device_id!r} is outside 1-247.",
                device=name,
                hint="The 2F-85 ships with device id 9.",
            )
        if isinstance(baudrate, bool) or not isinstance(baudrate, int) or baudrate <= 0:
            raise DeviceConfigError(
                f"baud rate {baudrate!r} is not a positive integer.",
                device=name,
                hint="The 2F-85 talks at 115200 baud.",
            )
        self.port = port.strip()
        self.device_id = device_id
        self.baudrate = baudrate
        where = f"{self.port} (device id {device_id})"
        super().__init__(name, timeout_s=timeout_s, poll_hz=poll_hz, where=where, scale=scale)
        self._client = None
        self._read_fc: int | None = None  # 4 or 3 once known; None: try FC04, then FC03
        self._identity = DeviceIdentity(
            kind="gripper",
            model="Robotiq 2F-85",
            serial=f"id {device_id} on {self.port}",
            backend="modbus-rtu",
        )

    @property
    def identity(self) -> DeviceIdentity:
        """Model "Robotiq 2F-85", backend "modbus-rtu" (the gripper has no readable serial
        number over Modbus; the serial field names its id and port)."""
        return self._identity

    def _no_answer_hint(self) -> str:
        if self.port.startswith("socket://") and self.port.endswith(":54321"):
            return TOOL_PORT_HINT
        return "Check the gripper's power and cable, the baud rate and the device id."

    # ------------------------------------------------------------------ transport
    def _connect(self) -> None:
        from pymodbus import FramerType

        _quiet_pymodbus()
        client = _client_class()(
            self.port,
            framer=FramerType.RTU,
            baudrate=self.baudrate,
            bytesize=8,
            parity="N",
            stopbits=1,
            timeout=self.timeout_s,
            retries=0,
            name=self.name,
        )
        if not client.connect():
            client.close()
            if self.port.startswith("socket://"):
                hint = "Is the gripper forwarder (or emulator) running at that address? " + (
                    TOOL_PORT_HINT if self.port.endswith(":54321") else ""
                )
            elif not os.path.exists(self.port):
                hint = "That device does not exist: is the USB-RS485 adapter plugged in?"
            else:
                hint = "Is another program using it, and may this user open it (dialout group)?"
            raise DeviceNotFound(f"cannot open {self.port}.", device=self.name, hint=hint)
        self._client = client

    def _disconnect(self) -> None:
        self._read_fc = None
        client, self._client = self._client, None
        if client is not None:
            try:
                client.close()
            except Exception:  # noqa: BLE001 - closing a broken port must not fail
                pass

    def _call(self, what: str, fn):
        """Run one pymodbus request (``_io`` held), turning its failures into DeviceErrors."""
        from pymodbus.exceptions import ConnectionException, ModbusException, ModbusIOException

        client = self._client
        if client is None:
            raise DeviceDisconnected("is not open.", device=self.name, hint="Open it first.")
        try:
            response = fn(client)
        except ConnectionException:
            raise DeviceDisconnected(
                f"lost the link on {self.port} while {what}.",
                device=self.name,
                hint="Check the cable and the gripper's power.",
            ) from None
        except ModbusIOException:
            raise DeviceTimeout(
                f"no answer from device id {self.device_id} on {self.port} within "
                f"{self.timeout_s:g} s while {what}.",
                device=self.name,
                hint="Check the gripper's power and cable, the baud rate and the device id.",
            ) from None
        except ModbusException as err:
            raise DeviceError(
                f"Modbus error on {self.port} while {what}: {err}", device=self.name
            ) from None
        except OSError as err:
            raise DeviceDisconnected(
                f"lost the link on {self.port} while {what} ({err}).",
                device=self.name,
                hint="Check the cable.",
            ) from None
        if response.isError():
            raise DeviceError(
                f"the gripper refused {what} (Modbus exception code "
                f"{getattr(response, 'exception_code', '?')}).",
                device=self.name,
                hint="Check that the device id belongs to a Robotiq gripper.",
            )
        return response

    def _read_fn(self, fc: int):
        def read(c):
            fn = c.read_input_registers if fc == 4 else c.read_holding_registers
            return fn(STATUS_ADDRESS, count=REGISTER_COUNT, device_id=self.device_id)

        return read

    def _read_raw(self) -> list[int]:
        """One read of the three status registers (``_io`` held), FC04 or the FC03
        fallback (decided at the first read of a connection)."""
        if self._read_fc is None:
            try:
                rr = self._call("reading the status", self._read_fn(4))
                self._read_fc = 4
            except (DeviceTimeout, DeviceError) as err:
                if isinstance(err, DeviceDisconnected):
                    raise
                try:  # a 2016-manual gripper: FC03 only
                    rr = self._call("reading the status (FC03)", self._read_fn(3))
                except DeviceError:
                    raise err from None
                self._read_fc = 3
                log.info("%s: no FC04 answer; reading the status with FC03", self.name)
        else:
            rr = self._call("reading the status", self._read_fn(self._read_fc))
        if len(rr.registers) != REGISTER_COUNT:
            raise DeviceError(
                f"short status reply ({len(rr.registers)} registers).", device=self.name
            )
        return list(rr.registers)

    @property
    def status_function_code(self) -> int | None:
        """4 or 3: the Modbus function the status is read with (None before the first read)."""
        return self._read_fc

    def _read_registers(self) -> Status:
        return decode_status(self._read_raw())

    def _write_command(self, cmd: Command, fields: tuple[str, ...]) -> None:
        regs = encode_command(cmd)
        self._call(
            "sending a command",
            lambda c: c.write_registers(COMMAND_ADDRESS, regs, device_id=self.device_id),
        )

    def read_status_registers(self) -> list[int]:
        """One raw read of the three status registers (for diagnostics and bench/)."""
        self._require_open()
        with self._io:
            return self._read_raw()
