"""What every exporter shares: the result it returns, a consistent read-only snapshot of the
session, output files written through a temporary file and renamed into place (existing
outputs are never overwritten), and the text forms of numbers that read back exactly."""

from __future__ import annotations

import csv
import os
import sqlite3
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from spectrogui.core.session.csv_dialect import spreadsheet_safe
from spectrogui.core.session.errors import SessionError
from spectrogui.core.session.store import Session

__all__ = [
    "ExportResult",
    "SPECTRUM_STREAM",
    "read_snapshot",
    "new_target_file",
    "atomic_file",
    "text_or_empty",
    "csv_text_cell",
    "float_text",
    "session_stem",
    "spectrum_streams",
    "write_rows",
]

#: The spectrum stream every format exports first (others where the format has room).
SPECTRUM_STREAM = "spectrometer"


@dataclass
class ExportResult:
    """What an export wrote: ``paths`` (files, or the folder), ``notes`` for the user, and
    ``seconds`` of wall time."""

    paths: list[Path] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    seconds: float = 0.0


@contextmanager
def read_snapshot(session: Session | str | os.PathLike) -> Iterator[Session]:
    """The session (opened read-only if a path) inside one read transaction."""
    owned = not isinstance(session, Session)
    s = Session.open(session, read_only=True) if owned else session
    path = s.path
    began = False
    try:
        try:
            if not s.conn.in_transaction:
                s.conn.execute("BEGIN")
                began = True
            yield s
        except sqlite3.DatabaseError as err:
            raise SessionError(path, f"is damaged or truncated ({err}).") from None
    finally:
        try:
            if began:
                s.conn.rollback()
        except sqlite3.Error:
            pass
        if owned:
            try:
                s.close()
            except sqlite3.Error:
                pass


def new_target_file(out_dir: Path, name: str) -> Path:
    """``out_dir / name`` (creating ``out_dir``); SessionError if it exists already."""
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise SessionError(out_dir, f"cannot be created ({err.strerror or err}).") from None
    if not out_dir.is_dir():
        raise SessionError(out_dir, "is not a folder.")
    target = out_dir / name
    if target.exists():
        raise SessionError(target, "already exists: remove it or export to another folder.")
    return target


@contextmanager
def atomic_file(target: Path) -> Iterator[Path]:
    """A temporary path beside ``target``, renamed to it when the block succeeds."""
    tmp = target.with_name(f".{target.name}.{os.getpid()}.partial")
    tmp.unlink(missing_ok=True)
    ok = False
    try:
        yield tmp
        os.replace(tmp, target)
        ok = True
    except OSError as err:
        raise SessionError(target, f"could not be written ({err.strerror or err}).") from None
    finally:
        if not ok:
            tmp.unlink(missing_ok=True)


def text_or_empty(x: Any) -> str:
    """``str(x)``, or "" for None."""
    return "" if x is None else str(x)


def csv_text_cell(x: Any) -> str:
    """A CSV text cell, spreadsheet-safe: text starting with ``= + - @`` (or a tab or CR) gets
    a leading ``'`` so Excel or LibreOffice shows it instead of running it as a formula (CSV
    injection); the CSV importers remove that quote again. "" for None."""
    return spreadsheet_safe(text_or_empty(x))


def float_text(x: float) -> str:
    """A float as the shortest text that reads back to the same float."""
    return repr(float(x))


def session_stem(session: Session) -> str:
    """The session file's name without ``.sgsession`` (the name of its exports)."""
    name = session.path.name
    return name[: -len(".sgsession")] if name.endswith(".sgsession") else session.path.stem


def spectrum_streams(s: Session) -> list[str]:
    """Names of the spectrum streams in ``s`` (declared or used), ``spectrometer`` first."""
    declared = {n: d for n, d in s.streams().items() if d["kind"] == "spectrum"}
    used = [r[0] for r in s.conn.execute("SELECT DISTINCT stream FROM spectra")]
    names = list(dict.fromkeys([*declared, *used]))
    names.sort(key=lambda n: (n != SPECTRUM_STREAM, n))
    return names


def write_rows(path: Path, header: list, rows) -> None:
    """Write a CSV file: ``header`` then ``rows`` (lists of values or texts)."""
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(header)
        w.writerows(rows)
