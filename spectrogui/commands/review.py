"""``spectrogui review FILE``: open a session in the review window (needs a display)."""

from __future__ import annotations

import sys
from pathlib import Path

NAME = "review"
HELP = "open a session file in the review window (also one still being recorded)"


def add_arguments(parser) -> None:
    """Arguments of the command."""
    parser.add_argument("file", type=Path, help="the .sgsession file")
    parser.add_argument(
        "--read-only",
        action="store_true",
        help="open without annotating (relabel, exclude, notes disabled)",
    )


def run(args) -> int:
    """Show the review window until it is closed; returns the exit code."""
    from spectrogui.app import app_home
    from spectrogui.core.session import Session, SessionError

    try:  # a bad file is one line on the terminal, before any window opens
        Session.open(args.file, read_only=True).close()
    except SessionError as err:
        print(f"spectrogui review: {err}", file=sys.stderr)
        return 1
    from PySide6 import QtWidgets

    from spectrogui.ui.review import open_review

    app = QtWidgets.QApplication.instance() or QtWidgets.QApplication(sys.argv[:1])
    app.setApplicationName("SpectroGUI")
    home = app_home(getattr(args, "home", None))
    home.mkdir(parents=True, exist_ok=True)
    from spectrogui.core.taxonomy.editing import TAXONOMY_FILE, TaxonomyStore

    kwargs = {"read_only": True} if args.read_only else {}
    # Class names and colours as edited in the app (the home's taxonomy.toml).
    kwargs["taxonomy"] = TaxonomyStore(home / TAXONOMY_FILE).taxonomy
    open_review(args.file, home=home, **kwargs)
    return app.exec()
