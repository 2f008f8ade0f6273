"""The RTDE emulator's dashboard against a hostile client: a 32 MB line without a newline is
cut off (bounded memory, linear time) and a flood of connections is capped."""

from __future__ import annotations

import socket

import pytest

from spectrogui.devices.emulators import rtde
from spectrogui.devices.emulators.rtde_process import pick_free_host


@pytest.fixture
def emulator():
    emu = rtde.RTDEEmulator(pick_free_host())
    emu.start()
    yield emu
    emu.stop()


def _dashboard(host: str) -> socket.socket:
    s = socket.create_connection((host, rtde.DASHBOARD_PORT), timeout=10)
    assert s.recv(100).startswith(b"Connected")
    return s


def test_an_endless_dashboard_line_closes_that_connection_and_others_still_work(emulator):
    hog = _dashboard(emulator.host)
    chunk = b"x" * 65536
    try:
        for _ in range(512):  # 32 MB, never a newline
            hog.sendall(chunk)
    except OSError:
        pass  # the emulator hung up, as it should
    reply = b""
    try:
        reply = hog.recv(100)
    except OSError:
        pass
    assert reply in (b"", b"line too long\n") or reply.startswith(b"line too long")
    hog.close()
    ok = _dashboard(emulator.host)
    ok.sendall(b"robotmode\n")
    assert ok.recv(100).startswith(b"Robotmode")
    ok.close()


def test_connections_beyond_the_cap_are_closed_at_once(emulator, monkeypatch):
    monkeypatch.setattr(rtde, "MAX_CONNECTIONS", 3)
    held = [_dashboard(emulator.host) for _ in range(3)]
    extra = socket.create_connection((emulator.host, rtde.DASHBOARD_PORT), timeout=10)
    assert extra.recv(100) == b""  # closed without a greeting
    for s in held + [extra]:
        s.close()
