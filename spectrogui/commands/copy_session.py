"""``spectrogui copy SRC DST``: copy a session into one self-contained file.

Uses SQLite's backup API, so the copy is consistent even while SRC is being recorded (it
holds everything committed when the copy started) and needs no ``-wal`` beside it. DST must
not exist; it appears only once complete.
"""

from __future__ import annotations

NAME = "copy"
HELP = "copy a session (also one being recorded) into one self-contained file"


def add_arguments(parser) -> None:
    """Arguments: SRC and DST."""
    parser.add_argument("src", metavar="SRC", help="session file to copy")
    parser.add_argument("dst", metavar="DST", help="new file to write")


def run(args) -> int:
    """Copy; returns 0 (a bad file raises SessionError, reported by the caller)."""
    from spectrogui.core.session.integrity import copy_session

    size = copy_session(args.src, args.dst)
    print(f"copied {args.src} -> {args.dst} ({size / 1e6:.1f} MB, one file)")
    return 0
