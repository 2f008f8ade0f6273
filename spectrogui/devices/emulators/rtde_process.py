"""Run the RTDE emulator in its own Python process, and command it from outside.

The ur_rtde constructors hold the GIL while they connect, so an emulator in the same
process as the client could not answer them: it always runs in a child process.
"""

from __future__ import annotations

import itertools
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time

from spectrogui.devices.emulators.rtde import CONTROL_PORT, DASHBOARD_PORT, RTDE_PORT, SCRIPT_PORTS

__all__ = ["EmulatorError", "RTDEEmulatorProcess", "pick_free_host"]

_counter = itertools.count()


class EmulatorError(RuntimeError):
    """The emulator process did not start, died, or refused a control command."""


def _port_free(host: str, port: int) -> bool:
    s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    try:
        s.bind((host, port))
        return True
    except OSError:
        return False
    finally:
        s.close()


def pick_free_host(prefix: str = "127.0.0.") -> str:
    """A loopback address ``127.0.0.x`` whose RTDE, dashboard, script and control ports are
    free.

    ``x`` is spread by process id and a counter so parallel test processes rarely try the
    same address; each candidate is checked by binding its ports.
    """
    base = os.getpid() * 37
    for _ in range(250):
        x = 2 + (base + next(_counter) * 7) % 252
        host = f"{prefix}{x}"
        if all(
            _port_free(host, p) for p in (RTDE_PORT, DASHBOARD_PORT, CONTROL_PORT, *SCRIPT_PORTS)
        ):
            return host
    raise EmulatorError("no free 127.0.0.x address for an RTDE emulator")


def _die_with_parent() -> None:  # pragma: no cover - runs in the child before exec
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except OSError:
        pass


