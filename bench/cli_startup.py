"""CLI start-up: wall time of three ``spectrogui`` calls against a bare Python baseline.

Each command runs N times (default 10) as a fresh process, interleaved with the others so a
burst of load on the machine hits all of them alike, and the median wall time of each is
printed with its ratio to the baseline ``python -c "import sqlite3, numpy"`` (the modules
every session command needs anyway). Commands:

* ``spectrogui --help``
* ``spectrogui info FILE --json`` on a small session recorded first (``spectrogui record``)
* ``spectrogui record --help``

    python bench/cli_startup.py [-n N] [--json]

A command loads only what it runs (see ``spectrogui/commands/__init__.py``), so each should
start in at most 3x the baseline; the last column says whether it does.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

LIMIT = 3.0


def wall_s(cmd: list[str]) -> float:
    """Seconds from start to exit of ``cmd`` (stdout and stderr discarded; must exit 0)."""
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-n", type=int, default=10, help="runs per command (default 10)")
    ap.add_argument("--json", action="store_true", help="end with one JSON object")
    args = ap.parse_args(argv)
    py = sys.executable
    with tempfile.TemporaryDirectory() as tmp:
        session = Path(tmp) / "small.sgsession"
        subprocess.run(
            [py, "-m", "spectrogui", "record", "--sim", "--seconds", "0.5", "--out", str(session)],
            check=True,
            capture_output=True,
        )
        cases = {
            'python -c "import sqlite3, numpy"': [py, "-c", "import sqlite3, numpy"],
            "spectrogui --help": [py, "-m", "spectrogui", "--help"],
            "spectrogui info FILE --json": [py, "-m", "spectrogui", "info", str(session), "--json"],
            "spectrogui record --help": [py, "-m", "spectrogui", "record", "--help"],
        }
        for cmd in cases.values():  # warm the file cache; not counted
            wall_s(cmd)
        times: dict[str, list[float]] = {name: [] for name in cases}
        for _ in range(args.n):
            for name, cmd in cases.items():
                times[name].append(wall_s(cmd))
    medians = {name: statistics.median(v) for name, v in times.items()}
    base_name = next(iter(cases))
    base = medians[base_name]
    print(f"medians of {args.n} runs (wall time, one process each)")
    print(f"{'command':<36} {'median ms':>10} {'x baseline':>11}")
    ok = True
    for name, m in medians.items():
        ratio = m / base
        verdict = "" if name == base_name else ("  ok" if ratio <= LIMIT else f"  > {LIMIT:g}x")
        ok = ok and ratio <= LIMIT
        print(f"{name:<36} {m * 1e3:>10.0f} {ratio:>11.2f}{verdict}")
    if args.json:
        print(
            json.dumps(
                {
                    "runs": args.n,
                    "median_ms": {k: round(v * 1e3, 1) for k, v in medians.items()},
                    "ratio": {k: round(v / base, 2) for k, v in medians.items()},
                    "within_limit": ok,
                }
            )
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
