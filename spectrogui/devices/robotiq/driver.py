"""The behaviour both Robotiq 2F-85 drivers share, on top of two transport primitives.

A subclass supplies the transport: ``_connect``/``_disconnect``, ``_read_registers`` (one
fresh status read, decoded) and ``_write_command`` (send a command). This class adds

* a poll thread it owns (started by :meth:`open`, stopped by :meth:`close`) that reads the
  status ``poll_hz`` times a second, so the gripper never raises its 1 s no-communication
  fault and :meth:`status` returns the newest decoded status without a round trip;
* the activation routine, moves, stop and fault clearing with the Robotiq semantics
  (reset, rising edge of rACT, gSTA = 3 means activated);
* error reporting: device faults become :class:`DeviceFault` with the code and its meaning
  when a command is issued (and show in ``status().fault``/``fault_message``); a silent or
  lost link becomes :class:`DeviceTimeout` / :class:`DeviceDisconnected` from
  :meth:`status` within about ``timeout_s`` plus one poll period.

One lock (``_io``) serialises every exchange on the link: the poll thread and the command
methods (called from other threads) never interleave frames.
"""

from __future__ import annotations

import abc
import logging
import threading
import time

from spectrogui.devices.base import (
    MIN_GRIP_FORCE_N,
    PAPER_GRIP_FORCE_N,
    DeviceConfigError,
    DeviceDisconnected,
    DeviceError,
    DeviceNotFound,
    DeviceState,
    DeviceTimeout,
    Gripper,
    GripperStatus,
)
from spectrogui.devices.robotiq.registers import (
    MAJOR_FAULTS,
    Command,
    OpeningScale,
    Status,
    force_to_byte,
    mm_to_position,
    speed_to_byte,
)
from spectrogui.devices.robotiq.status import StatusTracker, check_move_args, fault_error

log = logging.getLogger(__name__)

__all__ = ["PolledRobotiqGripper"]

_ACTION_POLL_S = 0.02  # status polling while waiting for activation
_RESET_WAIT_S = 1.0  # how long a reset (rACT=0) may take to show as gACT=0
# The manual gives no bound for the activation routine (a few seconds on a free gripper);
# waiting generously is the safe side: giving up early leaves a gripper that finishes anyway.
ACTIVATION_TIMEOUT_S = 20.0


def _copy(err: DeviceError) -> DeviceError:
    """A fresh instance of a stored error (raising one instance twice grows its traceback)."""
    return type(err)(err.detail, device=err.device, hint=err.hint)


