"""``spectrogui record`` onto a disk that fills (a 3 MB tmpfs) against a normal run.

Runs ``spectrogui record --sim --seconds S`` twice in child processes: into a folder on a
normal disk, and into a freshly mounted 3 MB tmpfs (needs root; the script says so if it
cannot mount). Prints each run's peak RSS (``ru_maxrss`` from ``wait4``), wall time, exit
code, the line naming the disk, and whether the last line and the exit code agree with
``spectrogui info`` and every committed sample is in the file::

    python bench/disk_full.py [--seconds 20] [--json]

Issue 11's targets: RSS within 50 MB of the normal run; the message names the disk; exit
code and last line agree with ``info``; nothing committed is lost.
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


def peak_rss_mb(out: Path, seconds: float) -> tuple[float, dict]:
    """Run record in a child reaped with wait4, so its ru_maxrss is its own."""
    t0 = time.perf_counter()
    with tempfile.TemporaryFile("w+") as so, tempfile.TemporaryFile("w+") as se:
        proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "spectrogui",
                "record",
                "--sim",
                "--seconds",
                str(seconds),
                "--out",
                str(out),
            ],
            stdout=so,
            stderr=se,
            text=True,
        )
        _, status, usage = os.wait4(proc.pid, 0)
        so.seek(0)
        se.seek(0)
        res = {
            "stdout": so.read(),
            "stderr": se.read(),
            "code": os.waitstatus_to_exitcode(status),
            "wall_s": time.perf_counter() - t0,
        }
    return usage.ru_maxrss / 1024.0, res


def agrees_with_info(out: Path, res: dict) -> tuple[bool, bool, str]:
    """(last line and exit code agree with info, every committed sample is in the file, status)."""
    info = subprocess.run(
        [sys.executable, "-m", "spectrogui", "info", str(out), "--json"],
        capture_output=True,
        text=True,
    )
    trial = json.loads(info.stdout)["trials"][0]
    last = res["stdout"].strip().splitlines()[-1]
    status = trial["status"]
    code_ok = (res["code"] == 0) == (status == "completed")
    line_ok = last.startswith(f"trial {trial['id']} ") and f" {status}:" in last
    committed = [ln for ln in res["stdout"].splitlines() if ln.startswith("committed ")][-1]
    kept = all(
        trial["counts"].get(s, 0) >= int(n)
        for s, n in (p.split("=") for p in committed.split()[1:])
    )
    return code_ok and line_ok, kept, status


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=20.0)
    p.add_argument("--json", action="store_true")
    a = p.parse_args()
    with tempfile.TemporaryDirectory(prefix="diskfull.") as tmp:
        normal_out = Path(tmp) / "normal.sgsession"
        normal_mb, normal = peak_rss_mb(normal_out, a.seconds)
        small = Path(tmp) / "small"
        small.mkdir()
        m = subprocess.run(
            ["mount", "-t", "tmpfs", "-o", "size=3m", "tmpfs", str(small)],
            capture_output=True,
            text=True,
        )
        if m.returncode != 0:
            print(
                f"cannot mount a 3 MB tmpfs ({m.stderr.strip() or 'needs root'}): only the normal run"
            )
            print(f"normal run: peak RSS {normal_mb:.0f} MB, exit {normal['code']}")
            return 1
        try:
            full_out = small / "full.sgsession"
            full_mb, full = peak_rss_mb(full_out, a.seconds)
            agree, kept, status = agrees_with_info(full_out, full)
            disk_line = next((ln for ln in full["stderr"].splitlines() if " is full " in ln), "")
        finally:
            subprocess.run(["umount", str(small)], check=False)
    result = {
        "normal_rss_mb": round(normal_mb, 1),
        "full_rss_mb": round(full_mb, 1),
        "rss_difference_mb": round(full_mb - normal_mb, 1),
        "normal_wall_s": round(normal["wall_s"], 1),
        "full_wall_s": round(full["wall_s"], 1),
        "full_exit_code": full["code"],
        "full_status_in_file": status,
        "last_line_and_exit_code_agree_with_info": agree,
        "nothing_committed_lost": kept,
        "disk_message": disk_line,
    }
    print(
        f"normal run ({a.seconds:g} s): peak RSS {normal_mb:.0f} MB, {normal['wall_s']:.1f} s, exit {normal['code']}"
    )
    print(
        f"3 MB disk:  peak RSS {full_mb:.0f} MB ({full_mb - normal_mb:+.0f} MB; target within 50), "
        f"{full['wall_s']:.1f} s, exit {full['code']}, trial '{status}' in the file"
    )
    print(f"  message: {disk_line}")
    print(f"  last line and exit code agree with info: {agree}; nothing committed lost: {kept}")
    if a.json:
        print(json.dumps(result))
    return 0 if agree and kept and abs(full_mb - normal_mb) <= 50 else 1


if __name__ == "__main__":
    sys.exit(main())
