"""The UR3e arm through ur_rtde (``rtde_receive``, ``rtde_control``, ``dashboard_client``).

ur_rtde runs in a child process (:mod:`.rtde_worker`, driven through :mod:`.rtde_client`),
never in the app: a crash inside the C++ library (ur_rtde 1.6.5 can segfault when an
interface disconnects while another thread is inside it, or when a controller drops and
re-accepts RTDE at once) then ends only that worker, which the arm reports as a lost
connection; its constructors and destructors, which hold the GIL for up to 0.5 s, no
longer freeze the GUI. One worker serves one connection: :meth:`URArm.open` starts it,
:meth:`URArm.close` ends it, a lost link kills it, and the next ``open()`` starts afresh.

Connection: :meth:`URArm.open` first checks with a plain socket that the controller answers
on the dashboard (29999) and RTDE (30004) ports within ``connect_timeout_s`` (ur_rtde's own
connect can wait for the operating system's TCP timeout), then asks the dashboard whether
the robot is in Remote Control, then opens the receive and control interfaces. The control
interface uses ur_rtde's default flags (``FLAG_UPLOAD_SCRIPT``: ur_rtde sends its control
script to the controller; its remote-control check stays on), which is what a real UR3e
in Remote Control needs and what the emulator in ``spectrogui.devices.emulators.rtde``
answers. Both interfaces run at ``frequency_hz`` (default 125 Hz, not ur_rtde's e-Series
500 Hz: the GUI polls at 50 Hz and 500 Hz costs CPU for nothing).

Limits: the TCP target is checked against the :class:`WorkspaceBox` before anything is
sent. Speed and acceleration above the configured maxima are **clamped** to them (a safe
reduction the operator can read in ``last_clamp``); zero, negative or non-finite values are
refused with :class:`DeviceConfigError`.

Watchdog: after connecting, the controller's RTDE watchdog is armed (``watchdog_hz``,
default 2 Hz) and the worker kicks it; if the app or the worker dies or the network stalls
for longer than its period, the controller stops the program and the arm instead of
finishing the move.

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
from spectrogui.devices.workspace import WorkspaceBox

__all__ = ["ROBOT_MODES", "URArm"]

log = logging.getLogger(__name__)

DASHBOARD_PORT = 29999
RTDE_PORT = 30004

#: RTDE ``robot_mode`` values.
ROBOT_MODES = {
    -1: "no_controller",
    0: "disconnected",
    1: "confirm_safety",
    2: "booting",
    3: "power_off",
    4: "power_on",
    5: "idle",
    6: "backdrive",
    7: "running",
    8: "updating_firmware",
}

_REMOTE_HINT = "Switch the pendant to Remote Control (top right of the teach pendant)."
_PSTOP_HINT = (
    "Check the arm's surroundings, then release the protective stop (teach "
    "pendant, or Clear protective stop in the app)."
)
_ESTOP_HINT = "Release the emergency stop button, then re-enable the arm on the teach pendant."
_MOVING_SPEED = 1e-4  # m/s or rad/s above which the arm counts as moving


class URArm(Arm):
    """A UR3e (any e-Series UR) driven through ur_rtde, asynchronously.

    ``URArm(host, *, workspace=None, max_speed_m_s=0.25, max_acceleration_m_s2=1.2,
    name="arm", frequency_hz=125.0, connect_timeout_s=5.0, watchdog_hz=2.0)``.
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
        for port in (DASHBOARD_PORT, RTDE_PORT):
            try:
                with socket.create_connection((self.host, port), timeout=self.connect_timeout_s):
                    pass
            except OSError as err:
                raise self._err(
                    DeviceNotFound,
                    f"no UR controller answers at {self.host} (port {port}: "
                    f"{err.strerror or err}).",
                    hint="Check the IP address in the rig config, the network cable, and "
                    "that the controller is switched on.",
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
                hint=_REMOTE_HINT,
            )
        if "protective" in low:
            return self._err(DeviceFault, f"{doing} failed: {text}", hint=_PSTOP_HINT)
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
            if not info.get("remote"):
                raise self._err(
                    DeviceConfigError,
                    "the robot is in Local Control; programs from the network are refused.",
                    hint=_REMOTE_HINT,
                )
            worker.call("open_receive", host, self.frequency_hz, timeout_s=slow)
            link = worker.call("link", timeout_s=self.query_timeout_s)
            self._check_safety(link)
            worker.call("open_control", host, self.frequency_hz, timeout_s=slow)
            if not worker.call("c", "isProgramRunning", timeout_s=self.query_timeout_s):
                raise self._err(
                    DeviceError,
                    "the ur_rtde control script is not running on the controller.",
                    hint="Check the teach pendant for a popup, then reconnect.",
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

        The target is checked against the workspace box first (outside:
        :class:`DeviceConfigError`, nothing is sent); speed and acceleration are clamped to
        the configured maxima. Raises :class:`DeviceFault` in a protective or emergency
        stop, :class:`DeviceDisconnected` when the link is gone.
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
        ok = self._command("moveL", target.tolist(), v, a, True, what="moveL")
        if not ok:
            self._check_safety(self._link())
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
        ok = self._command(
            "moveJ", target.tolist(), float(speed), float(acceleration), True, what="moveJ"
        )
        if not ok:
            self._check_safety(self._link())
            raise self._err(DeviceError, "the controller refused the joint move.")

    def _check_safety(self, link: dict) -> None:
        """Raise :class:`DeviceFault` if ``link`` (a worker reply) shows an e-stop or a
        protective stop."""
        if link.get("estop"):
            self._state = DeviceState.FAULT
            raise self._err(DeviceFault, "is in an emergency stop.", hint=_ESTOP_HINT)
        if link.get("protective"):
            self._state = DeviceState.FAULT
            raise self._err(DeviceFault, "is in a protective stop.", hint=_PSTOP_HINT)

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
        link = self._link()
        if link.get("protective") or link.get("estop"):
            return
        self._command("stopL", dec, True, what="stopL")

    def state(self) -> ArmState:
        """Actual TCP pose (6,), joints (6,), moving (async move running or TCP/joint speed
        above 0.1 mm/s), protective/emergency stop and the robot mode name.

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
        if protective:
            mode = "protective_stop"
        elif estop:
            mode = "emergency_stop"
        else:
            mode = ROBOT_MODES.get(mode_id, f"mode {mode_id}")
        with self._lock:
            if self._state is not DeviceState.CLOSED:
                self._state = DeviceState.FAULT if (protective or estop) else DeviceState.OPEN
        return ArmState(
            tcp_pose=pose,
            joints=q,
            moving=bool(moving and not protective),
            protective_stop=protective,
            emergency_stop=estop,
            mode=mode,
            device_time_ns=time.monotonic_ns(),
        )

    def clear_protective_stop(self) -> None:
        """Release a protective stop through the dashboard (``unlock protective stop``) and
        restart the control script. Works on a closed arm too (then call :meth:`open`).

        Raises :class:`DeviceFault` for an emergency stop (release it at the robot) or if
        the controller keeps the stop; :class:`DeviceNotFound` if nothing answers.
        """
        is_open = self._state is not DeviceState.CLOSED and self._worker is not None
        if is_open and self._link().get("estop"):
            raise self._err(
                DeviceFault,
                "is in an emergency stop; it cannot be released remotely.",
                hint=_ESTOP_HINT,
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
        with self._lock:
            if self._state is DeviceState.FAULT:
                self._state = DeviceState.OPEN
