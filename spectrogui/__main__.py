"""``python -m spectrogui`` and the ``spectrogui`` command."""

from __future__ import annotations

import sys


def main(argv: list[str] | None = None) -> int:
    """Entry point: parse the command line and run the app or a headless command."""
    from spectrogui.cli import main as cli_main

    return cli_main(sys.argv[1:] if argv is None else argv)


if __name__ == "__main__":
    sys.exit(main())
