"""CPU the GUI thread spends per second of wall time, idle and while a plan runs.

The real main window on the simulated rig (offscreen): spectra stream at 100 Hz and both
cameras at 30 fps, so the plot and the camera views redraw all the time; what differs
between versions is the work the panes (calibration, recording, wizard, simulated table,
live) do on each display tick. Printed per phase: the GUI thread's CPU (``time.thread_time``
in that thread) per wall second, the part of it spent in the panes' ``refresh`` methods,
and the panes' redraws per second where a pane counts them. Median of ``--runs`` runs.

    python bench/gui_idle.py [--runs 3] [--seconds 5] [--json] [--compare DIR]

``--compare DIR`` measures another checkout too (e.g. the commit before,
``git archive <commit> | tar -x -C /tmp/base``): each run is a fresh process, the two
versions alternate run by run (the machine's load hits both alike), and the ratios of the
medians are printed.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
if not os.environ.get("PYTHONPATH"):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
else:  # a --compare run: the checkout named there, not the installed one
    sys.path.insert(0, os.environ["PYTHONPATH"].split(os.pathsep)[0])

from PySide6 import QtCore, QtWidgets  # noqa: E402

_PANES = (
    ("spectrogui.ui.calibration_panel", "CalibrationPanel"),
    ("spectrogui.ui.recording_panel", "RecordingPanel"),
    ("spectrogui.ui.wizard.wizard_panel", "WizardPanel"),
    ("spectrogui.ui.sim_table_panel", "SimTablePanel"),
    ("spectrogui.ui.live.live_panel", "LivePanel"),
)
_pane_cpu: dict[str, float] = {name: 0.0 for _m, name in _PANES}


def _count_pane_cpu() -> None:
    """Wrap each pane class's ``refresh`` to add its thread CPU to ``_pane_cpu[name]``."""
    import importlib

    for module, name in _PANES:
        cls = getattr(importlib.import_module(module), name)
        inner = cls.refresh
        if getattr(inner, "_bench_wrapped", False):
            continue

        def refresh(self, *a, _inner=inner, _name=name, **kw):
            t0 = time.thread_time()
            try:
                return _inner(self, *a, **kw)
            finally:
                _pane_cpu[_name] += time.thread_time() - t0

        refresh._bench_wrapped = True
        cls.refresh = refresh


def _run_for(seconds: float) -> None:
    loop = QtCore.QEventLoop()
    QtCore.QTimer.singleShot(int(seconds * 1000), loop.quit)
    loop.exec()


def _redraws(win) -> int:
    """Redraws counted by panes that count them (0 where none does)."""
    total = 0
    for pane in (win.calibration_panel, win.recording_panel, win.wizard, win.sim_panel):
        total += getattr(pane, "redraws", 0) if pane is not None else 0
    return total


def _measure(win, seconds: float) -> dict[str, float]:
    cpu0, pane0, red0, t0 = time.thread_time(), dict(_pane_cpu), _redraws(win), time.monotonic()
    _run_for(seconds)
    wall = time.monotonic() - t0
    out = {
        "gui_cpu_per_s": (time.thread_time() - cpu0) / wall,
        "pane_cpu_per_s": sum(_pane_cpu[k] - pane0[k] for k in pane0) / wall,
        "redraws_per_s": (_redraws(win) - red0) / wall,
    }
    for k in pane0:
        out[f"{k}_cpu_per_s"] = (_pane_cpu[k] - pane0[k]) / wall
    return out