class RTDEEmulatorProcess:
    """The emulator (:mod:`spectrogui.devices.emulators.rtde`) as a child process.

    ``RTDEEmulatorProcess(host="127.0.0.2", *, startup_timeout_s=10, control_port=29998,
    polyscope_version=None, safety_box=None)`` (``polyscope_version`` e.g. "5.4.3.77777";
    ``safety_box`` ``((x, y, z), (x, y, z))``; None: the emulator's defaults).
    :meth:`start` returns once the emulator listens; :meth:`stop` terminates and reaps it
    (SIGTERM, then SIGKILL after 5 s); it is a context manager. On Linux the child also
    gets SIGTERM if this process dies, so it never outlives its owner.

    Fault injection: :meth:`protective_stop`, :meth:`clear_protective_stop`,
    :meth:`emergency_stop`, :meth:`safeguard_stop`, :meth:`set_reduced`,
    :meth:`safety_violation`, :meth:`safety_fault`, :meth:`power_off`, :meth:`halt_script`,
    :meth:`set_safety_box`, :meth:`drop_connections`, :meth:`mute`,
    :meth:`set_remote_control`, :meth:`reset` (a fresh controller), :meth:`kill` (SIGKILL,
    a peer that dies), and :meth:`state` (pose, moving, commands).
    """

    def __init__(
        self,
        host: str = "127.0.0.2",
        *,
        startup_timeout_s: float = 10.0,
        control_port: int = CONTROL_PORT,
        polyscope_version: str | None = None,
        safety_box=None,
    ) -> None:
        self.host = host
        self.polyscope_version = polyscope_version
        self.safety_box = safety_box
        self.startup_timeout_s = float(startup_timeout_s)
        self.control_port = int(control_port)
        self._proc: subprocess.Popen | None = None
        self._reader: threading.Thread | None = None
        self._ready = threading.Event()
        self._output: list[str] = []

    @property
    def pid(self) -> int | None:
        """Process id of the running emulator, or None."""
        return self._proc.pid if self._proc is not None else None

    @property
    def running(self) -> bool:
        """True while the child process is alive."""
        return self._proc is not None and self._proc.poll() is None

    def start(self) -> RTDEEmulatorProcess:
        """Start the child and wait until it listens. Raises :class:`EmulatorError`."""
        if self.running:
            return self
        self._ready.clear()
        self._output = []
        cmd = [
            sys.executable,
            "-u",
            "-m",
            "spectrogui.devices.emulators.rtde",
            "--host",
            self.host,
            "--control-port",
            str(self.control_port),
        ]
        if self.polyscope_version is not None:
            cmd += ["--polyscope-version", str(self.polyscope_version)]
        if self.safety_box is not None:
            cmd += ["--safety-box", *(str(float(v)) for c in self.safety_box for v in c)]
        self._proc = subprocess.Popen(
            cmd,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            text=True,
            preexec_fn=_die_with_parent if sys.platform.startswith("linux") else None,
        )
        self._reader = threading.Thread(
            target=self._read_output, args=(self._proc,), name="rtde-emulator-output", daemon=True
        )
        self._reader.start()
        deadline = time.monotonic() + self.startup_timeout_s
        while not self._ready.wait(0.05):
            if self._proc.poll() is not None or time.monotonic() > deadline:
                out = "".join(self._output).strip()
                self.stop()
                raise EmulatorError(
                    f"RTDE emulator on {self.host} did not start: "
                    f"{out or 'no output before the timeout'}"
                )
        return self

    def _read_output(self, proc: subprocess.Popen) -> None:
        assert proc.stdout is not None
        for line in proc.stdout:
            self._output.append(line)
            if "ready on" in line:
                self._ready.set()
        proc.stdout.close()

    def _reap(self, timeout_s: float) -> None:
        proc = self._proc
        if proc is None:
            return
        try:
            proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        if self._reader is not None:
            self._reader.join(timeout=2.0)
            self._reader = None

    def stop(self) -> None:
        """Terminate the emulator (SIGTERM, SIGKILL after 5 s) and reap it. Idempotent."""
        proc = self._proc
        if proc is None:
            return
        if proc.poll() is None:
            proc.terminate()
        self._reap(5.0)
        self._proc = None

    def kill(self) -> None:
        """SIGKILL the emulator (a controller that dies without closing anything) and reap."""
        proc = self._proc
        if proc is None:
            return
        if proc.poll() is None:
            proc.kill()
        self._reap(5.0)
        self._proc = None

    def __enter__(self) -> RTDEEmulatorProcess:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    @property
    def output(self) -> str:
        """Everything the child printed so far."""
        return "".join(self._output)

    # -- control channel -----------------------------------------------------------------
    def command(self, line: str, timeout_s: float = 2.0) -> str:
        """Send one control-port command; return the reply after ``ok``. Raises on error."""
        if not self.running:
            raise EmulatorError(f"RTDE emulator on {self.host} is not running")
        try:
            with socket.create_connection((self.host, self.control_port), timeout=timeout_s) as s:
                s.sendall(line.encode() + b"\n")
                buf = b""
                while not buf.endswith(b"\n"):
                    chunk = s.recv(65536)
                    if not chunk:
                        break
                    buf += chunk
        except OSError as err:
            raise EmulatorError(
                f"RTDE emulator control port {self.host}:{self.control_port}: {err}"
            ) from err
        reply = buf.decode().strip()
        if not reply.startswith("ok"):
            raise EmulatorError(f"RTDE emulator refused {line!r}: {reply}")
        return reply[2:].strip()

    def protective_stop(self) -> None:
        """Trigger a protective stop (the arm halts, the control script stops)."""
        self.command("protective_stop")

    def emergency_stop(self) -> None:
        """Trigger an emergency stop."""
        self.command("emergency_stop")

    def clear_protective_stop(self) -> None:
        """Release protective and emergency stops from the emulator side."""
        self.command("clear")

    def drop_connections(self, seconds: float = 2.0) -> None:
        """Close every client connection and refuse new ones for ``seconds``."""
        self.command(f"drop {float(seconds)}")

    def mute(self, seconds: float = 2.0) -> None:
        """Send no RTDE data for ``seconds``, connections left open (a silent link)."""
        self.command(f"mute {float(seconds)}")

    def set_remote_control(self, on: bool) -> None:
        """What the dashboard answers to ``is in remote control``."""
        self.command("remote on" if on else "remote off")

    def safeguard_stop(self, on: bool = True) -> None:
        """Open (``on``) or reset a safeguard input: the arm and its program pause / resume."""
        self.command("safeguard on" if on else "safeguard off")

    def set_reduced(self, on: bool) -> None:
        """Reduced mode on or off."""
        self.command("reduced on" if on else "reduced off")

    def safety_violation(self) -> None:
        """A safety violation: the arm halts, the program stops."""
        self.command("violation")

    def safety_fault(self) -> None:
        """A safety system fault: the arm halts, the program stops."""
        self.command("fault")

    def power_off(self) -> None:
        """The arm is switched off (robot mode POWER_OFF)."""
        self.command("power_off")

    def halt_script(self) -> None:
        """The control program halts on a runtime error: a move ends short."""
        self.command("halt_script")

    def set_safety_box(self, lo, hi) -> None:
        """The TCP box of the controller's safety limits (m)."""
        self.command("safety_box " + " ".join(str(float(v)) for v in (*lo, *hi)))

    def set_version(self, version: str) -> None:
        """The PolyScope version the dashboard and RTDE report to the next connections."""
        self.command(f"version {version}")

    def reset(self) -> None:
        """A fresh controller: initial pose, no stops, no program, counters zero."""
        self.command("reset")

    def state(self) -> dict:
        """The emulator's robot: pose (6,), joints (6,), moving, stops, command ids seen."""
        return json.loads(self.command("state"))
