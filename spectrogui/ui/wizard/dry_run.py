"""Dry run: the plan on screen, run by ``spectrogui collect --rig sim --yes`` in a child process.

The same plan and motion settings run against the simulated rig before the real one, without
touching the real devices or the real session: the child writes a throw-away session in a
temporary folder. Progress lines of ``collect`` are shown as they come.
"""

from __future__ import annotations

import re
import sys

from PySide6 import QtCore

from spectrogui.core.grasp.plan import Plan
from spectrogui.ui.wizard.plan_editor import plan_to_toml

__all__ = ["DryRun"]

_DONE = re.compile(r"^trial (\d+)/(\d+) .*: completed in ([0-9.]+) s$")


class DryRun(QtCore.QObject):
    """Runs one dry run at a time; :meth:`stop` kills it (the owner calls it on close).

    Signals: ``progress(str)`` for every line, ``finished(bool ok, str summary)``.
    """

    progress = QtCore.Signal(str)
    finished = QtCore.Signal(bool, str)

    def __init__(self, parent: QtCore.QObject | None = None) -> None:
        super().__init__(parent)
        self._proc: QtCore.QProcess | None = None
        self._dir: QtCore.QTemporaryDir | None = None
        self._buffer = ""
        self.completed: list[float] = []
        self.total = 0

    @property
    def running(self) -> bool:
        """True while the child runs."""
        return self._proc is not None

    def start(self, plan: Plan, *, speed_m_s: float, hold_s: float, grip_speed: float) -> None:
        """Start the dry run of ``plan`` (returns at once)."""
        if self._proc is not None:
            return
        self._dir = QtCore.QTemporaryDir()
        folder = self._dir.path()
        plan_path = f"{folder}/plan.toml"
        with open(plan_path, "w", encoding="utf-8") as f:
            f.write(plan_to_toml(plan))
        self.completed, self.total, self._buffer = [], len(plan), ""
        proc = QtCore.QProcess(self)
        proc.setProcessChannelMode(QtCore.QProcess.ProcessChannelMode.MergedChannels)
        proc.readyReadStandardOutput.connect(self._read)
        proc.finished.connect(self._finished)
        self._proc = proc
        proc.start(
            sys.executable,
            [
                "-m",
                "spectrogui",
                "collect",
                "--rig",
                "sim",
                "--yes",
                "--plan",
                plan_path,
                "--out",
                f"{folder}/dry.sgsession",
                "--speed",
                f"{speed_m_s:g}",
                "--hold",
                f"{hold_s:g}",
                "--grip-speed",
                f"{grip_speed:g}",
                "--frame-rate",
                "2",
            ],
        )

    def _read(self) -> None:
        if self._proc is None:
            return
        self._buffer += bytes(self._proc.readAllStandardOutput()).decode("utf-8", "replace")
        *lines, self._buffer = self._buffer.split("\n")
        for line in lines:
            line = line.strip()
            if not line:
                continue
            m = _DONE.match(line)
            if m:
                self.completed.append(float(m.group(3)))
            self.progress.emit(line)

    def _finished(self, code: int, _status) -> None:
        self._read()
        proc, self._proc = self._proc, None
        if proc is not None:
            proc.deleteLater()
        n = len(self.completed)
        total_s = sum(self.completed)
        ok = code == 0 and n == self.total
        summary = (
            f"Dry run on the simulated rig: {n} of {self.total} trials completed in "
            f"{total_s:.0f} s of grasping" + ("." if ok else f" (exit code {code}).")
        )
        self._dir = None  # removes the throw-away session
        self.finished.emit(ok, summary)

    def stop(self) -> None:
        """Kill a dry run in progress and wait for it to end."""
        proc = self._proc
        if proc is not None:
            proc.kill()
            proc.waitForFinished(5000)
