"""One line for any failure at the command line or at app start, and its exit code.

The error boundary of ``spectrogui`` (see :mod:`spectrogui.cli`): whatever escapes a command
becomes one line naming the file and what is wrong, never a traceback (``-v`` logs it).
Exit codes: 2 for bad input (arguments, files that are not what they should be), 1 for
everything else that failed (disk full, damaged session, a bug), 130 for Ctrl+C.
Layer-free: it names core error types only by class name, so it imports nothing heavy.
"""

from __future__ import annotations

import errno
import logging
import os
from typing import Any

__all__ = ["BAD_INPUT", "FAILED", "describe_failure", "input_files"]

log = logging.getLogger("spectrogui")

BAD_INPUT = 2
FAILED = 1

# Errors our own readers raise for a file or argument that is not usable: bad input.
_INPUT_ERRORS = {
    "PlanError",
    "RigConfigError",
    "TaxonomyError",
    "ModelFileError",
    "DatasetError",
    "ImportFormatError",
    "SpectrumError",
    "SettingError",
    "CsvFormatError",
}
_OS_INPUT_ERRNOS = {errno.ENOENT, errno.ENOTDIR, errno.EISDIR, errno.ENAMETOOLONG, errno.EINVAL}


def input_files(args: Any) -> list[str]:
    """The files a parsed command line names (``file``, ``src``, ``data``, ``out``...)."""
    out: list[str] = []
    for name in ("file", "src", "source", "path", "model", "data", "inputs", "plan", "rig"):
        value = getattr(args, name, None)
        if value is None or isinstance(value, bool):
            continue
        if name == "rig" and value in ("sim", "emulated"):
            continue
        values = value if isinstance(value, (list, tuple)) else [value]
        out += [os.fspath(v) for v in values if isinstance(v, (str, os.PathLike))]
    return out


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def describe_failure(err: BaseException, files: list[str] | None = None) -> tuple[str, int]:
    """``(one line, exit code)`` for ``err``; ``files`` are the inputs to name when the
    message does not already name one."""
    from spectrogui.core.session.file_access import describe_os_error

    files = files or []
    name = type(err).__name__
    text = _one_line(err)
    code = FAILED
    if name == "SessionError":
        return text, FAILED
    if name in _INPUT_ERRORS or any(c.__name__ in _INPUT_ERRORS for c in type(err).__mro__):
        code = BAD_INPUT
    elif isinstance(err, RecursionError):
        text, code = "nested too deeply to be read (thousands of levels of [ or {)", BAD_INPUT
    elif isinstance(err, MemoryError):
        text = "not enough memory (a file claims far more data than it can hold?)"
        code = BAD_INPUT
    elif isinstance(err, OSError):
        text = describe_os_error(err)
        code = BAD_INPUT if err.errno in _OS_INPUT_ERRNOS else FAILED
        if err.filename:
            return text, code
    elif isinstance(err, (UnicodeDecodeError,)):
        text, code = "is not a text (UTF-8) file", BAD_INPUT
    else:
        text = f"unexpected error: {name}: {text}" if text != name else f"unexpected {name}"
        text += " (run with -v for the details)"
    named = [f for f in files if f and f in text]
    if files and not named:
        text = f"{', '.join(files[:3])}: {text}"
    return text, code
