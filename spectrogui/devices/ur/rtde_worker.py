"""The child process that holds the ur_rtde interfaces of one arm connection.

ur_rtde is a C++ library: a bug in it (1.6.5 can crash when a controller drops and
re-accepts RTDE, or when an interface disconnects while another thread is inside it)
ends the process it runs in, and its constructors and destructors hold the GIL for up to
half a second. So the app never loads it: :class:`~spectrogui.devices.ur.rtde_client.
RTDEWorkerProcess` starts ``python -m spectrogui.devices.ur.rtde_worker``, which owns the
dashboard, receive and control interfaces and answers requests; if it crashes, the arm
reports a lost connection and the next ``open()`` starts a fresh worker.

Protocol, one JSON object per line: requests on stdin ``{"id": n, "op": name, "args": [...]}``,
replies on the original stdout ``{"id": n, "value": ...}`` or ``{"id": n, "error": [type,
message]}``; the first line is ``{"ready": true}`` (or ``{"ready": false, "error": ...}`` when
ur_rtde cannot be imported). ur_rtde's own console output goes to stderr. The worker exits
when stdin closes, which includes its parent dying.

Ops: ``dashboard_info(host, timeout_ms)``, ``unlock(host, timeout_ms)``,
``open_receive(host, hz, upper)``, ``open_control(host, hz, upper)`` (``upper``: use
the upper RTDE register range 24-47), ``r(method, *args)`` and
``c(method, *args)`` (a method of the receive / control interface), ``link()`` (connected
flags, controller timestamp, stop flags, robot mode, safety mode and safety status bits,
runtime state), ``snapshot()`` (that and the arm state in one
reply), ``start_watchdog(hz)``, ``kick_gap()`` (the longest pause between two watchdog kicks since
the last call), ``disconnect()``. Requests run on a thread each (ur_rtde
releases the GIL while it waits); calls into the control interface are serialised, as
ur_rtde expects.
"""

from __future__ import annotations

import json
import os
import sys
import threading
import time

__all__ = ["main"]


