"""Opening, creating, checkpointing and closing a session file: the file side of
:class:`~spectrogui.core.session.store.Session`.

:class:`SessionFile` knows the file, not its contents: ``create`` makes a new one (schema
and metadata in the main file at once), ``open`` validates an existing one (missing, empty,
truncated, not SQLite, not a session, newer app: a :class:`SessionError` naming it) and
opens it read-write (migrating, folding a crash's leftover ``-wal``) or read-only (never
writing, ``immutable`` where the place is read-only), checkpoints fold the write-ahead log
into the main file (in a crash-surviving child: :mod:`.checkpointer`), and ``close`` folds
it in completely. :mod:`.store` adds the data and annotation API on top.
"""

from __future__ import annotations

import getpass
import json
import os
import sqlite3
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from spectrogui.core.session.checkpointer import Checkpointer
from spectrogui.core.session.errors import SessionError
from spectrogui.core.session.file_access import (
    describe_os_error,
    folder_problem,
    network_filesystem,
    read_only_reason,
)
from spectrogui.core.session.schema import SCHEMA_VERSION, check_schema, create_schema, migrate

if TYPE_CHECKING:  # create/open return the Session subclass they are called on
    from spectrogui.core.session.store import Session

__all__ = ["SessionFile", "SESSION_SUFFIX", "CHECKPOINT_INTERVAL_S", "default_author"]

SESSION_SUFFIX = ".sgsession"
#: Longest time (s) between two WAL checkpoints while recording: the main file alone is at
#: most this plus one commit interval behind what is committed.
CHECKPOINT_INTERVAL_S = 1.0


def default_author() -> str:
    """The operator name recorded with annotations (the login name)."""
    try:
        return getpass.getuser()
    except Exception:  # no login name in some containers
        return "unknown"


def _json(value: Any) -> str:
    return json.dumps(value, sort_keys=True, default=str)


