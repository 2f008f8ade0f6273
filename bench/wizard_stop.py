"""Esc in the grasp wizard to arm standstill, through the real main window (offscreen).

The wizard runs a plan on the simulated rig; in each of N trials Esc is pressed at a random
moment 0.1-0.6 s into a phase with motion (CLOSE or the move to PRE-GRASP), and three times
are measured from the key press: until the Stop reached ``arm.stop()`` (the sequence's
``abort_ns``), until the arm reports standing still, and until the trial is stored as
"aborted" (the sequence ended). The baseline is the same Stop called directly
(``PlanRun.abort()``), without the key event and the window in between. Medians, p90, max.

    python bench/wizard_stop.py [-n N] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import random
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from _stats import summary_ms  # noqa: E402
from PySide6 import QtCore, QtWidgets  # noqa: E402
from PySide6.QtTest import QTest  # noqa: E402


def _wait(app, cond, timeout_s: float = 30.0) -> None:
    end = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > end:
            raise TimeoutError("the wizard did not get there in time")
        app.processEvents(QtCore.QEventLoop.ProcessEventsFlag.AllEvents, 5)


def measure(n: int, *, use_key: bool, seed: int = 0) -> dict[str, list[float]]:
    """``n`` stops; ms from the stop to abort issued / standstill / trial ended."""
    from spectrogui.app import build_context
    from spectrogui.ui.main_window import MainWindow

    app = QtWidgets.QApplication.instance() or QtWidgets.QApplication([])
    rng = random.Random(seed)
    out: dict[str, list[float]] = {"stop_issued": [], "standstill": [], "trial_ended": []}
    with tempfile.TemporaryDirectory() as home:
        ctx = build_context(home=home)
        ctx.settings["sequence.speed_m_s"].set(0.2)
        ctx.settings["sequence.grip_speed"].set(0.1)
        win = MainWindow(ctx)
        win.show()
        win.activateWindow()
        win.start()
        wiz = win.wizard
        wiz.editor.set_checked("kiwi/real")
        wiz.editor.repeats.setValue(1)
        wiz.session_path.setText(str(Path(home) / "stop.sgsession"))
        assert wiz.begin(), wiz.message.text()
        run = wiz.run
        run.confirm_first_motion()
        arm = ctx.rig.arm
        try:
            for i in range(n):
                if run.sequence.needs_confirmation:
                    run.confirm_safe()
                run.start_current()
                phase = "CLOSE" if i % 2 == 0 else "PRE_GRASP"
                _wait(app, lambda: run.sequence.phase == phase)
                pause_end = time.monotonic() + rng.uniform(0.1, 0.6)
                _wait(app, lambda: time.monotonic() >= pause_end)
                t0 = time.monotonic_ns()
                if use_key:
                    _wait(app, lambda: QtWidgets.QApplication.activeWindow() is win, 3.0)
                    QTest.keyClick(win, QtCore.Qt.Key.Key_Escape)
                else:
                    run.abort()
                issued = run.sequence.abort_ns
                while arm.state().moving:
                    pass
                t_still = time.monotonic_ns()
                _wait(app, lambda: run.sequence.result is not None)
                t_end = time.monotonic_ns()
                wiz.refresh()
                out["stop_issued"].append(((issued or t_end) - t0) / 1e6)
                out["standstill"].append((t_still - t0) / 1e6)
                out["trial_ended"].append((t_end - t0) / 1e6)
        finally:
            win.close()
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("-n", type=int, default=20, help="stops per variant (default 20)")
    p.add_argument("--json", action="store_true", help="also print one JSON line")
    a = p.parse_args(argv)
    key = {k: summary_ms(v) for k, v in measure(a.n, use_key=True).items()}
    direct = {k: summary_ms(v) for k, v in measure(a.n, use_key=False, seed=1).items()}
    print(f"simulated rig, main window offscreen, {a.n} stops each (CLOSE / PRE-GRASP move)")
    print(f"{'':44}{'median':>9}{'p90':>9}{'max':>9}   (ms)")
    for label, res in (("Esc key", key), ("PlanRun.abort() (baseline)", direct)):
        for what in ("stop_issued", "standstill", "trial_ended"):
            r = res[what]
            print(
                f"{label + ' -> ' + what.replace('_', ' '):44}{r['median_ms']:9.3f}"
                f"{r['p90_ms']:9.3f}{r['max_ms']:9.3f}"
            )
    ratio = key["standstill"]["median_ms"] / max(direct["standstill"]["median_ms"], 1e-6)
    print(f"median standstill, key / direct: {ratio:.2f}x")
    if a.json:
        print(json.dumps({"n": a.n, "key": key, "direct": direct}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
