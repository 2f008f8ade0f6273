"""``spectrogui review``: a bad file is one line on the terminal, no window, no traceback."""

from __future__ import annotations

import os
import subprocess
import sys


def test_review_of_a_bad_file_is_one_clear_line(tmp_path):
    bad = tmp_path / "notes.sgsession"
    bad.write_text("not a session")
    res = subprocess.run(
        [sys.executable, "-m", "spectrogui", "--home", str(tmp_path), "review", str(bad)],
        capture_output=True,
        text=True,
        timeout=60,
        env=dict(os.environ, QT_QPA_PLATFORM="offscreen"),
    )
    assert res.returncode == 1
    assert res.stderr.strip().splitlines() == [
        f"spectrogui review: {bad}: is not a SpectroGUI session (not an SQLite file)."
    ]
    assert bad.read_text() == "not a session"