class _Worker:
    def __init__(self, out) -> None:
        import dashboard_client
        import rtde_control
        import rtde_receive

        self._modules = (dashboard_client, rtde_receive, rtde_control)
        self._out = out
        self._out_lock = threading.Lock()
        self._c_lock = threading.Lock()  # one call into the control interface at a time
        self.rtde_r = None
        self.rtde_c = None
        self._kick_stop = threading.Event()
        self._kicker: threading.Thread | None = None
        self._last_kick: float | None = None  # monotonic time of the last kick sent
        self._max_kick_gap = 0.0  # longest time between two kicks since last asked

    def reply(self, message: dict) -> None:
        data = (json.dumps(message) + "\n").encode()
        with self._out_lock:
            self._out.write(data)
            self._out.flush()

    # -- ops -------------------------------------------------------------------------------
    def op_dashboard_info(self, host: str, timeout_ms: int) -> dict:
        """Version, serial and Remote Control state. ``remote`` is None where the dashboard
        cannot tell: ``is in remote control`` exists on PolyScope 5.6 and later 5.x only
        (ur_rtde's ``isInRemoteControl()`` returns False elsewhere, and its control
        interface skips the check there)."""
        dash = self._modules[0].DashboardClient(host)
        try:
            dash.connect(int(timeout_ms))
            if not dash.isConnected():
                return {"connected": False}
            firmware = dash.polyscopeVersion()
            info = {"connected": True, "firmware": firmware, "serial": "", "remote": None}
            if _has_remote_query(firmware):
                try:
                    info["serial"] = dash.getSerialNumber()
                except RuntimeError:
                    pass
                info["remote"] = bool(dash.isInRemoteControl())
            return info
        finally:
            try:
                dash.disconnect()
            except RuntimeError:
                pass

    def op_unlock(self, host: str, timeout_ms: int) -> bool:
        dash = self._modules[0].DashboardClient(host)
        dash.connect(int(timeout_ms))
        try:
            return bool(dash.unlockProtectiveStop())
        finally:
            dash.disconnect()

    def op_open_receive(self, host: str, hz: float, upper: bool = False) -> bool:
        self.rtde_r = self._modules[1].RTDEReceiveInterface(host, float(hz), [], False, bool(upper))
        return True

    def op_open_control(self, host: str, hz: float, upper: bool = False) -> bool:
        control = self._modules[2].RTDEControlInterface
        flags = control.FLAG_UPLOAD_SCRIPT
        if upper:  # registers 24-47, clear of fieldbuses and other RTDE clients on 0-23
            flags = flags | control.FLAG_UPPER_RANGE_REGISTERS
        with self._c_lock:
            self.rtde_c = control(host, float(hz), flags)
        return True

    def op_r(self, method: str, *args):
        return getattr(self.rtde_r, method)(*args)

    def op_c(self, method: str, *args):
        with self._c_lock:
            return getattr(self.rtde_c, method)(*args)

    def op_snapshot(self) -> dict:
        r, c = self.rtde_r, self.rtde_c
        snap = self.op_link()
        if snap["r_connected"] and snap["c_connected"]:
            snap.update(
                pose=list(r.getActualTCPPose()),
                q=list(r.getActualQ()),
                tcp_speed=list(r.getActualTCPSpeed()),
                qd=list(r.getActualQd()),
                mode=int(r.getRobotMode()),
                # a read of the last received registers: no need to queue it
                # behind a command (or a watchdog kick) waiting for its answer
                progress=int(c.getAsyncOperationProgress()),
            )
        return snap

    def op_start_watchdog(self, hz: float) -> bool:
        """Arm the controller's watchdog at ``hz`` and kick it from this process 8 times per
        period: if this process dies or its link stalls, the controller stops the arm."""
        hz = float(hz)
        with self._c_lock:
            ok = bool(self.rtde_c.setWatchdog(hz))
            if ok:  # arming counts as the first kick
                self._last_kick, self._max_kick_gap = time.monotonic(), 0.0
        if ok and self._kicker is None:
            self._kicker = threading.Thread(
                target=self._kick,
                args=(1.0 / (8.0 * hz),),
                name="rtde-worker watchdog",
                daemon=True,
            )
            self._kicker.start()
        return ok

    def _kick(self, period_s: float) -> None:
        # Behind a command stuck inside ur_rtde the kicks stop, as they should (the
        # controller then stops the arm). No op holds the control lock while it waits on the
        # controller for long: moves are asynchronous, the state reads are lock-free, and
        # the one slow call, reuploadScript, runs after the program (and with it the
        # watchdog) has stopped; the arm arms the watchdog again afterwards.
        # A stopped program has no watchdog to kick, and kicking into it is what blocks:
        # ur_rtde's kick then waits (seconds) for a script that no longer answers, holding
        # the control interface from every other call.
        while not self._kick_stop.wait(period_s):
            now = time.monotonic()
            if self._last_kick is not None:  # a stall of this process shows here
                self._max_kick_gap = max(self._max_kick_gap, now - self._last_kick)
            r = self.rtde_r
            if r is not None and _quietly_value(r.getRuntimeState) in (0, 1):  # stopping/ped
                self._last_kick = None  # no program: no watchdog to starve
                continue
            with self._c_lock:
                c = self.rtde_c
                if c is not None:
                    _quietly(c.kickWatchdog)
                    done = time.monotonic()
                    if self._last_kick is not None:  # a stall inside the kick shows here
                        self._max_kick_gap = max(self._max_kick_gap, done - self._last_kick)
                    self._last_kick = done

    def op_kick_gap(self) -> float:
        """The longest time (s) between two watchdog kicks since the last call: longer
        than the watchdog's period means this process stalled and the watchdog tripped."""
        gap, self._max_kick_gap = self._max_kick_gap, 0.0
        return gap

    def op_link(self) -> dict:
        r, c = self.rtde_r, self.rtde_c
        link = {
            "r_connected": r is not None and bool(r.isConnected()),
            "c_connected": c is not None and bool(c.isConnected()),
        }
        if link["r_connected"]:
            link.update(
                timestamp=r.getTimestamp(),
                protective=bool(r.isProtectiveStopped()),
                estop=bool(r.isEmergencyStopped()),
                robot_mode=int(r.getRobotMode()),
                safety_mode=int(r.getSafetyMode()),
                safety_bits=int(r.getSafetyStatusBits()),
                runtime_state=int(r.getRuntimeState()),
            )
        return link

    def op_disconnect(self) -> bool:
        self._kick_stop.set()

        def control():
            with self._c_lock:
                if self.rtde_c is not None:
                    self.rtde_c.disconnect()

        # In parallel: each disconnect() sleeps 0.5 s inside ur_rtde.
        t = threading.Thread(target=_quietly, args=(control,), daemon=True)
        t.start()
        if self.rtde_r is not None:
            self.rtde_r.disconnect()
        t.join()
        return True

    # -- dispatch --------------------------------------------------------------------------
    def handle(self, request: dict) -> None:
        rid = request.get("id")
        try:
            fn = getattr(self, "op_" + str(request.get("op")))
            value = fn(*request.get("args", []))
            self.reply({"id": rid, "value": value})
        except BaseException as err:  # handed to the parent, which maps it
            self.reply({"id": rid, "error": [type(err).__name__, str(err)]})


def _has_remote_query(version: str) -> bool:
    """True for PolyScope 5.6 and later 5.x ("5.11.1.108318"), where the dashboard answers
    ``is in remote control``."""
    parts = [p for p in str(version).strip().split(".") if p.isdigit()]
    return len(parts) >= 2 and int(parts[0]) == 5 and int(parts[1]) >= 6


def _quietly_value(fn):
    try:
        return fn()
    except Exception:  # the link is already gone
        return None


def _quietly(fn) -> None:
    try:
        fn()
    except Exception:  # the link is already gone
        pass


def main() -> int:
    """Serve requests from stdin until it closes (see the module docstring)."""
    out = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)  # ur_rtde prints to std::cout: keep it off the protocol channel
    try:
        worker = _Worker(out)
    except ImportError as err:
        out.write((json.dumps({"ready": False, "error": str(err)}) + "\n").encode())
        out.flush()
        return 1
    worker.reply({"ready": True})
    for line in sys.stdin.buffer:
        try:
            request = json.loads(line)
        except ValueError:
            continue
        threading.Thread(
            target=worker.handle,
            args=(request,),
            daemon=True,
            name=f"rtde-worker {request.get('op')}",
        ).start()
    # stdin closed: the owner is done with this connection (or died). Disconnect politely,
    # but not for long: a call stuck inside the control interface would hold it forever.
    bye = threading.Thread(target=_quietly, args=(worker.op_disconnect,), daemon=True)
    bye.start()
    bye.join(2.0)
    # No interpreter shutdown: it would run the interfaces' C++ destructors (0.5 s each)
    # beside any thread still inside ur_rtde.
    os._exit(0)


if __name__ == "__main__":
    sys.exit(main())
