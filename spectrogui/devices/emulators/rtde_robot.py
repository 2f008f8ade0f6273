"""The emulated UR e-Series controller behind the RTDE emulator's servers: motion, the
register protocol of ur_rtde's control script, robot and safety modes, the RTDE watchdog.

:class:`RobotModel` is what :mod:`spectrogui.devices.emulators.rtde` serves; it holds no
socket and no thread, so each behaviour can be read (and tested) on its own.

Control script protocol (ur_rtde; register numbers below are for the lower range, the upper
range adds 24 to each -- the emulator follows the range of the client's input recipe):
``output_int_register_0`` is 1
when ready for a command, 0 while a blocking command runs and 2 when done (until the client
writes command 0); ``input_int_register_0`` carries the command id (1 moveJ, 3 moveL, 33
stopL, 34 stopJ, 35 set watchdog, 36 is pose within safety limits, 255 stop script; other
ids are acknowledged without effect), ``input_double_register_0..7`` its arguments and
``input_int_register_1`` the asynchronous flag; ``output_int_register_1`` a command's
integer result (1 = within the safety limits); ``output_int_register_2`` is the async
operation status word (bit 15 running, bits 0-14 progress, bits 24-30 operation id).

Safety and modes (RTDE guide): robot mode 7 running, 5 idle (brakes on), 3 power off;
safety mode 1 normal, 2 reduced, 3 protective stop, 5 safeguard stop, 7 robot e-stop,
8 violation, 9 fault; ``safety_status_bits`` bit 0 normal, 1 reduced, 2 protective, 4
safeguard, 6 robot e-stop, 7 e-stopped, 8 violation, 9 fault, 10 stopped due to safety.

* A protective stop halts the arm at once and stops the program; released by the dashboard's
  ``unlock protective stop``, then the script must be sent again.
* A safeguard stop (a safety input: door switch, light curtain) pauses the program and the
  arm; while it lasts commands are not served. When the input is reset the program resumes
  and an interrupted move goes on.
* Reduced mode only flags the mode (the controller scales speeds down; moves still work).
* A safety violation or fault halts the arm and the program; it needs ``restart safety``.
* Power off: robot mode 3, no program runs; ``power on`` then ``brake release`` -> running.
* Safety limits (``safety_box``, the emulator's stand-in for safety planes, plus the
  UR3e's 0.5 m reach): ``is_within_safety_limits`` answers from them; a move that would
  leave them protective-stops the arm at the boundary.
* The watchdog (armed by ``setWatchdog(hz)``): when ``input_int_register_0`` goes unwritten
  for longer than 1/hz (the client's ``kickWatchdog`` writes it), the program stops and the
  arm brakes, as a controller's ``rtde_set_watchdog(..., "stop")`` does. Sending the script
  again starts a fresh program.
"""

from __future__ import annotations

import math
import threading
import time

import numpy as np

from spectrogui.devices.emulators.rtde_motion import Motion, Profile, path_length

__all__ = ["RobotModel", "parse_version", "REACH_M"]

# Command ids of ur_rtde's control script (rtde.h RobotCommand::Type)
CMD_NONE, CMD_MOVEJ, CMD_MOVEL, CMD_STOPL, CMD_STOPJ, CMD_STOP_SCRIPT = 0, 1, 3, 33, 34, 255
CMD_SET_WATCHDOG = 35  # rtde_set_watchdog on input_int_register_0, action "stop"
CMD_POSE_WITHIN_LIMITS = 36  # is_within_safety_limits(pose) -> output_int_register_1
READY, BUSY, DONE = 1, 0, 2

ROBOT_MODE_POWER_OFF, ROBOT_MODE_IDLE, ROBOT_MODE_RUNNING = 3, 5, 7
SAFETY_NORMAL, SAFETY_REDUCED, SAFETY_PROTECTIVE = 1, 2, 3
SAFETY_SAFEGUARD, SAFETY_ROBOT_ESTOP, SAFETY_VIOLATION, SAFETY_FAULT = 5, 7, 8, 9
RUNTIME_STOPPED, RUNTIME_PLAYING, RUNTIME_PAUSED = 1, 2, 4

