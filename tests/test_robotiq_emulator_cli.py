"""``python -m spectrogui.devices.emulators.robotiq``: runs standalone, serves a plain
pymodbus client and the URCap protocol, stops cleanly on SIGTERM, refuses bad options."""

from __future__ import annotations

import re
import socket
import subprocess
import sys
import time

from pymodbus import FramerType
from pymodbus.client import ModbusSerialClient

from spectrogui.devices.robotiq import registers as R

from .waiting import wait_for

MODULE = "spectrogui.devices.emulators.robotiq"


def start(*args: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", MODULE, *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def test_standalone_emulator_serves_modbus_and_urcap_until_sigterm():
    proc = start(
        "--host",
        "127.0.0.1",
        "--port",
        "0",
        "--socket-port",
        "0",
        "--object-width",
        "50",
        "--activation-s",
        "0.2",
    )
    try:
        first = proc.stdout.readline()
        second = proc.stdout.readline()
        m = re.match(r"modbus-rtu-over-tcp 127\.0\.0\.1:(\d+) \(device id 9\)", first)
        assert m, first + proc.stderr.read() if proc.poll() is not None else first
        modbus_port = int(m.group(1))
        m2 = re.match(r"urcap-text 127\.0\.0\.1:(\d+)", second)
        assert m2, second
        client = ModbusSerialClient(
            f"socket://127.0.0.1:{modbus_port}",
            framer=FramerType.RTU,
            baudrate=115200,
            timeout=1.0,
            retries=1,
        )
        assert client.connect()
        try:

            def status():
                rr = client.read_input_registers(R.STATUS_ADDRESS, count=3, device_id=9)
                assert not rr.isError(), rr
                return R.decode_status(rr.registers)

            assert not status().activated
            client.write_registers(R.COMMAND_ADDRESS, R.encode_command(R.Command()), device_id=9)
            client.write_registers(
                R.COMMAND_ADDRESS, R.encode_command(R.Command(rACT=True)), device_id=9
            )
            assert wait_for(lambda: status().activated, 3)
            client.write_registers(
                R.COMMAND_ADDRESS,
                R.encode_command(R.Command(rACT=True, rGTO=True, rPR=255, rSP=255, rFR=6)),
                device_id=9,
            )
            assert wait_for(lambda: status().gOBJ == 2, 3)  # stopped on the 50 mm object
            # gPO on a typical unit (3 open, 230 closed): 230 - 50 * 227 / 85
            assert status().gPO == 96
        finally:
            client.close()
        with socket.create_connection(("127.0.0.1", int(m2.group(1))), timeout=2) as s:
            s.sendall(b"GET OBJ\n")
            assert s.recv(64) == b"OBJ 2\n"
        proc.terminate()
        out, err = proc.communicate(timeout=10)
        assert proc.returncode == 0, err
        assert "stopped" in out
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()


def test_bad_options_exit_with_a_message():
    proc = start("--object-width", "120")
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 2
    assert "object width must be between 0 and 85 mm" in err
    assert "Traceback" not in err


def test_port_in_use_is_reported():
    with socket.socket() as held:
        held.bind(("127.0.0.1", 0))
        held.listen()
        port = held.getsockname()[1]
        t0 = time.monotonic()
        proc = start("--port", str(port))
        out, err = proc.communicate(timeout=30)
    assert proc.returncode == 2, (out, err)
    assert "cannot listen on 127.0.0.1" in err and "Traceback" not in err
    assert time.monotonic() - t0 < 30
