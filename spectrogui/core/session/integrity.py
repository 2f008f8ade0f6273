"""Check a session file and make a safe, self-contained copy of one.

:func:`check_session` never writes: it runs SQLite's integrity check, reads every table the
app reads, and says how much of the session the main file holds on its own (without its
``-wal``), which is what survives someone copying only the ``.sgsession`` after a crash.
:func:`copy_session` copies through SQLite's backup API into one file (no ``-wal`` needed),
consistent even while the source is being recorded.
"""

from __future__ import annotations

import dataclasses
import os
import sqlite3
from pathlib import Path

from spectrogui.core.session.errors import SessionError
from spectrogui.core.session.file_access import describe_os_error, folder_problem

__all__ = ["CheckReport", "check_session", "copy_session"]


@dataclasses.dataclass
class CheckReport:
    """What :func:`check_session` found. ``problems`` empty means the file is healthy."""

    path: str
    problems: list[str]
    trials: int = 0
    interrupted: list[int] = dataclasses.field(default_factory=list)
    spectra: int = 0
    #: Spectra the main file holds without its -wal (None: the main file alone is unreadable).
    spectra_in_main_file: int | None = 0
    wal_bytes: int = 0
    notes: list[str] = dataclasses.field(default_factory=list)

    @property
    def ok(self) -> bool:
        """True when nothing is damaged."""
        return not self.problems

    def lines(self) -> list[str]:
        """The report as lines for a terminal."""
        out = [f"{self.path}: {'OK' if self.ok else 'DAMAGED'}"]
        out += [f"  problem: {p}" for p in self.problems]
        out.append(f"  trials: {self.trials}, spectra: {self.spectra}")
        if self.interrupted:
            ids = ", ".join(str(i) for i in self.interrupted[:20])
            more = " ..." if len(self.interrupted) > 20 else ""
            out.append(
                f"  interrupted trials (no stop recorded, kept with their data): {ids}{more}"
            )
        out += [f"  {n}" for n in self.notes]
        return out


def _count(conn: sqlite3.Connection, table: str) -> int:
    return int(conn.execute(f"SELECT count(*) FROM {table}").fetchone()[0])


def _main_file_only(path: Path) -> int | None:
    """Spectra in the main file read on its own (``immutable``: the -wal is ignored)."""
    from spectrogui.core.session.store import _file_uri

    try:
        conn = sqlite3.connect(f"{_file_uri(path)}?mode=ro&immutable=1", uri=True)
    except sqlite3.Error:
        return None
    try:
        return _count(conn, "spectra")
    except sqlite3.Error:
        return None
    finally:
        conn.close()


def check_session(path: str | os.PathLike) -> CheckReport:
    """Check ``path`` without writing to it (see the module docstring).

    Raises :class:`SessionError` if it is not a session at all (missing, not SQLite, ...);
    damage inside a session is reported in :attr:`CheckReport.problems`.
    """
    from spectrogui.core.session.store import Session

    path = Path(path)
    wal = Path(f"{path}-wal")
    wal_bytes = wal.stat().st_size if wal.exists() else 0
    session = Session.open(path, read_only=True)
    report = CheckReport(str(path), [], wal_bytes=wal_bytes)
    try:
        conn = session.conn
        try:
            rows = [r[0] for r in conn.execute("PRAGMA integrity_check(20)")]
        except sqlite3.DatabaseError as err:
            rows = [str(err)]
        if rows != ["ok"]:
            report.problems += [f"SQLite integrity check: {r}" for r in rows]
        try:
            trials = session.trials()
            report.trials = len(trials)
            report.interrupted = [t.id for t in trials if t.status == "interrupted"]
            report.spectra = _count(conn, "spectra")
        except (sqlite3.DatabaseError, SessionError, ValueError, TypeError, OverflowError) as err:
            report.problems.append(f"trials cannot be read ({err}).")
        report.problems += _blob_problems(session)
        if session.why_read_only:
            report.notes.append(f"read-only: {session.why_read_only}.")
    finally:
        session.close()
    if wal_bytes:
        alone = _main_file_only(path)
        report.spectra_in_main_file = alone
        if alone is None:
            report.notes.append(
                f"the main file cannot be read without {wal.name} ({wal_bytes} bytes): "
                "keep the two together, or make one file with `spectrogui copy`."
            )
        elif alone < report.spectra:
            report.notes.append(
                f"{wal.name} ({wal_bytes} bytes) holds {report.spectra - alone} spectra the "
                f"main file does not have yet ({alone} of {report.spectra} without it): keep "
                "it beside the file, open the session once for writing (review) or make one "
                "self-contained file with `spectrogui copy`."
            )
        else:
            report.notes.append(
                f"{wal.name} ({wal_bytes} bytes) is present but the main file already holds "
                "every spectrum."
            )
    else:
        report.spectra_in_main_file = report.spectra
    return report


