"""What headless calibration costs ``spectrogui record``: CPU and wall time per run.

Runs ``spectrogui record --sim --seconds 0.5 --rate 500`` N times each way and prints the
medians of CPU seconds (user + sys of the process) and wall seconds:

* ``raw``: ``--no-calibration``, the baseline (no references at all);
* ``reuse``: appending to one session whose stored references are still valid (every run
  after the first of a resumed dataset, and each restart of the crash test);
* ``take``: a new session each run, so the references are taken first (cap, then tile).

    python bench/record_calibration.py [--runs N] [--json]

With --json the last line is one JSON object {mode: {cpu_s, wall_s}, "reuse_vs_raw_cpu": r}.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def one_run(out: Path, home: Path, extra: list[str]) -> tuple[float, float]:
    """(CPU s, wall s) of one ``record`` process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    res = subprocess.run(
        [sys.executable, "-m", "spectrogui", "record", "--sim", "--seconds", "0.5"]
        + ["--rate", "500", "--out", str(out), *extra],
        cwd=ROOT,
        env={**os.environ, "SPECTROGUI_HOME": str(home), "QT_QPA_PLATFORM": "offscreen"},
        capture_output=True,
        text=True,
        timeout=300,
    )
    wall = time.perf_counter() - t0
    if res.returncode != 0:
        raise SystemExit(f"record failed: {res.stderr.strip()}")
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return cpu, wall


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=5)
    p.add_argument("--json", action="store_true")
    args = p.parse_args()
    results: dict[str, dict[str, float]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        home = tmp / "home"
        for mode in ("raw", "reuse", "take"):
            samples = []
            for i in range(args.runs):
                if mode == "raw":
                    samples.append(one_run(tmp / f"raw{i}.sgsession", home, ["--no-calibration"]))
                elif mode == "reuse":
                    out = tmp / "reuse.sgsession"
                    if i == 0:  # the first run takes the references the others reuse
                        one_run(out, home, [])
                    samples.append(one_run(out, home, []))
                else:
                    samples.append(one_run(tmp / f"take{i}.sgsession", home, []))
            results[mode] = {
                "cpu_s": statistics.median(c for c, _ in samples),
                "wall_s": statistics.median(w for _, w in samples),
            }
            print(
                f"{mode:6s} median of {args.runs}: {results[mode]['cpu_s']:.2f} s CPU, "
                f"{results[mode]['wall_s']:.2f} s wall",
                flush=True,
            )
    ratio = results["reuse"]["cpu_s"] / results["raw"]["cpu_s"]
    print(
        f"reuse / raw CPU: {ratio:.2f}; take / raw CPU: "
        f"{results['take']['cpu_s'] / results['raw']['cpu_s']:.2f}"
    )
    if args.json:
        print(json.dumps({**results, "reuse_vs_raw_cpu": ratio}))


if __name__ == "__main__":
    main()
