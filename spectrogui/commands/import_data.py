"""``spectrogui import``: (being built)."""

from __future__ import annotations

NAME = "import"
HELP = "(not available yet)"


def add_arguments(parser) -> None:
    """Arguments of the command."""


def run(args) -> int:
    """Run the command; returns the exit code."""
    print(f"spectrogui {NAME}: not available yet")
    return 2
