"""Peak memory of ``spectrogui import csv`` against the size of the file.

Writes a spectra CSV of ROWS x PIXELS random values (default 12,200 x 2,048, about 200 MB,
as in issue 11), imports it with ``spectrogui import csv`` in a child process and prints the
child's peak RSS (``ru_maxrss``) next to the file size, and the peak RSS of a child that only
imports the same modules (the app's baseline), so the ratio that counts is visible::

    python bench/csv_import_memory.py [--rows 12200] [--pixels 2048] [--json]

The target (issue 11) is a peak RSS of at most 3x the file size.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def write_csv(path: Path, rows: int, pixels: int, seed: int = 0) -> None:
    """A spectra CSV: ``label,trial`` then one column per wavelength, 4 significant digits."""
    rng = np.random.default_rng(seed)
    wl = np.linspace(400.0, 1000.0, pixels)
    with open(path, "w", encoding="utf-8") as fh:
        fh.write("label,trial," + ",".join(f"{w:.3f}" for w in wl) + "\n")
        for start in range(0, rows, 500):
            n = min(500, rows - start)
            block = rng.random((n, pixels)) * 60000.0
            lines = []
            for i in range(n):
                k = start + i
                vals = ",".join(f"{v:.1f}" for v in block[i])
                lines.append(f"class{k % 8},{k // 20},{vals}\n")
            fh.write("".join(lines))


def child_peak_mb(args: list[str]) -> tuple[float, float, int]:
    """(peak RSS MB, seconds, exit code) of ``python -c`` / ``-m`` args in a child."""
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, *args], stdout=subprocess.DEVNULL)
    _, status, usage = os.wait4(proc.pid, 0)
    seconds = time.perf_counter() - t0
    return usage.ru_maxrss / 1024.0, seconds, os.waitstatus_to_exitcode(status)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rows", type=int, default=12_200)
    p.add_argument("--pixels", type=int, default=2048)
    p.add_argument("--json", action="store_true")
    a = p.parse_args()
    with tempfile.TemporaryDirectory(prefix="csvbench.") as tmp:
        src = Path(tmp) / "spectra.csv"
        write_csv(src, a.rows, a.pixels)
        size_mb = src.stat().st_size / 1e6
        base_mb, _, _ = child_peak_mb(
            ["-c", "import spectrogui.cli, spectrogui.core.session.importers, numpy, sqlite3"]
        )
        peak_mb, seconds, code = child_peak_mb(
            [
                "-m",
                "spectrogui",
                "import",
                "csv",
                str(src),
                "--label-column",
                "label",
                "--group-column",
                "trial",
                "--out",
                str(Path(tmp) / "out.sgsession"),
            ]
        )
    result = {
        "file_mb": round(size_mb, 1),
        "peak_rss_mb": round(peak_mb, 1),
        "baseline_rss_mb": round(base_mb, 1),
        "peak_over_file": round(peak_mb / size_mb, 2),
        "above_baseline_over_file": round((peak_mb - base_mb) / size_mb, 2),
        "seconds": round(seconds, 1),
        "exit_code": code,
    }
    print(
        f"import csv of {a.rows} x {a.pixels} ({size_mb:.0f} MB): peak RSS {peak_mb:.0f} MB "
        f"= {peak_mb / size_mb:.2f}x the file (target <= 3x); the app's imports alone "
        f"{base_mb:.0f} MB; {seconds:.1f} s, exit {code}"
    )
    if a.json:
        print(json.dumps(result))
    return 0 if code == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
