"""The one error a session file raises, naming the file and the problem."""

from __future__ import annotations

import os

__all__ = ["SessionError"]


class SessionError(Exception):
    """A session or import file that cannot be used. ``str(err)`` is ``"<file>: <problem>"``."""

    def __init__(self, path: str | os.PathLike | None, problem: str) -> None:
        self.path = os.fspath(path) if path is not None else None
        self.problem = problem
        super().__init__(f"{self.path}: {problem}" if self.path else problem)
