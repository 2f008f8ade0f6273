"""The UR3e arm through ur_rtde (``rtde_receive``, ``rtde_control``, ``dashboard_client``).

ur_rtde runs in a child process (:mod:`.rtde_worker`, driven through :mod:`.rtde_client`),
never in the app: a crash inside the C++ library (ur_rtde 1.6.5 can segfault when an
interface disconnects while another thread is inside it, or when a controller drops and
re-accepts RTDE at once) then ends only that worker, which the arm reports as a lost
connection; its constructors and destructors, which hold the GIL for up to 0.5 s, no
longer freeze the GUI. One worker serves one connection: :meth:`URArm.open` starts it,
:meth:`URArm.close` ends it, a lost link kills it, and the next ``open()`` starts afresh.

Connection: :meth:`URArm.open` first checks with a plain socket that the controller answers
on the dashboard (29999), script (30003: ur_rtde uploads its control script there) and RTDE
(30004) ports within ``connect_timeout_s`` (ur_rtde's own connect can wait for the
operating system's TCP timeout), then asks the dashboard whether the robot is in Remote
Control -- which it can tell only on PolyScope 5.6 and later 5.x; on older or other major
versions (10.x) the check is skipped, as ur_rtde's control interface skips it -- then opens
the receive and control interfaces. The control interface uses ur_rtde's default flags
(``FLAG_UPLOAD_SCRIPT``: ur_rtde sends its control script to the controller), which is what
a real UR3e needs and what the emulator in ``spectrogui.devices.emulators.rtde`` answers.
ur_rtde uses the lower RTDE input/output registers (0-23); another RTDE client or a fieldbus
(EtherNet/IP, PROFINET, Modbus) writing them collides with it: ``upper_range_registers=True``
moves ur_rtde to registers 24-47. Both interfaces run at ``frequency_hz`` (default 125 Hz,
not ur_rtde's e-Series 500 Hz: the GUI polls at 50 Hz and 500 Hz costs CPU for nothing).

Safety: robot mode, safety mode and safety status bits are read with every state; a
protective, emergency or safeguard stop, reduced mode, a safety violation or fault, and an
arm powered off or with brakes on each have their own message with what to do
(``ArmState.stop_reason``; a command is refused with :class:`DeviceFault` while one lasts).
A target is checked against the controller's own safety limits (``isPoseWithinSafetyLimits``)
before it is sent, and a move that ended without arriving (the program halted) is reported.

Limits: the TCP target is checked against the :class:`WorkspaceBox` before anything is
sent. Speed and acceleration above the configured maxima are **clamped** to them (a safe
reduction the operator can read in ``last_clamp``); zero, negative or non-finite values are
refused with :class:`DeviceConfigError`.

Watchdog: after connecting, the controller's RTDE watchdog is armed (``watchdog_hz``,
default 2 Hz) and the worker kicks it; if the app or the worker dies or the network stalls
for longer than its period, the controller stops the program and the arm instead of
finishing the move. Once tripped, the controller refuses moves until the control script is
sent again: the next command does that by itself (and arms the watchdog again), and
:attr:`URArm.notice` says that the watchdog had stopped the arm.

Never hang: every request to the worker has a deadline, and :meth:`URArm.state` declares
the link lost when an interface disconnected, the worker died or stopped answering, or the
controller timestamp has not advanced for ``stale_after_s`` (0.5 s), raising
:class:`DeviceDisconnected`. The hub (or the caller) reconnects with ``close()`` +
``open()``.
"""

from __future__ import annotations

import logging
import math
import socket
import threading
import time

import numpy as np

from spectrogui.devices.base import (
    Arm,
    ArmState,
    DeviceConfigError,
    DeviceDisconnected,
    DeviceError,
    DeviceFault,
    DeviceIdentity,
    DeviceNotFound,
    DeviceState,
    DeviceTimeout,
)
from spectrogui.devices.ur.rtde_client import RemoteError, RTDEWorkerProcess, WorkerDied
from spectrogui.devices.ur.safety import (
    ESTOP_HINT,
    PSTOP_HINT,
    REMOTE_HINT,
    ROBOT_MODES,
    SAFETY_BITS,
    stop_reason,
)
from spectrogui.devices.workspace import WorkspaceBox

__all__ = ["ROBOT_MODES", "URArm"]

