"""What a SIGKILL during ``spectrogui record`` leaves, at random moments.

For each of N runs: start ``spectrogui record --sim`` (a child process), wait until it
commits, kill it with SIGKILL after a random 0.3-4 s, then measure how old the newest stored
spectrum is relative to the kill (both on the machine's monotonic clock, which the recorder
stamps samples with):

* **with -wal**: the session as left (file + ``-wal``), what the app reopens;
* **file only**: a copy of just the ``.sgsession``, what a technician gets who copies "the
  session file" — issue 11's targets: <= 250 ms with the -wal, <= 2 s without it. It is
  taken once the recorder's checkpointing child (:mod:`spectrogui.wal_guard`, which
  outlives the kill and folds the WAL into the main file) has exited; the time it took is
  printed too;
* **file at the kill** (``--group``: the child is killed too, with the whole process
  group, so nothing folds after the kill): what the periodic checkpoints alone leave;
* ``--in-process``: the baseline, checkpoints on a thread of the recorder
  (``SPECTROGUI_CHECKPOINT_IN_PROCESS=1``), as before the child.

Also whether the file alone passes ``PRAGMA integrity_check``. Then the cost of the periodic
checkpoint: commit p50/p99 and MB/s of an in-process recording with checkpoints every 1 s
against one with checkpoints off (SQLite's own 4 MB autocheckpoint only)::

    python bench/crash_consistency.py [--runs 20] [--cost-seconds 8] [--group | --in-process]
        [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import random
import shutil
import signal
import sqlite3
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def newest_spectrum_ns(path: Path, with_wal: bool) -> int | None | str:
    """t_ns of the newest spectrum in a copy of ``path`` (with or without its -wal); None
    when it holds no spectrum yet; "damaged" when it fails SQLite's integrity check."""
    with tempfile.TemporaryDirectory(prefix="crash.") as tmp:
        copy = Path(tmp) / path.name
        shutil.copy(path, copy)
        if with_wal and Path(f"{path}-wal").exists():
            shutil.copy(f"{path}-wal", f"{copy}-wal")
        try:
            conn = sqlite3.connect(copy)
            try:
                row = conn.execute("SELECT max(t_ns) FROM spectra").fetchone()
                ok = conn.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
            finally:
                conn.close()
        except sqlite3.DatabaseError:
            return "damaged"
        if not ok:
            return "damaged"
        return None if row is None or row[0] is None else int(row[0])


def guard_pids(path: Path) -> list[int]:
    """Process ids of checkpointing children (spectrogui.wal_guard) of ``path`` (Linux)."""
    pids = []
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            argv = (proc / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if b"spectrogui.wal_guard" in argv and str(path).encode() in argv:
            pids.append(int(proc.name))
    return pids


def wait_for_guards(path: Path, timeout_s: float = 30.0) -> float:
    """Wait until no checkpointing child of ``path`` runs; seconds waited."""
    t0 = time.monotonic()
    while guard_pids(path) and time.monotonic() - t0 < timeout_s:
        time.sleep(0.005)
    return time.monotonic() - t0


def one_run(
    folder: Path, k: int, rng: random.Random, group: bool = False, in_process: bool = False
) -> dict:
    out = folder / f"k{k}.sgsession"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "spectrogui",
            "record",
            "--sim",
            "--seconds",
            "120",
            "--out",
            str(out),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
        start_new_session=group,
        env={**os.environ, "SPECTROGUI_CHECKPOINT_IN_PROCESS": "1" if in_process else "0"},
    )
    assert proc.stdout is not None
    start_ns = None
    for line in proc.stdout:  # the first commit: recording runs
        if line.startswith("committed"):
            start_ns = time.monotonic_ns()
            break
    delay = rng.uniform(0.3, 4.0)
    time.sleep(delay)
    kill_ns = time.monotonic_ns()
    if group:
        os.killpg(proc.pid, signal.SIGKILL)
    else:
        os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    proc.stdout.close()
    res = {"delay_s": round(delay, 2), "fold_s": round(wait_for_guards(out), 3)}
    for key, with_wal in (("with_wal_ms", True), ("file_only_ms", False)):
        t = newest_spectrum_ns(out, with_wal)
        if t is None or t == "damaged":  # nothing kept: everything since the start is lost
            res[key] = (kill_ns - (start_ns or kill_ns)) / 1e6
            if t == "damaged":
                res[key.replace("_ms", "_damaged")] = True
        else:
            res[key] = (kill_ns - t) / 1e6
    for suffix in ("", "-wal", "-shm"):
        Path(f"{out}{suffix}").unlink(missing_ok=True)
    return res


