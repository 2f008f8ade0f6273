"""``spectrogui check FILE``: is a session file healthy, and what does a crash leave in it?

Runs SQLite's integrity check and reads every trial without writing anything, then reports
trials, spectra, interrupted trials (no stop recorded: the app was killed or the disk filled)
and whether the main file holds the session on its own or still needs its ``-wal``.
Exit 0 when healthy, 1 when damaged or not a session.
"""

from __future__ import annotations

NAME = "check"
HELP = "check a session file's integrity and what a crash left (read-only)"


def add_arguments(parser) -> None:
    """Arguments: FILE."""
    parser.add_argument("file", metavar="FILE", help="session file (.sgsession)")


def run(args) -> int:
    """Print the report; returns 0 if the file is healthy, else 1."""
    from spectrogui.core.session.integrity import check_session

    report = check_session(args.file)
    print("\n".join(report.lines()))
    return 0 if report.ok else 1