log = logging.getLogger(__name__)

DASHBOARD_PORT = 29999
SCRIPT_PORT = 30003  # ur_rtde uploads its control script here
RTDE_PORT = 30004

_SCRIPT_HINT = (
    "The controller did not run ur_rtde's control script: check that the arm is powered on "
    "with brakes released, that port 30003 is open (PolyScope Settings > Security > "
    "Services), and that no other RTDE client or fieldbus uses the lower RTDE registers "
    "(upper_range_registers = true in the rig file moves ur_rtde to 24-47)."
)
_MOVING_SPEED = 1e-4  # m/s or rad/s above which the arm counts as moving
_RUNTIME_STOPPED = (0, 1)  # RTDE runtime_state STOPPING, STOPPED: no program runs


class URArm(Arm):
    """A UR3e (any e-Series UR) driven through ur_rtde, asynchronously.

    ``URArm(host, *, workspace=None, max_speed_m_s=0.25, max_acceleration_m_s2=1.2,
    name="arm", frequency_hz=125.0, connect_timeout_s=5.0, watchdog_hz=2.0,
    upper_range_registers=False)``.
    ``workspace`` is the box the TCP must stay in (None: no box, only the controller's own
    safety limits). ``watchdog_hz``: the controller's RTDE watchdog, kicked by the worker
    process; if the app or its worker dies, or the network stalls, for longer than
    1/``watchdog_hz`` s the controller stops the program and the arm (None or 0: off, a
    move then runs to its end). See the module docstring for connection, limits and
    link-loss behaviour.
    """

    stale_after_s = 0.5  # no new RTDE sample for this long = link lost
    command_timeout_s = 1.0  # deadline of an asynchronous ur_rtde command
    query_timeout_s = 1.0  # deadline of a state read; beyond it the worker counts as hung
    interfaces_timeout_s = 20.0  # ur_rtde's constructors wait for the controller's script

    def __init__(
        self,
        host: str,
        *,
        workspace: WorkspaceBox | None = None,
        max_speed_m_s: float = 0.25,
        max_acceleration_m_s2: float = 1.2,
        name: str = "arm",
        frequency_hz: float = 125.0,
        connect_timeout_s: float = 5.0,
        watchdog_hz: float | None = 2.0,
        upper_range_registers: bool = False,
    ) -> None:
        super().__init__(name)
        if not isinstance(host, str) or not host.strip():
            raise DeviceConfigError(
                f"the arm's host must be an IP address or name, got {host!r}.", device=name
            )
        for label, value in (
            ("max_speed_m_s", max_speed_m_s),
            ("max_acceleration_m_s2", max_acceleration_m_s2),
            ("frequency_hz", frequency_hz),
            ("connect_timeout_s", connect_timeout_s),
        ):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise DeviceConfigError(
                    f"{label} must be a positive number, got {value!r}.", device=name
                )
        if watchdog_hz is not None and not (
            isinstance(watchdog_hz, (int, float))
            and math.isfinite(watchdog_hz)
            and watchdog_hz >= 0
        ):
            raise DeviceConfigError(
                f"watchdog_hz must be 0 (off) or a positive number, got {watchdog_hz!r}.",
                device=name,
            )
        if workspace is not None and not isinstance(workspace, WorkspaceBox):
            raise DeviceConfigError(
                f"workspace must be a WorkspaceBox, got {workspace!r}.", device=name
            )
        self.host = host.strip()
        self.workspace = workspace
        self.max_speed_m_s = float(max_speed_m_s)
        self.max_acceleration_m_s2 = float(max_acceleration_m_s2)
        self.frequency_hz = float(frequency_hz)
        self.connect_timeout_s = float(connect_timeout_s)
        self.watchdog_hz = float(watchdog_hz) if watchdog_hz else None
        self.upper_range_registers = bool(upper_range_registers)
        #: True / False: what the dashboard said about Remote Control; None: it cannot say
        #: (PolyScope below 5.6, or 10.x), so the check was skipped.
        self.remote_control: bool | None = None
        #: The last thing the arm recovered from by itself (e.g. a watchdog trip), "" if none.
        self.notice = ""
        self._target: np.ndarray | None = None  # the last move's target, until it arrives
        self._saw_safety_stop = False  # a safety stop was seen since the script last started
        self._target_t = 0.0
        self._target_seen_moving = False
        #: (asked speed, asked acceleration, used speed, used acceleration) of the last
        #: move whose speed or acceleration was clamped, else None.
        self.last_clamp: tuple[float, float, float, float] | None = None
        self._lock = threading.RLock()  # guards _state and _worker
        self._worker: RTDEWorkerProcess | None = None
        self._stuck = False  # a control command timed out and may still be inside ur_rtde
        self._serial = ""
        self._firmware = ""
        self._last_ts: float | None = None
        self._last_ts_change = 0.0

    # -- identity / life cycle ---------------------------------------------------------------
    @property
    def identity(self) -> DeviceIdentity:
        """Model "UR3e", the controller's serial number and PolyScope version, "ur-rtde"."""
        return DeviceIdentity(
            kind="arm",
            model="UR3e",
            serial=self._serial or "unknown",
            backend="ur-rtde",
            firmware=self._firmware,
        )

    @property
    def worker_pid(self) -> int | None:
        """Process id of the ur_rtde worker of the open connection (None when closed)."""
        worker = self._worker
        return worker.pid if worker is not None else None

    def _err(self, cls, message: str, hint: str = "", **kw) -> DeviceError:
        err = cls(message, device=self.name, hint=hint, **kw)
        self.last_error = err
        return err

    def _probe(self) -> None:
        for port in (DASHBOARD_PORT, SCRIPT_PORT, RTDE_PORT):
            try:
                with socket.create_connection((self.host, port), timeout=self.connect_timeout_s):
                    pass
            except OSError as err:
                if port == DASHBOARD_PORT:
                    what = f"no UR controller answers at {self.host}"
                    hint = (
                        "Check the IP address in the rig config, the network cable, and "
                        "that the controller is switched on."
                    )
                else:
                    what = f"the UR controller at {self.host} does not accept port {port}"
                    hint = (
                        f"Port {port} ({'script upload' if port == SCRIPT_PORT else 'RTDE'}) "
                        "may be closed in PolyScope's Settings > Security > Services; "
                        "ur_rtde needs 29999, 30003 and 30004."
                    )
                raise self._err(
                    DeviceNotFound,
                    f"{what} (port {port}: {err.strerror or err}).",
                    hint=hint,
                ) from None

    def _map_error(
        self, err: BaseException, doing: str, *, connecting: bool = False
    ) -> DeviceError:
        text = str(err).strip() or type(err).__name__
        low = text.lower()
        if "remote control" in low:
            return self._err(
                DeviceConfigError,
                f"the robot is not in Remote Control ({text}).",
                hint=REMOTE_HINT,
            )
        if "protective" in low:
            return self._err(DeviceFault, f"{doing} failed: {text}", hint=PSTOP_HINT)
        if "control script" in low or "register" in low:
            return self._err(DeviceError, f"{doing} failed: {text}", hint=_SCRIPT_HINT)
        if any(
            k in low
            for k in (
                "could not connect",
                "verify the ip",
                "connection refused",
                "timeout",
                "timed out",
                "end of file",
                "eof",
                "broken pipe",
                "reset by peer",
                "not connected",
            )
        ):
            if connecting:
                return self._err(
                    DeviceNotFound,
                    f"could not connect to the UR controller at {self.host} while {doing}: {text}",
                    hint="Check the IP address and the network cable.",
                )
            return self._err(
                DeviceDisconnected,
                f"lost the connection to {self.host} while {doing}: {text}",
                hint="Check the network cable.",
            )
        return self._err(DeviceError, f"{doing} failed: {text}")

    def _start_worker(self) -> RTDEWorkerProcess:
        try:
            return RTDEWorkerProcess().start()
        except (WorkerDied, OSError) as err:
            raise self._err(
                DeviceError,
                f"could not start the ur_rtde worker process: {err}",
                hint="Check that ur-rtde is installed (pip install ur-rtde).",
            ) from None

    def open(self) -> None:
        """Start a worker and connect dashboard, receive and control interfaces.

        Raises :class:`DeviceNotFound` (nothing answers at ``host``),
        :class:`DeviceConfigError` (not in Remote Control), :class:`DeviceFault` (protective
        or emergency stop: release it first, e.g. with :meth:`clear_protective_stop`),
        :class:`DeviceTimeout` (the controller never finished the handshake), or
        :class:`DeviceError` with ur_rtde's message.
        """
        with self._lock:
            if self._state is not DeviceState.CLOSED:
                return
            self._probe()
            worker = self._start_worker()
            try:
                self._connect(worker)
            except BaseException:
                self._state = DeviceState.CLOSED  # _check_safety may have said FAULT
                worker.kill()
                raise
            self._worker, self._stuck = worker, False
            self._saw_safety_stop = False
            self.notice = ""
            self._last_ts = None
            self._last_ts_change = time.monotonic()
            self._state = DeviceState.OPEN
            self.last_error = None

    def _connect(self, worker: RTDEWorkerProcess) -> None:
        host, slow = self.host, self.connect_timeout_s + self.interfaces_timeout_s
        try:
            info = worker.call(
                "dashboard_info",
                host,
                int(self.connect_timeout_s * 1000),
                timeout_s=self.connect_timeout_s + 3.0,
            )
            if not info.get("connected"):
                raise self._err(
                    DeviceNotFound,
                    f"the dashboard server at {host} does not answer.",
                    hint="Is the controller booted?",
                )
            self._firmware, self._serial = info.get("firmware", ""), info.get("serial", "")
            self.remote_control = info.get("remote")
            if self.remote_control is False:
                raise self._err(
                    DeviceConfigError,
                    "the robot is in Local Control; programs from the network are refused.",
                    hint=REMOTE_HINT,
                )
            if self.remote_control is None:
                log.info(
                    "%s: PolyScope %s cannot report Remote Control; not checked",
                    self.name,
                    self._firmware or "?",
                )
            upper = self.upper_range_registers
            worker.call("open_receive", host, self.frequency_hz, upper, timeout_s=slow)
            link = worker.call("link", timeout_s=self.query_timeout_s)
            self._check_safety(link)
            worker.call("open_control", host, self.frequency_hz, upper, timeout_s=slow)
            if not worker.call("c", "isProgramRunning", timeout_s=self.query_timeout_s):
                raise self._err(
                    DeviceError,
                    "the ur_rtde control script is not running on the controller.",
                    hint=self._script_hint(),
                )
            self._arm_watchdog(worker)
        except TimeoutError as err:
            raise self._err(
                DeviceTimeout,
                f"the UR controller at {host} did not complete the connection ({err}).",
                hint="Check the teach pendant.",
            ) from None
        except WorkerDied as err:
            raise self._err(
                DeviceError,
                f"the ur_rtde worker ended while connecting to {host}: {err}.",
                hint="Try again; see the log.",
            ) from None
        except RemoteError as err:
            raise self._map_error(err, "connecting", connecting=True) from None

    def _script_hint(self) -> str:
        """What to check when the control script does not run (PolyScope X differs)."""
        major = self._firmware.strip().split(".")[0]
        if major.isdigit() and int(major) >= 10:
            return (
                "On PolyScope X (10.x) ur_rtde does not upload its control script: start "
                "the External Control program on the teach pendant, then reconnect."
            )
        return _SCRIPT_HINT

    def _arm_watchdog(self, worker: RTDEWorkerProcess) -> None:
        """Arm the controller's watchdog (again after a script restart)."""
        if self.watchdog_hz is not None and not worker.call(
            "start_watchdog", self.watchdog_hz, timeout_s=self.query_timeout_s
        ):
            raise self._err(
                DeviceError,
                "the controller refused to arm the RTDE watchdog.",
                hint="Reconnect the arm.",
            )

    def close(self) -> None:
        """Disconnect and end the worker. ur_rtde stops its control script as it
        disconnects, and the watchdog stops a program nobody kicks, so a move under way
        stops too. Idempotent."""
        with self._lock:
            self._state = DeviceState.CLOSED
            worker, self._worker = self._worker, None
        if worker is None:
            return
        if self._stuck or not worker.alive:
            worker.kill()  # never disconnect beside a call stuck inside ur_rtde
        else:
            worker.stop(grace_s=3.0)

    # -- link supervision --------------------------------------------------------------------
    def _ask(self, op: str, *args, what: str):
        """One quick request (a state read); a worker that is gone or hung = link lost."""
        self._require_open()
        worker = self._worker
        if worker is None:
            raise self._err(DeviceDisconnected, "is not connected.", hint="Reconnect the arm.")
        try:
            return worker.call(op, *args, timeout_s=self.query_timeout_s)
        except RemoteError as err:
            raise self._map_error(err, what) from None
        except TimeoutError:
            self._lost("the ur_rtde worker stopped answering")
        except WorkerDied as err:
            self._lost(f"the ur_rtde worker ended: {err}")

    def _link(self, link: dict | None = None) -> dict:
        """The worker's ``link`` reply, after checking the link is alive (else
        :class:`DeviceDisconnected`)."""
        if link is None:
            link = self._ask("link", what="checking the connection")
        alive = link.get("r_connected") and link.get("c_connected")
        if alive:
            ts, now = link.get("timestamp"), time.monotonic()
            if ts != self._last_ts:
                self._last_ts, self._last_ts_change = ts, now
            elif now - self._last_ts_change > self.stale_after_s:
                alive = False
        if not alive:
            self._lost()
        return link

    def _lost(self, why: str = ""):
        err = self._err(
            DeviceDisconnected,
            f"lost the connection to the UR controller at "
            f"{self.host}" + (f" ({why})." if why else "."),
            hint="Check the network cable and the controller; the app reconnects by itself.",
        )
        with self._lock:
            if self._state is not DeviceState.CLOSED:
                self._state = DeviceState.CLOSED
            worker, self._worker = self._worker, None
        if worker is not None:
            worker.kill()  # at once: nothing is left inside ur_rtde to race with
        raise err

    def _command(self, method: str, *args, what: str, timeout_s: float | None = None):
        """Run one control-interface command with a deadline, mapping every failure."""
        timeout_s = self.command_timeout_s if timeout_s is None else timeout_s
        worker = self._worker
        if worker is None:
            raise self._err(DeviceDisconnected, "is not connected.", hint="Reconnect the arm.")
        try:
            return worker.call("c", method, *args, timeout_s=timeout_s)
        except TimeoutError:
            self._stuck = True
            self._link()  # raises DeviceDisconnected if that is the reason
            raise self._err(
                DeviceTimeout,
                f"{what}: the controller did not answer within {timeout_s:g} s.",
                hint="Check the teach pendant.",
            ) from None
        except WorkerDied as err:
            self._lost(f"the ur_rtde worker ended: {err}")
        except RemoteError as err:
            raise self._map_error(err, what) from None

    # -- motion ----------------------------------------------------------------------------
    def _limits(self, speed, acceleration) -> tuple[float, float]:
        values = []
        for label, value, hi in (
            ("speed", speed, self.max_speed_m_s),
            ("acceleration", acceleration, self.max_acceleration_m_s2),
        ):
            try:
                v = float(value)
            except (TypeError, ValueError):
                v = float("nan")
            if not (math.isfinite(v) and v > 0):
                raise self._err(
                    DeviceConfigError, f"{label} must be a positive number, got {value!r}."
                )
            values.append(min(v, hi))
        v, a = values
        self.last_clamp = (
            (float(speed), float(acceleration), v, a)
            if (v, a) != (float(speed), float(acceleration))
            else None
        )
        return v, a

    def move_linear(self, pose, *, speed: float = 0.1, acceleration: float = 0.5) -> None:
        """Start a linear TCP move to ``pose`` (6,) (m, rad) at ``speed`` m/s; returns at once.

        The target is checked against the workspace box and then against the controller's
        safety limits (``isPoseWithinSafetyLimits``: reach and safety planes); outside
        either: :class:`DeviceConfigError`, nothing is sent. Speed and acceleration are
        clamped to the configured maxima. A control script the watchdog (or anything else)
        stopped is sent again first (see :attr:`notice`). Raises :class:`DeviceFault` in a
        safety stop (protective, emergency, safeguard, violation, fault, power off),
        :class:`DeviceDisconnected` when the link is gone.
        """
        try:
            target = np.asarray(pose, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            target = np.array([])
        if target.shape != (6,) or not np.all(np.isfinite(target)):
            raise self._err(
                DeviceConfigError,
                f"a pose is 6 finite numbers (x, y, z, rx, ry, rz), got {pose!r}.",
            )
        if self.workspace is not None:
            try:
                self.workspace.check(target)
            except DeviceConfigError as err:
                raise self._err(DeviceConfigError, err.detail, hint=err.hint) from None
        v, a = self._limits(speed, acceleration)
        self._check_safety(self._link())
        self._ensure_script()
        if not self._command(
            "isPoseWithinSafetyLimits", target.tolist(), what="checking the safety limits"
        ):
            # False also when the command itself failed: a stop that came meanwhile.
            self._explain_failed_command()
            raise self._err(
                DeviceConfigError,
                "the target "
                + ", ".join(f"{x:.3f}" for x in target[:3])
                + " m is outside the controller's safety limits (out of reach or past a "
                "safety plane); nothing was sent.",
                hint="Choose a pose inside the robot's safety configuration (PolyScope "
                "Safety > Planes, Tool position) and within its reach.",
            )
        ok = self._command("moveL", target.tolist(), v, a, True, what="moveL")
        if not ok:
            self._explain_failed_command()
            if not self._ask("c", "isProgramRunning", what="checking the control script"):
                raise self._err(
                    DeviceFault,
                    "the controller is not running the ur_rtde "
                    "control script, so it refused the move.",
                    hint="Clear any stop or popup on the pendant, then use Clear "
                    "protective stop (it restarts the script) or reconnect.",
                )
            raise self._err(
                DeviceError,
                "the controller refused the move.",
                hint="Check the teach pendant for a message.",
            )
        self._target, self._target_t = target, time.monotonic()
        self._target_seen_moving = False

    def _explain_failed_command(self, wait_s: float = 0.1) -> None:
        """A control command answered False: raise for what stopped the controller
        meanwhile (a safety stop, a stopped program), looking for ``wait_s`` while the
        receive side catches up; return when everything looks fine (the answer stands)."""
        deadline = time.monotonic() + wait_s
        while True:
            link = self._link()
            self._check_safety(link)
            runtime = link.get("runtime_state")
            if runtime is not None and int(runtime) in _RUNTIME_STOPPED:
                raise self._err(
                    DeviceFault,
                    "the control script stopped while the command ran.",
                    hint="Move again: the arm sends the script again by itself.",
                )
            if time.monotonic() >= deadline:
                return
            time.sleep(0.01)

    def _ensure_script(self) -> None:
        """Send the control script again when its program stopped without a safety stop
        (the RTDE watchdog, or a halt): after a trip the controller refuses every move
        until then. Arms the watchdog again and says so in :attr:`notice`."""
        link = self._link()
        self._check_safety(link)  # a stop that came since the caller looked: name it
        runtime = link.get("runtime_state")
        if runtime is not None and int(runtime) not in _RUNTIME_STOPPED:
            return  # read without the control interface: a kick inside it cannot block this
        if runtime is None and self._ask(
            "c", "isProgramRunning", what="checking the control script"
        ):
            return
        gap = 0.0
        if self.watchdog_hz is not None:
            gap = float(self._ask("kick_gap", what="checking the watchdog") or 0.0)
        if self.watchdog_hz is not None and gap > 1.0 / self.watchdog_hz:
            why = (
                f"the RTDE watchdog stopped the arm (no kick for {gap:.1f} s, more than its "
                f"{1.0 / self.watchdog_hz:g} s: the app or its ur_rtde worker stalled)"
            )
        elif self._saw_safety_stop:
            why = "the control script had stopped with the safety stop"
        else:
            why = (
                "the control script had stopped on the controller (a runtime error halted "
                "it, or it was stopped on the pendant)"
            )
        self._command("reuploadScript", what="re-sending the control script", timeout_s=5.0)
        deadline = time.monotonic() + 5.0
        while not self._ask("c", "isProgramRunning", what="checking the control script"):
            self._check_safety(self._link())  # a safety stop keeps any program from starting
            if time.monotonic() > deadline:
                raise self._err(
                    DeviceError,
                    f"{why}; sending the control script again did not start it.",
                    hint=self._script_hint(),
                )
            time.sleep(0.01)
        try:
            self._arm_watchdog(self._worker)
        except (TimeoutError, WorkerDied, RemoteError) as err:
            raise self._map_error(err, "arming the watchdog") from None
        self.notice = f"{why}; the control script was sent again."
        self._saw_safety_stop = False
        log.warning("%s: %s", self.name, self.notice)

    def move_joints(self, q, *, speed: float = 0.5, acceleration: float = 1.0) -> None:
        """Start a joint move to ``q`` (6,) rad at ``speed`` rad/s (leading axis); returns.

        No workspace check is possible without the arm's kinematics: use for known poses.
        """
        try:
            target = np.asarray(q, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            target = np.array([])
        if target.shape != (6,) or not np.all(np.isfinite(target)):
            raise self._err(
                DeviceConfigError, f"joints are 6 finite numbers in radians, got {q!r}."
            )
        for label, value in (("speed", speed), ("acceleration", acceleration)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise self._err(
                    DeviceConfigError, f"{label} must be a positive number, got {value!r}."
                )
        self._check_safety(self._link())
        self._ensure_script()
        self._target = None  # no Cartesian target to check arrival against
        ok = self._command(
            "moveJ", target.tolist(), float(speed), float(acceleration), True, what="moveJ"
        )
        if not ok:
            self._check_safety(self._link())
            raise self._err(DeviceError, "the controller refused the joint move.")

    def _safety(self, link: dict) -> tuple[str, str, str]:
        """(mode name, stop reason, hint) from a worker reply: :func:`safety.stop_reason`."""
        return stop_reason(link)

    def _check_safety(self, link: dict) -> None:
        """Raise :class:`DeviceFault` if ``link`` (a worker reply) shows anything that stops
        the arm (see :meth:`_safety`); reduced mode only logs (the arm moves, slower)."""
        mode, reason, hint = self._safety(link)
        if reason:
            self._state = DeviceState.FAULT
            self._saw_safety_stop = True
            raise self._err(DeviceFault, reason, hint=hint)
        if bool(int(link.get("safety_bits") or 0) >> SAFETY_BITS["reduced"] & 1):
            log.info("%s: the controller is in reduced mode (speeds are scaled down)", self.name)

    def stop(self, deceleration: float = 2.0) -> None:
        """Stop now: stopL at ``deceleration`` m/s^2, asynchronous (returns before standstill;
        poll :meth:`state` for ``moving``). In a protective stop the arm already stands."""
        try:
            dec = float(deceleration)
        except (TypeError, ValueError):
            dec = float("nan")
        if not (math.isfinite(dec) and dec > 0):
            raise self._err(
                DeviceConfigError, f"deceleration must be a positive number, got {deceleration!r}."
            )
        self._target = None  # stopping short is what was asked
        link = self._link()
        if self._safety(link)[1]:
            return  # a safety stop: the arm already stands
        self._command("stopL", dec, True, what="stopL")

    def state(self) -> ArmState:
        """Actual TCP pose (6,), joints (6,), moving (async move running or TCP/joint speed
        above 0.1 mm/s), the stop flags, the mode (robot mode name, or the safety stop's:
        "protective_stop", "safeguard_stop", "reduced", ...) and ``stop_reason``: one line
        naming what stopped the arm (a safety stop, or a move that ended short of its
        target) with what to do, "" while it may move.

        Raises :class:`DeviceDisconnected` within ``stale_after_s`` of the link going away.
        """
        snap = self._link(self._ask("snapshot", what="reading the arm state"))
        try:
            pose = np.asarray(snap["pose"], dtype=np.float64)
            q = np.asarray(snap["q"], dtype=np.float64)
            tcp_speed = float(np.linalg.norm(snap["tcp_speed"]))
            joint_speed = float(np.max(np.abs(snap["qd"])))
            protective, estop = bool(snap["protective"]), bool(snap["estop"])
            mode_id, progress = int(snap["mode"]), int(snap["progress"])
        except (KeyError, TypeError, ValueError) as err:
            raise self._map_error(err, "reading the arm state") from None
        moving = progress >= 0 or tcp_speed > _MOVING_SPEED or joint_speed > _MOVING_SPEED
        safety_mode, reason, hint = self._safety(snap)
        if safety_mode:
            mode = safety_mode
        elif int(snap.get("safety_mode") or 1) == 2:
            mode = "reduced"
        elif snap.get("runtime_state") is not None and int(snap["runtime_state"]) in (
            _RUNTIME_STOPPED
        ):
            mode = "program_stopped"  # e.g. the watchdog tripped: the next move restarts it
        else:
            mode = ROBOT_MODES.get(mode_id, f"mode {mode_id}")
        if reason:
            self._saw_safety_stop = True
            stop_reason = f"{reason.rstrip('.')}. {hint}"
            moving = moving and not (protective or estop or safety_mode == "safeguard_stop")
        else:
            stop_reason = self._ended_short(pose, moving)
        with self._lock:
            if self._state is not DeviceState.CLOSED:
                self._state = DeviceState.FAULT if reason else DeviceState.OPEN
        return ArmState(
            tcp_pose=pose,
            joints=q,
            moving=bool(moving and not protective),
            protective_stop=protective,
            emergency_stop=estop,
            mode=mode,
            device_time_ns=time.monotonic_ns(),
            stop_reason=stop_reason,
        )

    def _ended_short(self, pose: np.ndarray, moving: bool) -> str:
        """ "" unless the last move ended (standing still, its operation over) away from
        its target; then what happened. Judged once the arm was seen moving, or 0.5 s
        after the command (an accepted move starts well within that)."""
        target = self._target
        if target is None:
            return ""
        if moving:
            self._target_seen_moving = True
            return ""
        if not self._target_seen_moving and time.monotonic() - self._target_t < 0.5:
            return ""
        miss_mm = 1000.0 * float(np.linalg.norm(pose[:3] - target[:3]))
        if miss_mm <= 2.0:
            self._target = None  # arrived
            return ""
        return (
            f"the last move ended {miss_mm:.0f} mm short of its target: the controller "
            "halted it (unreachable, a singularity or a safety limit). Read the teach "
            "pendant's log, then move the arm again."
        )

    def clear_protective_stop(self) -> None:
        """Release a protective stop through the dashboard (``unlock protective stop``) and
        restart the control script. Works on a closed arm too (then call :meth:`open`).

        Raises :class:`DeviceFault` for an emergency stop (release it at the robot) or if
        the controller keeps the stop; :class:`DeviceNotFound` if nothing answers.
        """
        is_open = self._state is not DeviceState.CLOSED and self._worker is not None
        self._target = None  # the stop ended the move; the next one starts afresh
        if is_open and self._link().get("estop"):
            raise self._err(
                DeviceFault,
                "is in an emergency stop; it cannot be released remotely.",
                hint=ESTOP_HINT,
            )
        self._probe()
        worker = self._worker if is_open else self._start_worker()
        try:
            worker.call(
                "unlock",
                self.host,
                int(self.connect_timeout_s * 1000),
                timeout_s=self.connect_timeout_s + 3.0,
            )
        except TimeoutError:
            raise self._err(
                DeviceTimeout,
                "the dashboard did not answer the unlock request.",
                hint="Release the protective stop on the teach pendant.",
            ) from None
        except WorkerDied as err:
            raise self._err(
                DeviceError,
                f"the ur_rtde worker ended while releasing the protective stop: {err}.",
                hint="Try again.",
            ) from None
        except RemoteError as err:
            raise self._map_error(err, "releasing the protective stop") from None
        finally:
            if not is_open:
                worker.stop(grace_s=1.0)
        if not is_open:
            return
        deadline = time.monotonic() + 2.0
        while self._link().get("protective"):
            if time.monotonic() > deadline:
                raise self._err(
                    DeviceFault,
                    "the controller kept the protective stop.",
                    hint="Release it on the teach pendant (a stop can only be "
                    "released 5 s after it happened).",
                )
            time.sleep(0.01)
        if not self._ask("c", "isProgramRunning", what="checking the control script"):
            self._command("reuploadScript", what="re-sending the control script", timeout_s=5.0)
            deadline = time.monotonic() + 5.0
            while not self._ask("c", "isProgramRunning", what="checking the control script"):
                if time.monotonic() > deadline:
                    raise self._err(
                        DeviceFault,
                        "the control script did not restart after the protective stop.",
                        hint="Reconnect the arm.",
                    )
                time.sleep(0.01)
            try:
                self._arm_watchdog(self._worker)
            except (TimeoutError, WorkerDied, RemoteError) as err:
                raise self._map_error(err, "arming the watchdog") from None
        self._saw_safety_stop = False
        with self._lock:
            if self._state is DeviceState.FAULT:
                self._state = DeviceState.OPEN
