"""The one error a session file raises, naming the file and the problem."""

from __future__ import annotations

import os
import sqlite3
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["SessionError", "damage_is_session_error"]


class SessionError(Exception):
    """A session or import file that cannot be used. ``str(err)`` is ``"<file>: <problem>"``."""

    def __init__(self, path: str | os.PathLike | None, problem: str) -> None:
        self.path = os.fspath(path) if path is not None else None
        self.problem = problem
        super().__init__(f"{self.path}: {problem}" if self.path else problem)


@contextmanager
def damage_is_session_error(path: str | os.PathLike) -> Iterator[None]:
    """Inside, a value of the wrong type or size read from session ``path`` (a hand-edited
    or damaged file: text where a number belongs, a short blob) is a :class:`SessionError`
    naming the file, not a ValueError from deep inside numpy."""
    try:
        yield
    except SessionError:
        raise
    except sqlite3.DatabaseError as err:
        raise SessionError(path, f"is damaged or truncated ({err}).") from None
    except (ValueError, TypeError, OverflowError, KeyError, IndexError, RecursionError) as err:
        what = " ".join(str(err).split())[:80] or type(err).__name__
        raise SessionError(
            path,
            f"holds damaged data ({what}); `spectrogui check {os.fspath(path)}` reports what.",
        ) from None