def one_run(seconds: float) -> dict[str, dict[str, float]]:
    """One window: idle for ``seconds``, then ``seconds`` with plan trials running."""
    from spectrogui.app import build_context
    from spectrogui.ui.main_window import MainWindow

    QtWidgets.QApplication.instance() or QtWidgets.QApplication([])
    _count_pane_cpu()
    with tempfile.TemporaryDirectory() as home:
        ctx = build_context(home=home)
        ctx.settings["sequence.speed_m_s"].set(0.5)
        ctx.settings["sequence.hold_s"].set(0.2)
        ctx.settings["sequence.grip_speed"].set(1.0)
        win = MainWindow(ctx)
        win.resize(1400, 860)
        win.show()
        win.start()
        try:
            _run_for(1.5)  # warm up: first frames, layout
            idle = _measure(win, seconds)
            wiz = win.wizard
            wiz.editor.set_checked("kiwi/real")
            wiz.editor.repeats.setValue(50)
            wiz.session_path.setText(str(Path(home) / "bench.sgsession"))
            assert wiz.begin(), wiz.message.text()
            wiz.run.confirm_first_motion()

            def next_trial() -> None:  # what the operator's click would do
                if wiz.start_button.isEnabled() and not wiz.run.running:
                    wiz.start_trial()

            starter = QtCore.QTimer()
            starter.timeout.connect(next_trial)
            starter.start(100)
            next_trial()
            _run_for(0.5)
            plan = _measure(win, seconds)
            starter.stop()
            trials = wiz.run.done
        finally:
            win.close()
    plan["trials_done"] = trials
    return {"idle": idle, "plan": plan}


def _medians(runs: list[dict]) -> dict[str, dict[str, float]]:
    return {
        phase: {k: statistics.median(r[phase][k] for r in runs) for k in runs[0][phase]}
        for phase in ("idle", "plan")
    }


def _print(label: str, med: dict) -> None:
    print(label)
    print(f"{'':8}{'GUI CPU s/s':>14}{'panes s/s':>12}{'pane redraws/s':>16}")
    for phase in ("idle", "plan"):
        m = med[phase]
        print(
            f"{phase:8}{m['gui_cpu_per_s']:14.3f}{m['pane_cpu_per_s']:12.4f}"
            f"{m['redraws_per_s']:16.1f}"
        )
    print(f"trials completed during the plan phase (median): {med['plan']['trials_done']:g}")
    print("panes' refresh CPU, ms per s (idle / plan):")
    for _m, name in _PANES:
        k = f"{name}_cpu_per_s"
        print(f"  {name:18}{1000 * med['idle'][k]:8.2f}{1000 * med['plan'][k]:8.2f}")


def _run_in(checkout: Path, seconds: float) -> dict:
    """One run in a fresh process importing spectrogui from ``checkout``."""
    env = {**os.environ, "PYTHONPATH": str(checkout)}
    out = subprocess.run(
        [sys.executable, __file__, "--one", "--seconds", str(seconds)],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    return json.loads(out.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=3, help="runs, median reported (default 3)")
    p.add_argument("--seconds", type=float, default=5.0, help="seconds per phase (default 5)")
    p.add_argument("--json", action="store_true", help="also print one JSON line")
    p.add_argument("--compare", type=Path, help="another checkout to measure alike")
    p.add_argument("--one", action="store_true", help=argparse.SUPPRESS)
    a = p.parse_args(argv)
    if a.one:
        print(json.dumps(one_run(a.seconds)))
        return 0
    here = Path(__file__).resolve().parents[1]
    print(f"main window, simulated rig, offscreen; median of {a.runs} runs of {a.seconds:g} s")
    if a.compare is None:
        med = _medians([_run_in(here, a.seconds) for _ in range(a.runs)])
        _print(f"spectrogui from {here}", med)
        if a.json:
            print(json.dumps({"runs": a.runs, "seconds": a.seconds, "median": med}))
        return 0
    base_runs, our_runs = [], []
    for _ in range(a.runs):  # alternate, so load changes hit both versions alike
        base_runs.append(_run_in(a.compare.resolve(), a.seconds))
        our_runs.append(_run_in(here, a.seconds))
    base, ours = _medians(base_runs), _medians(our_runs)
    _print(f"baseline: spectrogui from {a.compare.resolve()}", base)
    _print(f"this checkout: spectrogui from {here}", ours)
    for phase in ("idle", "plan"):
        gui = ours[phase]["gui_cpu_per_s"] / base[phase]["gui_cpu_per_s"]
        panes = ours[phase]["pane_cpu_per_s"] / base[phase]["pane_cpu_per_s"]
        print(f"{phase}: GUI thread CPU x{gui:.2f} of the baseline, panes x{panes:.2f}")
    if a.json:
        print(json.dumps({"runs": a.runs, "seconds": a.seconds, "baseline": base, "ours": ours}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