def _blob_problems(session) -> list[str]:
    """Spectra and wavelength blobs whose length disagrees with their declared size."""
    conn = session.conn
    out = []
    try:
        bad = conn.execute(
            "SELECT count(*), min(id) FROM spectra WHERE length(counts) != n_pixels * "
            "CASE substr(dtype, 2) WHEN 'f8' THEN 8 WHEN 'f4' THEN 4 WHEN 'u2' THEN 2 "
            "WHEN 'i2' THEN 2 WHEN 'u4' THEN 4 WHEN 'i4' THEN 4 WHEN 'u1' THEN 1 "
            "WHEN 'i8' THEN 8 WHEN 'u8' THEN 8 ELSE -1 END"
        ).fetchone()
        if bad and bad[0]:
            out.append(
                f"{bad[0]} spectra have counts that do not match their pixel count and type "
                f"(first: spectrum {bad[1]})."
            )
        for name, wl in conn.execute("SELECT name, wavelengths FROM streams"):
            if wl is not None and (not isinstance(wl, bytes) or len(wl) % 8):
                out.append(f"stream {name!r} has a damaged wavelength axis.")
    except sqlite3.DatabaseError as err:
        out.append(f"spectra cannot be read ({err}).")
    return out


def copy_session(src: str | os.PathLike, dst: str | os.PathLike) -> int:
    """Copy session ``src`` to a new self-contained file ``dst`` (must not exist) with
    SQLite's backup API; safe while ``src`` is being recorded (the copy is the state of
    its last commit). Returns the bytes written. Raises :class:`SessionError`."""
    from spectrogui.core.session.store import Session

    src, dst = Path(src), Path(dst)
    if dst.exists():
        raise SessionError(dst, "already exists: choose a new file name.")
    problem = folder_problem(dst)
    if problem:
        raise SessionError(dst, f"cannot be written: {problem}")
    session = Session.open(src, read_only=True)
    folder = dst.parent if str(dst.parent) else Path(".")
    tmp = str(folder / f".{dst.name}.{os.getpid()}.partial")  # see spectrogui.leftovers
    try:
        out = sqlite3.connect(tmp)
        try:
            session.conn.backup(out)
            # One file: the copy does not need a -wal (DELETE journal while idle is the
            # same data; the app switches it back to WAL when it records into it).
            out.execute("PRAGMA journal_mode=DELETE")
            out.commit()
        finally:
            out.close()
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp made it private; a copy is an ordinary file
        os.replace(tmp, dst)
    except OSError as err:
        raise SessionError(dst, f"cannot be written: {describe_os_error(err)}.") from None
    except sqlite3.Error as err:
        raise SessionError(dst, f"cannot be written ({err}).") from None
    finally:
        session.close()
        for leftover in (tmp, f"{tmp}-journal", f"{tmp}-wal", f"{tmp}-shm"):
            try:
                os.unlink(leftover)
            except OSError:
                pass
    return dst.stat().st_size