def recording_cost(seconds: float, checkpoint_s: float) -> dict:
    """Commit p50/p99 (ms) and MB/s of ``seconds`` of the simulated rig recorded in this
    process with checkpoints every ``checkpoint_s`` (inf: off)."""
    import spectrogui.core.session.session_file as store
    from spectrogui.core.acquisition.hub import AcquisitionHub
    from spectrogui.core.session import Session
    from spectrogui.core.session.recorder import Recorder
    from spectrogui.devices.sim import build_sim_rig

    store.CHECKPOINT_INTERVAL_S = checkpoint_s
    with tempfile.TemporaryDirectory(prefix="cost.") as tmp:
        session = Session.create(Path(tmp) / "c.sgsession")
        rig = build_sim_rig(seed=0, spectrometer_rate_hz=100.0)
        hub = AcquisitionHub(rig)
        rec = Recorder(hub, session)
        rec.start()
        hub.start()
        time.sleep(seconds)
        hub.stop()
        rec.stop()
        p50, p99 = rec.commit_latency
        size = rec.bytes_written()
        out = {
            "commit_p50_ms": round(p50, 2),
            "commit_p99_ms": round(p99, 2),
            "checkpoints": session.checkpoint_stats[0],
            "checkpoint_mean_ms": round(
                1000 * session.checkpoint_stats[1] / max(1, session.checkpoint_stats[0]), 2
            ),
            "mb": round(size / 1e6, 1),
        }
        session.close()
        rig.close() if hasattr(rig, "close") else None
    store.CHECKPOINT_INTERVAL_S = 1.0
    return out


def dist(values: list[float]) -> str:
    v = sorted(values)
    return (
        f"median {statistics.median(v):7.0f} ms   p90 {v[min(len(v) - 1, int(0.9 * len(v)))]:7.0f}"
        f" ms   max {v[-1]:7.0f} ms"
    )


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=20)
    p.add_argument("--cost-seconds", type=float, default=8.0)
    p.add_argument("--seed", type=int, default=11)
    p.add_argument(
        "--group",
        action="store_true",
        help="kill the whole process group (the checkpointing child too)",
    )
    p.add_argument(
        "--in-process",
        action="store_true",
        help="baseline: checkpoints on a thread of the recorder (no crash-surviving child)",
    )
    p.add_argument("--json", action="store_true")
    a = p.parse_args()
    rng = random.Random(a.seed)
    runs = []
    with tempfile.TemporaryDirectory(prefix="crashbench.") as tmp:
        for k in range(a.runs):
            r = one_run(Path(tmp), k, rng, a.group, a.in_process)
            runs.append(r)
            print(
                f"run {k + 1:2d}: killed after {r['delay_s']:.2f} s: newest spectrum "
                f"{r['with_wal_ms']:6.0f} ms old with -wal, {r['file_only_ms']:6.0f} ms old "
                f"file only{' (file alone DAMAGED)' if r.get('file_only_damaged') else ''}"
                f" (fold after the kill {1000 * r['fold_s']:.0f} ms)",
                flush=True,
            )
    wal = [r["with_wal_ms"] for r in runs]
    alone = [r["file_only_ms"] for r in runs]
    who = "process group" if a.group else "recorder process"
    if a.in_process:
        who += ", checkpoints in-process (baseline)"
    print(
        f"\n{a.runs} SIGKILLs of the `spectrogui record --sim` {who} (newest committed "
        "spectrum vs kill):"
    )
    print(f"  with -wal   {dist(wal)}   over 250 ms: {sum(v > 250 for v in wal)}")
    print(f"  file only   {dist(alone)}   over 2 s: {sum(v > 2000 for v in alone)}")
    folds = [1000 * r["fold_s"] for r in runs]
    print(f"  fold by the checkpointing child after the kill: {dist(folds)}")
    damaged = sum(bool(r.get("file_only_damaged")) for r in runs)
    print(f"  file alone failing integrity_check: {damaged} of {a.runs}")
    cost = {}
    if a.cost_seconds > 0:
        cost["checkpoint_1s"] = recording_cost(a.cost_seconds, 1.0)
        cost["checkpoint_off"] = recording_cost(a.cost_seconds, float("inf"))
        on, off = cost["checkpoint_1s"], cost["checkpoint_off"]
        print(
            f"\ncost ({a.cost_seconds:g} s at 100 spectra/s + cameras): checkpoint every 1 s: "
            f"commit p50/p99 {on['commit_p50_ms']}/{on['commit_p99_ms']} ms, "
            f"{on['checkpoints']} checkpoints of {on['checkpoint_mean_ms']} ms on average; "
            f"checkpoints off: commit p50/p99 {off['commit_p50_ms']}/{off['commit_p99_ms']} ms"
        )
    if a.json:
        print(json.dumps({"runs": runs, "cost": cost}))
    bad = sum(v > 250 for v in wal) + sum(v > 2000 for v in alone)
    return 0 if bad == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