#: The UR3e's reach from the base axis (m): targets farther away are unreachable.
REACH_M = 0.5


def parse_version(text: str) -> tuple[int, int, int, int]:
    """``"5.4.3.77777"`` -> (5, 4, 3, 77777); missing parts are 0."""
    parts = [int(p) for p in str(text).strip().split(".") if p.isdigit()]
    if not parts:
        raise ValueError(f"not a PolyScope version: {text!r}")
    parts = (parts + [0, 0, 0, 0])[:4]
    return parts[0], parts[1], parts[2], parts[3]


class RobotModel:
    """The emulated controller: ``RobotModel(initial_pose, *, safety_box=None)``.

    ``safety_box``: ``((x, y, z), (x, y, z))`` the TCP must stay in (None: only the reach).
    Thread-safe (one re-entrant lock); the servers call it from their threads.
    """

    def __init__(self, initial_pose, *, safety_box=None) -> None:
        self.lock = threading.RLock()
        self.initial_pose = np.array(initial_pose, dtype=np.float64)
        self.t_start = time.monotonic()
        self.remote = True
        #: First RTDE register of the script protocol: 0, or 24 when the client asks for
        #: the upper range (ur_rtde's FLAG_UPPER_RANGE_REGISTERS).
        self.register_offset = 0
        self.safety_box = None
        if safety_box is not None:
            self.set_safety_box(*safety_box)
        self.reset()

    def reset(self) -> None:
        """Back to the initial state: initial pose, no stop, no program, counters zero
        (remote control and the safety box are kept)."""
        with self.lock:
            pose = self.initial_pose.copy()
            self.motion = Motion("pose", pose, pose, Profile(0, 0, 1, 1, 1), time.monotonic())
            self.out_int = [0] * 48
            self.out_double = [0.0] * 48
            self.in_int = [0] * 48
            self.in_double = [0.0] * 48
            self.script_running = False
            self.protective = False
            self.estop = False
            self.safeguard = False
            self.reduced = False
            self.violation = False
            self.fault = False
            self.robot_mode = ROBOT_MODE_RUNNING
            self.op_id = 0
            self.async_change = 0
            self.async_running = False
            self.async_motion: Motion | None = None
            self.sync_done_at_end: Motion | None = None
            self.paused_move: tuple | None = None  # what a safeguard stop interrupted
            self.last_move: tuple | None = None  # (space, target, speed, acc) of the last move
            self.moves_started = 0
            self.commands: list[int] = []
            self.scripts_received = 0
            self.watchdog_hz: float | None = None  # armed by the client's setWatchdog
            self.watchdog_seen = 0.0  # last update of input_int_register_0 (monotonic s)
            self.watchdog_trips = 0
            self.script_halts = 0

    # -- limits ---------------------------------------------------------------------
    def set_safety_box(self, lo, hi) -> None:
        """The TCP box the safety configuration allows (m, base frame)."""
        lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
        if lo.shape != (3,) or hi.shape != (3,) or np.any(lo >= hi):
            raise ValueError(f"a safety box is two corners lo < hi, got {lo}, {hi}")
        with self.lock:
            self.safety_box = (lo, hi)

    def within_limits(self, pose) -> bool:
        """What ``is_within_safety_limits(pose)`` answers: reachable and inside the box."""
        xyz = np.asarray(pose, dtype=np.float64)[:3]
        if math.hypot(xyz[0], xyz[1]) > REACH_M or abs(xyz[2]) > REACH_M + 0.2:
            return False
        box = self.safety_box
        return box is None or bool(np.all(xyz >= box[0]) and np.all(xyz <= box[1]))

    # -- motion ---------------------------------------------------------------------
    def sample(self, now: float | None = None):
        """(pose, joints, path speed, moving) now; also finishes commands whose move ended
        and protective-stops a move that leaves the safety limits."""
        now = time.monotonic() if now is None else now
        with self.lock:
            pose, q, v, moving = self.motion.at(now)
            if moving and self.motion.space == "pose" and not self.within_limits(pose):
                self.protective_stop()  # C153-style limit violation: halt at the boundary
                pose, q, v, moving = self.motion.at(now)
            if not moving:
                if self.async_running and self.async_motion is self.motion:
                    self._set_async(False)
                if self.sync_done_at_end is self.motion:
                    self.sync_done_at_end = None
                    self.out_int[0] = DONE if self.in_int[0] != CMD_NONE else READY
            return pose, q, v, moving

    def _set_async(self, running: bool, progress: float = 0.0) -> None:
        self.async_running = running
        self.async_change = (self.async_change + 1) & 0xFF
        word = ((self.op_id & 0x7F) << 24) | (self.async_change << 16)
        if running:
            word |= 0x8000 | (int(max(0.0, min(1.0, progress)) * 0x7FFF) & 0x7FFF)
        self.out_int[2] = word

    def _start(self, space: str, target, speed: float, acc: float) -> Motion:
        now = time.monotonic()
        pose, q, v, _ = self.motion.at(now)
        start = q if space == "joints" else pose
        length = path_length(space, np.asarray(target) - start)
        # Carry on at the current speed only when continuing in the same direction.
        same = (
            self.motion.space == space
            and self.motion.length > 0
            and length > 0
            and float(np.dot(self.motion.unit, (np.asarray(target) - start) / length)) > 0.99
        )
        profile = Profile(length, v if same else 0.0, speed, acc, acc)
        self.motion = Motion(space, start, target, profile, now, rx_ry=(pose[3], pose[4]))
        self.moves_started += 1
        return self.motion

    def _decelerate(self, dec: float) -> Motion:
        now = time.monotonic()
        pose, q, v, moving = self.motion.at(now)
        m = self.motion
        if not moving or v <= 0 or m.length <= 0:
            here = q if m.space == "joints" else pose
            self.motion = Motion(m.space, here, here, Profile(0, 0, 1, 1, 1), now, m.rx_ry)
            return self.motion
        s_now = m.profile.sample(now - m.t0)[0]
        brake = v * v / (2 * max(1e-6, dec))
        start, end = m.point(s_now), m.point(min(m.length, s_now + brake))
        self.motion = Motion(
            m.space,
            start,
            end,
            Profile(path_length(m.space, end - start), v, v, dec, dec),
            now,
            m.rx_ry,
        )
        return self.motion

    def _halt(self) -> None:
        now = time.monotonic()
        pose, q, _, _ = self.motion.at(now)
        here = q if self.motion.space == "joints" else pose
        self.motion = Motion(
            self.motion.space, here, here, Profile(0, 0, 1, 1, 1), now, self.motion.rx_ry
        )

    # -- control script ---------------------------------------------------------------
    def script_received(self) -> None:
        """A program arrived on a script port: the control script starts and is ready."""
        with self.lock:
            self.scripts_received += 1
            if self._stopped_by_safety() or self.robot_mode != ROBOT_MODE_RUNNING:
                return  # a real controller refuses to run a program then
            self.script_running = True
            self.out_int[0] = READY if self.in_int[0] == CMD_NONE else DONE
            self.sync_done_at_end = None

    def _stopped_by_safety(self) -> bool:
        return self.protective or self.estop or self.violation or self.fault

    def stop_script(self) -> None:
        """The control script ends (stop command, dashboard stop, safety stop)."""
        with self.lock:
            self.script_running = False
            # What the output registers hold once a program stops the RTDE guide does not
            # say; 0 (not "ready") is the harsher case for a client waiting on them.
            self.out_int[0] = 0
            self.sync_done_at_end = None
            self.watchdog_hz = None  # the watchdog belongs to the program
            self.paused_move = None
            if self.async_running:
                self._set_async(False)

    def halt_script(self) -> None:
        """The program halts on a runtime error (a singularity mid-move, a target it
        cannot reach): the arm brakes and the program ends, a move ends short."""
        with self.lock:
            self.script_halts += 1
            self._decelerate(10.0)
            self.stop_script()

    def check_watchdog(self, now: float) -> None:
        """The controller's RTDE watchdog: when input_int_register_0 has not been written
        for longer than its period, the program stops and so does the arm."""
        with self.lock:
            hz = self.watchdog_hz
            if hz is None or not self.script_running or now - self.watchdog_seen <= 1.0 / hz:
                return
            self.watchdog_trips += 1
            self._decelerate(10.0)
            self.stop_script()

    def write_inputs(self, values: dict[str, object]) -> None:
        """Apply one input data package and run the command it carries, if any."""
        with self.lock:
            off = self.register_offset
            for name, value in values.items():
                kind, _, index = name.rpartition("_")
                if kind in ("input_int_register", "input_double_register"):
                    i = int(index) - off
                    if not 0 <= i < 24:
                        continue  # another range: not the script's
                    if kind == "input_int_register":
                        self.in_int[i] = int(value)
                    else:
                        self.in_double[i] = float(value)
            command = f"input_int_register_{off}"
            if command in values:
                self.watchdog_seen = time.monotonic()  # any write kicks the watchdog
                self._on_command(int(values[command]))

    def _on_command(self, cmd: int) -> None:
        if not self.script_running or self.safeguard:
            return  # no program, or paused by the safeguard stop: nothing is served
        if cmd == CMD_NONE:
            if self.out_int[0] == DONE:
                self.out_int[0] = READY
            return
        if self.out_int[0] != READY:
            return  # busy or done: the client clears (command 0) before the next one
        self.commands.append(cmd)
        d = self.in_double
        asynchronous = self.in_int[1] == 1
        if cmd in (CMD_MOVEL, CMD_MOVEJ):
            target = np.array(d[0:6], dtype=np.float64)
            speed, acc = max(1e-6, d[6]), max(1e-6, d[7])
            if cmd == CMD_MOVEL and math.hypot(target[0], target[1]) > REACH_M:
                self.halt_script()  # no inverse kinematics: the program halts at once
                return
            space = "joints" if cmd == CMD_MOVEJ else "pose"
            motion = self._start(space, target, speed, acc)
            self.last_move = (space, target, speed, acc)
            if asynchronous:
                self.op_id = (self.op_id + 1) & 0x7F
                self.async_motion = motion
                self._set_async(True, 0.0)
                self.out_int[0] = DONE
            else:
                if self.async_running:
                    self._set_async(False)
                self.out_int[0] = BUSY
                self.sync_done_at_end = motion
        elif cmd in (CMD_STOPL, CMD_STOPJ):
            dec = d[0] if d[0] > 0 else (10.0 if cmd == CMD_STOPL else 2.0)
            motion = self._decelerate(dec)
            if self.async_running:
                self._set_async(False)
            if asynchronous or motion.profile.duration <= 0:
                self.out_int[0] = DONE
            else:
                self.out_int[0] = BUSY
                self.sync_done_at_end = motion
        elif cmd == CMD_STOP_SCRIPT:
            self._decelerate(10.0)
            self.stop_script()
        elif cmd == CMD_SET_WATCHDOG:
            self.watchdog_hz = d[0] if d[0] > 0 else None  # min frequency, Hz
            self.watchdog_seen = time.monotonic()
            self.out_int[0] = DONE
        elif cmd == CMD_POSE_WITHIN_LIMITS:
            self.out_int[1] = 1 if self.within_limits(d[0:6]) else 0
            self.out_int[0] = DONE
        else:
            self.out_int[0] = DONE  # acknowledged, no effect in the emulator

    # -- safety ---------------------------------------------------------------------
    def protective_stop(self) -> None:
        """Protective stop: halt at once, stop the program, flag the safety state."""
        with self.lock:
            self._halt()
            self.protective = True
            self.stop_script()

    def emergency_stop(self) -> None:
        """Emergency stop: as a protective stop, with the e-stop flags."""
        with self.lock:
            self._halt()
            self.estop = True
            self.stop_script()

    def safeguard_stop(self, on: bool) -> None:
        """A safeguard input opens (``on``: the arm and the program pause) or is reset (the
        program resumes; a move it interrupted goes on)."""
        with self.lock:
            if on and not self.safeguard:
                if self.motion.at(time.monotonic())[3] and self.last_move is not None:
                    self.paused_move = self.last_move
                self._halt()
                self.safeguard = True
            elif not on and self.safeguard:
                self.safeguard = False
                paused, self.paused_move = self.paused_move, None
                if paused is not None and self.script_running:
                    space, target, speed, acc = paused
                    motion = self._start(space, target, speed, acc)
                    if self.async_running:
                        self.async_motion = motion

    def set_reduced(self, on: bool) -> None:
        """Reduced mode (a safety input or plane): flagged, moves still run."""
        with self.lock:
            self.reduced = bool(on)

    def safety_violation(self) -> None:
        """A safety violation (e.g. a safety checksum mismatch): halt, program stopped."""
        with self.lock:
            self._halt()
            self.violation = True
            self.stop_script()

    def safety_fault(self) -> None:
        """A safety system fault: halt, program stopped."""
        with self.lock:
            self._halt()
            self.fault = True
            self.stop_script()

    def restart_safety(self) -> None:
        """The dashboard's ``restart safety``: clears a violation or fault; the arm comes
        back powered off, as on a real controller."""
        with self.lock:
            if self.violation or self.fault:
                self.violation = self.fault = False
                self.robot_mode = ROBOT_MODE_POWER_OFF

    def power_off(self) -> None:
        """The arm is switched off (robot mode 3): the program stops."""
        with self.lock:
            self._halt()
            self.robot_mode = ROBOT_MODE_POWER_OFF
            self.stop_script()

    def power_on(self) -> None:
        """``power on``: robot mode 5 (idle, brakes on)."""
        with self.lock:
            if self.robot_mode == ROBOT_MODE_POWER_OFF:
                self.robot_mode = ROBOT_MODE_IDLE

    def brake_release(self) -> None:
        """``brake release``: from idle to running."""
        with self.lock:
            if self.robot_mode == ROBOT_MODE_IDLE:
                self.robot_mode = ROBOT_MODE_RUNNING

    def unlock_protective_stop(self) -> bool:
        """Release a protective stop (not an e-stop); True if one was released."""
        with self.lock:
            was = self.protective
            self.protective = False
            return was

    def clear(self) -> None:
        """Release protective, emergency and safeguard stops, violations and faults (the
        operator's reset)."""
        with self.lock:
            self.protective = False
            self.estop = False
            self.violation = self.fault = False
            self.safeguard_stop(False)

    def safety(self) -> tuple[int, int]:
        """(safety_mode, safety_status_bits) now."""
        bits = 0
        if self.estop:
            bits |= (1 << 6) | (1 << 7) | (1 << 10)
            mode = SAFETY_ROBOT_ESTOP
        elif self.violation:
            bits |= (1 << 8) | (1 << 10)
            mode = SAFETY_VIOLATION
        elif self.fault:
            bits |= (1 << 9) | (1 << 10)
            mode = SAFETY_FAULT
        elif self.protective:
            bits |= (1 << 2) | (1 << 10)
            mode = SAFETY_PROTECTIVE
        elif self.safeguard:
            bits |= (1 << 4) | (1 << 10)
            mode = SAFETY_SAFEGUARD
        elif self.reduced:
            bits |= 1 << 1
            mode = SAFETY_REDUCED
        else:
            bits |= 1
            mode = SAFETY_NORMAL
        if self.protective and mode != SAFETY_PROTECTIVE:
            bits |= 1 << 2
        return mode, bits

    # -- RTDE outputs -----------------------------------------------------------------
    def outputs(self) -> dict[str, object]:
        """The values of every output variable the emulator knows, now."""
        now = time.monotonic()
        pose, q, v, moving = self.sample(now)
        with self.lock:
            if self.async_running and self.async_motion is self.motion:
                self._set_async(True, self.motion.progress(now))
            m = self.motion
            speed6 = (m.unit * v) if m.length > 0 else np.zeros(6)
            if m.space == "joints":
                qd, tcp_speed = speed6, np.zeros(6)
            else:
                qd, tcp_speed = np.zeros(6), speed6
            safety_mode, safety_bits = self.safety()
            robot_status = (1 if self.robot_mode >= ROBOT_MODE_IDLE else 0) | (
                2 if self.script_running else 0
            )
            if self.safeguard and self.script_running:
                runtime = RUNTIME_PAUSED
            else:
                runtime = RUNTIME_PLAYING if self.script_running else RUNTIME_STOPPED
            values = {
                "timestamp": now - self.t_start,
                "actual_q": q,
                "target_q": q,
                "actual_qd": qd,
                "target_qd": qd,
                "actual_TCP_pose": pose,
                "target_TCP_pose": pose,
                "actual_TCP_speed": tcp_speed,
                "target_TCP_speed": tcp_speed,
                "robot_mode": self.robot_mode,
                "joint_mode": [253] * 6,
                "safety_mode": safety_mode,
                "safety_status": safety_mode,
                "runtime_state": runtime,
                "robot_status_bits": robot_status,
                "safety_status_bits": safety_bits,
                "speed_scaling": 0.5 if self.reduced else 1.0,
                "target_speed_fraction": 1.0,
                "actual_main_voltage": 48.0,
                "actual_robot_voltage": 48.0 if self.robot_mode != ROBOT_MODE_POWER_OFF else 0.0,
                "actual_robot_current": 0.8 if moving else 0.4,
                "joint_temperatures": [30.0] * 6,
                "actual_joint_voltage": [47.5] * 6,
                "actual_tool_accelerometer": [0.0, 0.0, -9.81],
                "elbow_position": [0.0, 0.0, 0.0],
                "elbow_velocity": [0.0, 0.0, 0.0],
                "actual_execution_time": 0.5,
                "payload": 0.9,
                "payload_cog": [0.0, 0.0, 0.05],
                "tool_temperature": 32.0,
            }
            off = self.register_offset
            for i in range(48):
                j = i - off
                inside = 0 <= j < 24
                values[f"output_int_register_{i}"] = self.out_int[j] if inside else 0
                values[f"output_double_register_{i}"] = self.out_double[j] if inside else 0.0
                values[f"input_int_register_{i}"] = self.in_int[j] if inside else 0
                values[f"input_double_register_{i}"] = self.in_double[j] if inside else 0.0
            return values

    def summary(self) -> dict[str, object]:
        """What the control port's ``state`` command reports."""
        pose, q, v, moving = self.sample()
        with self.lock:
            return {
                "pose": [float(x) for x in pose],
                "joints": [float(x) for x in q],
                "moving": bool(moving),
                "speed": float(v),
                "protective_stop": self.protective,
                "emergency_stop": self.estop,
                "safeguard_stop": self.safeguard,
                "safety_mode": self.safety()[0],
                "robot_mode": self.robot_mode,
                "script_running": self.script_running,
                "moves_started": self.moves_started,
                "commands": list(self.commands[-50:]),
                "scripts_received": self.scripts_received,
                "script_halts": self.script_halts,
                "remote": self.remote,
                "watchdog_hz": self.watchdog_hz,
                "watchdog_trips": self.watchdog_trips,
                "register_offset": self.register_offset,
            }
