"""Round trip of one Robotiq status poll against the emulator on loopback.

Times N single FC04 reads of the three status registers (0x07D0..0x07D2) through the
driver's own pymodbus client (``RobotiqModbusGripper.read_status_registers``, RTU framing
over ``socket://``), and, side by side, the same read through a bare, stock
``pymodbus.client.ModbusSerialClient`` with no decode (the baseline), plus the floor: the
same RTU request frame written and its 11-byte reply read on a plain TCP socket. The
driver's poll thread runs at its minimum (2 Hz) so it hardly competes for the link.
Prints p50/p90/p99 in ms for each and the baseline/driver ratio.

    python bench/gripper_poll.py [--n N] [--json]

With --json the last line is one JSON object (``driver_p50_ms``, ``baseline_p50_ms``, ...).
"""

from __future__ import annotations

import argparse
import json
import socket
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402
from pymodbus import FramerType  # noqa: E402
from pymodbus.client import ModbusSerialClient  # noqa: E402
from pymodbus.framer.rtu import FramerRTU  # noqa: E402

from spectrogui.devices.emulators.robotiq import RobotiqEmulator  # noqa: E402
from spectrogui.devices.robotiq.modbus import RobotiqModbusGripper  # noqa: E402
from spectrogui.devices.robotiq.registers import STATUS_ADDRESS  # noqa: E402


def percentiles_ms(fn, n: int, warmup: int = 20) -> tuple[float, float, float]:
    """p50, p90, p99 of ``fn()`` over ``n`` calls, in ms."""
    for _ in range(warmup):
        fn()
    times = np.empty(n)
    for i in range(n):
        t0 = time.perf_counter_ns()
        fn()
        times[i] = time.perf_counter_ns() - t0
    p50, p90, p99 = np.percentile(times, [50, 90, 99]) / 1e6
    return float(p50), float(p90), float(p99)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=500, help="polls per measurement")
    ap.add_argument("--json", action="store_true", help="print one JSON line at the end")
    args = ap.parse_args(argv)

    with RobotiqEmulator(comm_timeout_s=None) as emu:
        url = f"socket://127.0.0.1:{emu.modbus_port}"

        grip = RobotiqModbusGripper(url, poll_hz=2.0)
        grip.open()
        try:
            driver = percentiles_ms(grip.read_status_registers, args.n)
        finally:
            grip.close()

        bare = ModbusSerialClient(url, framer=FramerType.RTU, baudrate=115200, timeout=1.0)
        bare.connect()
        try:
            baseline = percentiles_ms(
                lambda: bare.read_input_registers(STATUS_ADDRESS, count=3, device_id=9), args.n
            )
        finally:
            bare.close()

        frame = bytes([9, 4, STATUS_ADDRESS >> 8, STATUS_ADDRESS & 0xFF, 0, 3])
        frame += FramerRTU.compute_CRC(frame).to_bytes(2, "big")
        with socket.create_connection(("127.0.0.1", emu.modbus_port), timeout=1.0) as sock:
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)

            def raw():
                sock.sendall(frame)
                got = b""
                while len(got) < 11:
                    got += sock.recv(64)

            floor = percentiles_ms(raw, args.n)

    rows = [
        ("driver client (RobotiqModbusGripper)", driver),
        ("baseline: stock ModbusSerialClient", baseline),
        ("floor: raw TCP socket, same frame", floor),
    ]
    print(f"Robotiq status poll round trip, FC04 x3 registers, emulator on loopback, N={args.n}")
    print(f"{'':40s} {'p50 ms':>8s} {'p90 ms':>8s} {'p99 ms':>8s}")
    for label, (p50, p90, p99) in rows:
        print(f"{label:40s} {p50:8.3f} {p90:8.3f} {p99:8.3f}")
    ratio = baseline[0] / driver[0] if driver[0] > 0 else float("nan")
    print(
        f"baseline p50 / driver p50 = {ratio:.1f}x; at 50 Hz the driver's poll keeps the "
        f"link busy {driver[0] * 50 / 10:.1f} % of the time"
    )
    if args.json:
        print(
            json.dumps(
                {
                    "n": args.n,
                    "driver_p50_ms": driver[0],
                    "driver_p90_ms": driver[1],
                    "driver_p99_ms": driver[2],
                    "baseline_p50_ms": baseline[0],
                    "baseline_p90_ms": baseline[1],
                    "baseline_p99_ms": baseline[2],
                    "raw_socket_p50_ms": floor[0],
                    "raw_socket_p99_ms": floor[2],
                    "baseline_over_driver_p50": ratio,
                }
            )
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