class SessionFile:
    """An open ``.sgsession`` file (its connection, where it is, how it was opened). Use
    :meth:`create` or :meth:`open` of :class:`~.store.Session`, not the constructor."""

    def __init__(
        self, path: Path, conn: sqlite3.Connection, read_only: bool, *, why_read_only: str = ""
    ) -> None:
        self.path = path
        self.conn = conn
        self.read_only = read_only
        #: Why a read-only open used SQLite's ``immutable`` mode (the place is read-only), or "".
        self.why_read_only = why_read_only
        self._last_checkpoint = time.monotonic()
        #: Seconds the last checkpoint took (for the recorder's statistics), and how many ran.
        self.checkpoint_s = 0.0
        self.checkpoint_total_s = 0.0
        self.checkpoints = 0
        self._checkpointer: Checkpointer | None = None

    # -- opening -----------------------------------------------------------------------------
    @classmethod
    def create(cls, path: str | os.PathLike, *, metadata: dict[str, Any] | None = None) -> Session:
        """Create a new session file at ``path`` (must not exist) and open it for writing."""
        path = Path(path)
        if path.exists():
            raise SessionError(path, "already exists; open it to add to it.")
        problem = folder_problem(path)
        if problem:
            raise SessionError(path, f"cannot be created: {problem}")
        _refuse_network_fs(path)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise SessionError(path, f"cannot be created: {describe_os_error(err)}.") from None
        conn = cls._connect(path, read_only=False)
        try:
            conn.execute("PRAGMA journal_mode=WAL")
            create_schema(conn)
            now = time.time()
            base = {
                "schema_version": SCHEMA_VERSION,
                "created_at": now,
                "monotonic_origin_ns": time.monotonic_ns(),
                "wall_origin": now,
            }
            from spectrogui import __version__

            base["app_version"] = __version__
            base.update(metadata or {})
            conn.executemany(
                "INSERT INTO meta(key, value) VALUES (?, ?)",
                [(k, _json(v)) for k, v in base.items()],
            )
            conn.commit()
            # The schema into the main file at once: the file alone is always a session.
            conn.execute("PRAGMA wal_checkpoint(TRUNCATE)")
        except sqlite3.Error as err:
            conn.close()
            raise SessionError(path, f"could not be created ({err}).") from None
        return cls(path, conn, read_only=False)

    def checkpoint(self, *, truncate: bool = False) -> bool:
        """Copy the committed write-ahead log into the main file (``truncate``: and empty
        the ``-wal`` file). Returns True if every committed page is now in the main file
        (False while a reader holds an older snapshot, or another writer is busy)."""
        if self.read_only:
            return False
        t0 = time.perf_counter()
        try:
            row = self.conn.execute(
                f"PRAGMA wal_checkpoint({'TRUNCATE' if truncate else 'PASSIVE'})"
            ).fetchone()
        except sqlite3.Error:
            return False
        finally:
            self._last_checkpoint = time.monotonic()
        self.checkpoint_s = time.perf_counter() - t0
        self.checkpoint_total_s += self.checkpoint_s
        self.checkpoints += 1
        busy, log_pages, done = row if row else (1, -1, -1)
        return not busy and log_pages == done

    def start_checkpointer(self) -> None:
        """Start the background checkpointer now (:meth:`checkpoint_if_due` does at the
        recorder's first commit), so its crash-surviving child (:mod:`spectrogui.wal_guard`)
        runs from then on."""
        if self.read_only or self._checkpointer is not None:
            return
        try:
            # SPECTROGUI_CHECKPOINT_IN_PROCESS=1: the old way, for comparison (the bench)
            in_process = os.environ.get("SPECTROGUI_CHECKPOINT_IN_PROCESS") == "1"
            self._checkpointer = Checkpointer(self.path, use_child=not in_process)
        except sqlite3.Error:
            pass

    def checkpoint_if_due(self) -> bool:
        """Ask for a checkpoint if ``CHECKPOINT_INTERVAL_S`` has passed since the last one
        (the recorder calls this after each commit). It runs on a thread of its own
        (:class:`~.checkpointer.Checkpointer`), so a slow disk never delays a commit.
        Returns True if one was requested."""
        if self.read_only:
            return False
        self.start_checkpointer()  # from the first commit on: its child outlives a crash
        if time.monotonic() - self._last_checkpoint < CHECKPOINT_INTERVAL_S:
            return False
        self._last_checkpoint = time.monotonic()
        if self._checkpointer is None:
            return False
        self._checkpointer.request()
        return True

    @property
    def checkpoint_stats(self) -> tuple[int, float]:
        """(checkpoints run in the background, their total seconds)."""
        c = self._checkpointer
        return (0, 0.0) if c is None else (c.count, c.total_s)

    def _fold_leftover_wal(self) -> None:
        """After a crash the ``-wal`` still holds committed data: fold it into the main file
        so the file alone is the session again. Skipped (never waited for) while another
        process is writing."""
        wal = Path(f"{self.path}-wal")
        try:
            if not wal.exists() or wal.stat().st_size == 0:
                return
        except OSError:
            return
        self.conn.execute("PRAGMA busy_timeout=0")
        try:
            self.checkpoint(truncate=True)
        finally:
            self.conn.execute("PRAGMA busy_timeout=5000")

    @classmethod
    def open(cls, path: str | os.PathLike, *, read_only: bool = False) -> Session:
        """Open an existing session. Read-only never writes to the file, not even a migration.

        Raises :class:`SessionError` for a missing, empty, damaged, foreign or newer file.
        """
        path = Path(path)
        if not path.exists():
            raise SessionError(path, "does not exist.")
        if path.is_dir():
            raise SessionError(path, "is a folder, not a session file.")
        if path.stat().st_size == 0:
            raise SessionError(path, "is empty (0 bytes): not a session file.")
        with open(path, "rb") as fh:
            head = fh.read(16)
        if head != b"SQLite format 3\x00":
            raise SessionError(path, "is not a SpectroGUI session (not an SQLite file).")
        wal_exists = Path(f"{path}-wal").exists()
        if not wal_exists:
            cls._check_untouched(path)
        why = read_only_reason(path)
        if why and not read_only:
            raise SessionError(
                path,
                f"cannot be opened for writing: {why}. It opens read-only (info, review, "
                "export, train); to record into it or annotate it, copy it somewhere "
                "writable (spectrogui copy).",
            )
        if not read_only:
            _refuse_network_fs(path)
        immutable = bool(why) and not (wal_exists and Path(f"{path}-shm").exists())
        conn = cls._connect(path, read_only=read_only, immutable=immutable)
        try:
            if read_only:
                check_schema(conn, path)
            else:
                migrate(conn, path)
                conn.execute("PRAGMA journal_mode=WAL")
            session = cls(path, conn, read_only, why_read_only=why or "")
            session._probe()
            if not read_only:
                session._fold_leftover_wal()
        except sqlite3.DatabaseError as err:
            conn.close()
            raise SessionError(path, f"is damaged or truncated ({err}).") from None
        except SessionError:
            conn.close()
            raise
        return session

    @staticmethod
    def _check_untouched(path: Path) -> None:
        """Validate a file nobody is writing without creating SQLite's -wal/-shm beside it.

        ``immutable=1`` reads the file as it is on disk, which is all of it when no write-ahead
        log exists; a file that fails here is refused leaving its folder as it was.
        """
        try:
            probe = sqlite3.connect(f"{_file_uri(path)}?mode=ro&immutable=1", uri=True)
        except sqlite3.Error as err:
            raise SessionError(path, f"could not be opened ({err}).") from None
        try:
            check_schema(probe, path)
            probe.execute("PRAGMA quick_check(1)").fetchone()
        except sqlite3.DatabaseError as err:
            raise SessionError(path, f"is damaged or truncated ({err}).") from None
        finally:
            probe.close()

    @classmethod
    def open_or_create(
        cls, path: str | os.PathLike, *, metadata: dict[str, Any] | None = None
    ) -> Session:
        """Open ``path`` for writing if it exists, else create it."""
        path = Path(path)
        return cls.open(path) if path.exists() else cls.create(path, metadata=metadata)

    @staticmethod
    def _connect(path: Path, *, read_only: bool, immutable: bool = False) -> sqlite3.Connection:
        try:
            if read_only:
                # immutable: the place is read-only, so nobody can be writing it, and SQLite
                # must not try to create -shm/-wal beside it.
                flags = "mode=ro&immutable=1" if immutable else "mode=ro"
                conn = sqlite3.connect(
                    f"{_file_uri(path)}?{flags}", uri=True, check_same_thread=False, timeout=5.0
                )
            else:
                conn = sqlite3.connect(path, check_same_thread=False, timeout=5.0)
                # NORMAL in WAL mode: a committed batch survives the app being killed.
                conn.execute("PRAGMA synchronous=NORMAL")
            conn.execute("PRAGMA foreign_keys=ON")
        except sqlite3.DatabaseError as err:
            raise SessionError(path, f"is damaged or truncated ({err}).") from None
        except sqlite3.Error as err:
            raise SessionError(path, f"could not be opened ({err}).") from None
        return conn

    def _probe(self) -> None:
        """Touch every table once so damage shows up at open, not in the middle of review."""
        self.conn.execute("PRAGMA quick_check(1)").fetchone()
        for table in ("meta", "trials", "spectra", "label_events"):
            self.conn.execute(f"SELECT count(*) FROM {table}").fetchone()

    def close(self) -> None:
        """Commit pending writes, fold the write-ahead log into the file and close it."""
        try:
            if self._checkpointer is not None:
                self._checkpointer.close()
                self._checkpointer = None
            if not self.read_only:
                self.conn.commit()
                self.conn.execute("PRAGMA busy_timeout=0")  # another writer: leave it be
                self.checkpoint(truncate=True)
        finally:
            self.conn.close()

    def __enter__(self) -> Session:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def commit(self) -> None:
        """Make every write so far durable (survives the app being killed)."""
        self.conn.commit()

    def _need_writable(self) -> None:
        if self.read_only:
            raise SessionError(self.path, "is open read-only.")


def _refuse_network_fs(path: Path) -> None:
    """Writing a WAL-mode SQLite file on NFS/SMB can corrupt it: refuse, saying what to do."""
    fstype = network_filesystem(path)
    if fstype:
        raise SessionError(
            path,
            f"is on a network filesystem ({fstype}), where SQLite's write-ahead log is not "
            "safe and the session could be corrupted: record to a local folder, then copy "
            "the finished file there (spectrogui copy).",
        )


def _file_uri(path: Path) -> str:
    """``file:`` URI of ``path`` with ``?``, ``#`` and ``%`` in the name escaped."""
    from urllib.parse import quote

    return "file:" + quote(str(path.resolve()), safe="/")