class PolledRobotiqGripper(Gripper):
    """A Robotiq 2F-85 reached through some transport, polled by a thread of its own.

    ``poll_hz`` must be at least 2 (the gripper faults after 1 s without a request);
    ``timeout_s`` is how long one exchange may take before it counts as no answer.
    ``scale``: this unit's position counts when fully open and closed (from the rig file,
    measured by :meth:`calibrate`); the default is a typical 2F-85.
    """

    #: False when the protocol does not report the motor current (current_ma is then 0).
    reports_current = True

    def __init__(
        self,
        name: str,
        *,
        timeout_s: float,
        poll_hz: float,
        where: str,
        scale: OpeningScale | None = None,
    ) -> None:
        super().__init__(name)
        try:
            ok = float(poll_hz) >= 2.0
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise DeviceConfigError(
                f"poll rate {poll_hz!r} Hz is too low.",
                device=name,
                hint="Poll at 2 Hz or more: the gripper faults after 1 s without a request.",
            )
        try:
            ok = 0.0 < float(timeout_s) <= 10.0
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise DeviceConfigError(
                f"timeout {timeout_s!r} s is outside 0-10 s.",
                device=name,
                hint="Use a timeout such as 0.5 s.",
            )
        self.timeout_s = float(timeout_s)
        self.poll_hz = float(poll_hz)
        self._where = where  # "socket://127.0.0.1:5020", "/dev/ttyUSB0", "host:63352"
        self._io = threading.Lock()  # one exchange on the link at a time
        self._state_lock = threading.Lock()
        self._latest: tuple[Status, int] | None = None
        self._link_error: DeviceError | None = None
        self._last_cmd = Command()
        self._tracker = StatusTracker(scale)
        self._poll_stop = threading.Event()
        self._poll_thread: threading.Thread | None = None

    @property
    def scale(self) -> OpeningScale:
        """This unit's position counts at its ends (see :meth:`calibrate`)."""
        return self._tracker.scale

    # ------------------------------------------------------------------ transport (subclass)
    @abc.abstractmethod
    def _connect(self) -> None:
        """Open the link; raise :class:`DeviceNotFound` with a helpful message."""

    @abc.abstractmethod
    def _disconnect(self) -> None:
        """Close the link (never raises)."""

    @abc.abstractmethod
    def _read_registers(self) -> Status:
        """One fresh status read (``_io`` held). Raises the DeviceError family."""

    @abc.abstractmethod
    def _write_command(self, cmd: Command, fields: tuple[str, ...]) -> None:
        """Send ``cmd`` (``_io`` held); ``fields`` names the ones this action changes, for
        protocols that set variables one by one. Raises the DeviceError family."""

    def _no_answer_hint(self) -> str:
        """What to check when nothing answers at open (a transport may say more)."""
        return "Check the gripper's power and cable and the address settings."

    # ------------------------------------------------------------------ life cycle
    def open(self) -> None:
        """Connect, check that the gripper answers, and start the poll thread.

        Raises :class:`DeviceNotFound` if the port cannot be opened or nothing answers.
        """
        if self.is_open:
            return
        self._connect()
        try:
            st = self._fresh_status()
        except DeviceError as err:
            self._disconnect()
            raise DeviceNotFound(
                f"no answer on {self._where} ({err.detail})",
                device=self.name,
                hint=self._no_answer_hint(),
            ) from None
        self._last_cmd = Command(rACT=st.gACT, rGTO=st.gGTO, rPR=st.gPR)
        self._tracker.reset()
        self._state = DeviceState.FAULT if st.gFLT else DeviceState.OPEN
        self._poll_stop = threading.Event()  # fresh: a late old thread must stay stopped
        self._poll_thread = threading.Thread(
            target=self._poll_loop, args=(self._poll_stop,), name=f"{self.name}-poll", daemon=True
        )
        self._poll_thread.start()

    def close(self) -> None:
        """Stop the poll thread and close the link. Safe to call twice. (Like the real
        gripper, a motion under way runs to its end.)"""
        self._poll_stop.set()
        thread, self._poll_thread = self._poll_thread, None
        if thread is not None and thread is not threading.current_thread():
            thread.join(self.timeout_s + 2.0)
        with self._io:
            self._disconnect()
        with self._state_lock:
            self._latest = None
            self._link_error = None
        self._state = DeviceState.CLOSED

    @property
    def poll_thread_alive(self) -> bool:
        """True while the poll thread runs (for tests and diagnostics)."""
        t = self._poll_thread
        return t is not None and t.is_alive()

    # ------------------------------------------------------------------ polling
    def _poll_loop(self, stop: threading.Event) -> None:
        period = 1.0 / self.poll_hz
        next_t = time.monotonic()
        while not stop.is_set():
            pause = 0.0
            try:
                self._fresh_status()
            except (DeviceDisconnected, DeviceNotFound) as err:
                self._set_link_error(err)
                pause = 0.2  # a refused connection fails at once: do not spin
            except DeviceError as err:
                self._set_link_error(err)
                pause = period
            except Exception as err:  # a bug must not end polling silently
                log.exception("%s: poll failed", self.name)
                self._set_link_error(
                    DeviceError(f"unexpected error while polling: {err}", device=self.name)
                )
                pause = 0.5
            # Never take the link straight back: threading.Lock is not fair, and a command
            # waiting for it (while a silent gripper makes every poll last timeout_s) must
            # get its turn.
            now = time.monotonic()
            next_t = max(next_t + period, now + max(pause, 0.002))
            if stop.wait(next_t - now):
                break

    def _set_link_error(self, err: DeviceError) -> None:
        with self._state_lock:
            self._link_error = err
        self.last_error = err

    def _fresh_status(self) -> Status:
        """Read the status now (one round trip) and make it the newest."""
        with self._io:
            st = self._read_registers()
        t = time.monotonic_ns()
        with self._state_lock:
            self._latest = (st, t)
            self._link_error = None
        if self._state is not DeviceState.CLOSED:
            self._state = DeviceState.FAULT if st.gFLT else DeviceState.OPEN
        return st

    def _write(self, cmd: Command, fields: tuple[str, ...]) -> None:
        with self._io:
            self._write_command(cmd, fields)
            self._last_cmd = cmd

    # ------------------------------------------------------------------ status
    def status(self) -> GripperStatus:
        """The newest status the poll thread read (no round trip), decoded.

        Raises :class:`DeviceTimeout` when the gripper stopped answering and
        :class:`DeviceDisconnected` when the link is gone (the poll thread keeps trying;
        the next good read makes this return again).
        """
        self._require_open()
        with self._state_lock:
            latest, err = self._latest, self._link_error
        if err is not None:
            raise _copy(err)
        if latest is None:
            st = self._fresh_status()
            latest = (st, time.monotonic_ns())
        st, t_ns = latest
        age_s = (time.monotonic_ns() - t_ns) / 1e9
        if age_s > max(1.0, 2.0 * self.timeout_s + 2.0 / self.poll_hz):
            raise DeviceTimeout(
                f"no status from {self._where} for {age_s:.1f} s.",
                device=self.name,
                hint="Check the gripper's power and cable.",
            )
        return self._tracker.convert(st, t_ns, current=self.reports_current)

    # ------------------------------------------------------------------ commands
    def _raise_fault(self, code: int) -> None:
        err = fault_error(code, self.name)
        self.last_error = err
        raise err

    def _reset_and_activate(self, timeout_s: float) -> None:
        """Reset (rACT=0), then a rising edge of rACT; wait for gSTA = 3."""
        self._write(Command(), ("rACT", "rGTO", "rATR"))
        deadline = time.monotonic() + _RESET_WAIT_S
        while self._fresh_status().gACT and time.monotonic() < deadline:
            time.sleep(_ACTION_POLL_S)
        self._tracker.reset()
        self._write(Command(rACT=True), ("rACT",))
        self._wait_activated(timeout_s)

    def _wait_activated(self, timeout_s: float) -> None:
        deadline = time.monotonic() + max(0.0, float(timeout_s))
        while True:
            st = self._fresh_status()
            if st.activated:
                return
            if st.gFLT in MAJOR_FAULTS:
                self._raise_fault(st.gFLT)
            if time.monotonic() >= deadline:
                raise DeviceTimeout(
                    f"activation did not finish within {timeout_s:g} s (the gripper may "
                    "still be finishing it).",
                    device=self.name,
                    hint="Check that nothing blocks the fingers, then activate again: a "
                    "routine still running is waited for, not restarted.",
                )
            time.sleep(_ACTION_POLL_S)

    def activate(self, timeout_s: float = ACTIVATION_TIMEOUT_S) -> None:
        """Run the activation routine (reset, then rACT=1) and block until gSTA = 3.

        Returns at once if already activated. Raises :class:`DeviceFault` while a major
        fault (0x0A-0x0F) is active (use :meth:`clear_fault`), :class:`DeviceTimeout` if the
        routine takes longer than ``timeout_s``.
        """
        self._require_open()
        st = self._fresh_status()
        if st.gFLT in MAJOR_FAULTS:
            self._raise_fault(st.gFLT)
        if st.activated and st.gFLT not in (0x05, 0x07):
            return
        if st.gACT and st.gSTA == 1 and not st.gFLT:  # already activating
            self._wait_activated(timeout_s)
            return
        self._reset_and_activate(timeout_s)

    def move(
        self, opening_mm: float, *, speed: float = 1.0, force_n: float = PAPER_GRIP_FORCE_N
    ) -> None:
        """Start moving to ``opening_mm`` (0..85) at ``speed`` (0..1) with grip force
        ``force_n`` (20..235 N, the 2F-85's scale); returns once the command is written.

        Raises :class:`DeviceConfigError` for values out of range, :class:`DeviceFault` with
        the gripper's code while it reports a fault, or code 0x07 (not activated: nothing
        is sent) / 0x05 (activation still running).
        """
        opening, spd, force = check_move_args(self.name, opening_mm, speed, force_n)
        self._require_open()
        cmd = Command(
            rACT=True,
            rGTO=True,
            rPR=mm_to_position(opening, self.scale),
            rSP=speed_to_byte(spd),
            rFR=force_to_byte(force),
        )
        fields = ("rPR", "rSP", "rFR", "rGTO")
        st = self._fresh_status()
        if st.gFLT:
            self._raise_fault(st.gFLT)
        if not st.activated:
            # Refuse here rather than provoke 0x07 on the gripper: a go-to in reset does
            # nothing but fault, and status() must not show a motion that cannot happen.
            self._raise_fault(0x05 if st.gACT else 0x07)
        self._write(cmd, fields)
        self._tracker.commanded(cmd.rFR)
        self._fresh_status()  # status() shows the motion as soon as move() returns

    def stop(self) -> None:
        """Stop the fingers where they are (rGTO=0; a grip already made is kept)."""
        self._require_open()
        st = self._fresh_status()
        last = self._last_cmd
        self._write(
            Command(rACT=st.gACT, rGTO=False, rPR=st.gPR, rSP=last.rSP, rFR=last.rFR), ("rGTO",)
        )
        self._fresh_status()

    def clear_fault(self, timeout_s: float = ACTIVATION_TIMEOUT_S) -> None:
        """Clear the gripper's fault the way the manual says for its code.

        * 0x0A-0x0F (major): reset and a rising edge of rACT, which re-runs activation (the
          fingers sweep their stroke: a held object drops). Blocks until activated.
        * not activated (0x07, or never activated): activate (nothing is held in reset).
        * 0x05 / 0x07 on an activated gripper, 0x09 (no communication): the standing
          command is sent again unchanged, so the gripper hears its master; no finger moves.
        * 0x08 (over temperature): nothing to send; it clears by itself once cool.

        Does nothing when there is no fault and the gripper is activated. Raises
        :class:`DeviceFault` when the fault is still there afterwards (0x08 while hot).
        """
        self._require_open()
        st = self._fresh_status()
        if st.gFLT in MAJOR_FAULTS:
            self._reset_and_activate(timeout_s)
            return
        if not st.activated:
            self.activate(timeout_s)
            return
        if not st.gFLT:
            return
        if st.gFLT != 0x08:
            last = self._last_cmd
            self._write(
                Command(rACT=True, rGTO=st.gGTO, rPR=st.gPR, rSP=last.rSP, rFR=last.rFR),
                ("rACT", "rGTO"),
            )
        st = self._fresh_status()
        if st.gFLT:
            self._raise_fault(st.gFLT)

    # ------------------------------------------------------------------ calibration
    def calibrate(self, timeout_s: float = 10.0) -> OpeningScale:
        """Measure this unit's position counts fully open and fully closed.

        Opens fully, reads gPO, closes fully at the minimum force, reads gPO, and opens
        again; the result becomes :attr:`scale` (store it in the rig file as
        ``open_count`` / ``closed_count``). Nothing may be between the fingers. Raises
        :class:`DeviceError` when they stop on something, :class:`DeviceTimeout` when a
        stroke does not end within ``timeout_s``; activates first if needed.
        """
        self._require_open()
        if not self._fresh_status().activated:
            self.activate()
        counts = []
        for request in (0, 255, 0):
            self._write(
                Command(rACT=True, rGTO=True, rPR=request, rSP=255, rFR=0),
                ("rPR", "rSP", "rFR", "rGTO"),
            )
            self._tracker.commanded(force_to_byte(MIN_GRIP_FORCE_N))
            st = self._wait_stroke(request, timeout_s)
            if st.gOBJ in (1, 2):
                raise DeviceError(
                    f"calibration stopped: the fingers touched something at position {st.gPO}.",
                    device=self.name,
                    hint="Remove everything from between the fingers and calibrate again.",
                )
            counts.append(st.gPO)
        scale = OpeningScale(open_count=counts[0], closed_count=counts[1])
        self._tracker.scale = scale
        return scale

    def _wait_stroke(self, request: int, timeout_s: float) -> Status:
        deadline = time.monotonic() + timeout_s
        time.sleep(_ACTION_POLL_S)
        while True:
            st = self._fresh_status()
            if st.gFLT:
                self._raise_fault(st.gFLT)
            if st.gGTO and st.gPR == request and st.gOBJ != 0:
                return st
            if time.monotonic() >= deadline:
                raise DeviceTimeout(
                    f"the fingers did not finish their stroke within {timeout_s:g} s.",
                    device=self.name,
                    hint="Check that nothing blocks the fingers.",
                )
            time.sleep(_ACTION_POLL_S)
