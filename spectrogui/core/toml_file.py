"""Read a TOML settings file with one clear message per problem (plans, taxonomies)."""

from __future__ import annotations

import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

__all__ = ["read_toml"]


def read_toml(
    path: str | os.PathLike, error: Callable[[str, str], Exception], kind: str
) -> dict[str, Any]:
    """The parsed TOML of ``path``. A missing, unreadable, non-UTF-8 or invalid file raises
    ``error(source, problem)`` (e.g. :class:`~spectrogui.core.grasp.plan.PlanError`); ``kind``
    names the file in messages ("plan" -> "is a folder, not a plan file.")."""
    path = Path(path)
    source = str(path)
    try:
        text = path.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise error(source, "does not exist.") from None
    except IsADirectoryError:
        raise error(source, f"is a folder, not a {kind} file.") from None
    except UnicodeDecodeError:
        raise error(source, "is not a text (UTF-8) file.") from None
    except OSError as err:
        raise error(source, f"could not be read ({err.strerror or err}).") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise error(source, f"is not valid TOML ({err}).") from None
    except RecursionError:
        raise error(source, f"is nested too deeply to be a {kind} file.") from None
