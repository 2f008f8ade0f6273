"""The app's handle on a :mod:`~spectrogui.devices.ur.rtde_worker` child process.

:class:`RTDEWorkerProcess` starts the worker, sends it requests from any thread and waits
for each answer with a deadline, and ends it (politely with :meth:`stop`, at once with
:meth:`kill`). When the worker dies (a crash inside ur_rtde, a kill), every waiting call
and every later one raises :class:`WorkerDied`; the process it belonged to is unaffected.
"""

from __future__ import annotations

import itertools
import json
import subprocess
import threading

from spectrogui.python_child import module_command

__all__ = ["RemoteError", "WorkerDied", "RTDEWorkerProcess"]


class WorkerDied(RuntimeError):
    """The worker process ended (crashed, killed, or ur_rtde missing)."""


class RemoteError(RuntimeError):
    """An exception raised inside the worker; ``kind`` is its type name there."""

    def __init__(self, kind: str, message: str) -> None:
        super().__init__(message)
        self.kind = kind


class _Slot:
    __slots__ = ("done", "reply")

    def __init__(self) -> None:
        self.done = threading.Event()
        self.reply: dict | None = None


class RTDEWorkerProcess:
    """One ur_rtde worker child: ``start()``, ``call(op, *args, timeout_s=)``, ``stop()``.

    Owns the child and the thread that reads its replies; :meth:`stop` and :meth:`kill`
    reap both. Thread-safe.
    """

    def __init__(self, *, startup_timeout_s: float = 15.0) -> None:
        self.startup_timeout_s = float(startup_timeout_s)
        self._proc: subprocess.Popen | None = None
        self._reader: threading.Thread | None = None
        self._ids = itertools.count(1)
        self._pending: dict[int, _Slot] = {}
        self._lock = threading.Lock()  # guards _pending, _dead and writes to stdin
        self._dead: str | None = None
        self._ready = _Slot()

    @property
    def pid(self) -> int | None:
        """Process id of the worker, or None before :meth:`start`."""
        return self._proc.pid if self._proc is not None else None

    @property
    def alive(self) -> bool:
        """True while the worker runs and answers."""
        return self._proc is not None and self._dead is None and self._proc.poll() is None

    @property
    def exit_reason(self) -> str:
        """Why the worker is gone ("" while it runs), e.g. "it crashed (signal 11)"."""
        return self._dead or ""

    def start(self) -> RTDEWorkerProcess:
        """Start the worker and wait until ur_rtde is loaded. Raises :class:`WorkerDied`."""
        # python -m ..., or the bundled app's own executable (it runs -m MODULE too).
        cmd = module_command("spectrogui.devices.ur.rtde_worker")
        self._proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE)
        self._reader = threading.Thread(
            target=self._read, args=(self._proc,), name="ur-rtde worker replies", daemon=True
        )
        self._reader.start()
        if not self._ready.done.wait(self.startup_timeout_s):
            self.kill()
            raise WorkerDied(
                f"the ur_rtde worker did not start within {self.startup_timeout_s:g} s"
            )
        reply = self._ready.reply or {}
        if not reply.get("ready"):
            self.kill()
            raise WorkerDied(reply.get("error") or self._dead or "the ur_rtde worker ended")
        return self

    def _read(self, proc: subprocess.Popen) -> None:
        assert proc.stdout is not None
        for line in proc.stdout:
            try:
                message = json.loads(line)
            except ValueError:
                continue
            if "ready" in message:
                self._ready.reply = message
                self._ready.done.set()
                continue
            with self._lock:
                slot = self._pending.pop(message.get("id"), None)
            if slot is not None:
                slot.reply = message
                slot.done.set()
        reason = _exit_reason(proc.wait())
        with self._lock:
            if self._dead is None:
                self._dead = reason
            waiting, self._pending = list(self._pending.values()), {}
        for slot in [*waiting, self._ready]:
            slot.done.set()

    def _ended_now(self, within_s: float = 0.5) -> str | None:
        """Why the worker ended, if it has within ``within_s`` (a broken pipe: it is gone or
        going), else None."""
        try:
            return _exit_reason(self._proc.wait(timeout=within_s))
        except subprocess.TimeoutExpired:
            return None

    def call(self, op: str, *args, timeout_s: float):
        """Run ``op(*args)`` in the worker and return its value.

        Raises :class:`TimeoutError` after ``timeout_s`` (the request may still complete
        there), :class:`RemoteError` for an exception inside the worker (its message is
        ur_rtde's), :class:`WorkerDied` if the worker is gone.
        """
        slot = _Slot()
        with self._lock:
            if self._dead is not None or self._proc is None:
                raise WorkerDied(self._dead or "the ur_rtde worker is not running")
            rid = next(self._ids)
            self._pending[rid] = slot
            data = (json.dumps({"id": rid, "op": op, "args": list(args)}) + "\n").encode()
            try:
                self._proc.stdin.write(data)
                self._proc.stdin.flush()
            except (OSError, ValueError):
                self._pending.pop(rid, None)
                # the pipe broke before the reply reader saw the exit: ask the process
                raise WorkerDied(
                    self._dead or self._ended_now() or "the ur_rtde worker closed its input"
                ) from None
        if not slot.done.wait(timeout_s):
            with self._lock:
                self._pending.pop(rid, None)
            raise TimeoutError(f"{op} did not return within {timeout_s:g} s")
        reply = slot.reply
        if reply is None:
            raise WorkerDied(self._dead or "the ur_rtde worker ended")
        if "error" in reply:
            raise RemoteError(*reply["error"])
        return reply.get("value")

    def stop(self, grace_s: float = 3.0) -> None:
        """Close the worker's input (it disconnects and exits); kill it after ``grace_s``."""
        proc = self._proc
        if proc is None:
            return
        with self._lock:
            try:
                proc.stdin.close()
            except OSError:
                pass
        try:
            proc.wait(timeout=grace_s)
        except subprocess.TimeoutExpired:
            pass
        self.kill()

    def kill(self) -> None:
        """End the worker now (SIGKILL) and reap it and its reader. Idempotent."""
        proc = self._proc
        if proc is None:
            return
        with self._lock:
            if self._dead is None:
                self._dead = "it was stopped"
        if proc.poll() is None:
            proc.kill()
        proc.wait()
        # The child's end of stdout is closed now, so the reader sees EOF and ends.
        if self._reader is not None and self._reader is not threading.current_thread():
            self._reader.join(timeout=2.0)
        for pipe in (proc.stdin, proc.stdout):
            try:
                pipe.close()
            except OSError:
                pass


def _exit_reason(code: int) -> str:
    """The worker's exit code as a reason: "it crashed (signal 11)", "it exited (code 1)"."""
    return f"it crashed (signal {-code})" if code < 0 else f"it exited (code {code})"
