"""Record a session bound for a network folder locally, then move the finished file there.

SQLite's write-ahead log needs shared memory that NFS, SMB and other network filesystems do
not give, so a session is never written on one (:func:`~.file_access.network_filesystem`).
Labs still want their sessions on the NAS: :func:`stage_for` picks a local folder
(``SPECTROGUI_STAGING_DIR``, else ``~/.cache/spectrogui/staging``, else
``/var/tmp/spectrogui-staging``, else the temporary folder: the first that is local and
writable), copies an existing target there first (SQLite's backup API: a consistent copy
even of a file with a ``-wal``), and :meth:`Staging.publish` moves the finished, closed file
to the target: copied beside it as ``.NAME.PID.partial`` (what a killed move leaves is
cleaned up by :mod:`spectrogui.leftovers`), synced, renamed over the target in one step,
then the local copy removed. The file on the share is in rollback-journal mode, so opening
it there (read-only review) needs no ``-shm`` beside it; it goes back to WAL mode whenever
it is opened for writing. Until then the session is safe in the local folder, and every
message names it.
"""

from __future__ import annotations

import os
import shutil
import sqlite3
import tempfile
from dataclasses import dataclass
from pathlib import Path

from spectrogui.core.session.errors import SessionError
from spectrogui.core.session.file_access import describe_os_error, network_filesystem

__all__ = ["Staging", "stage_for", "staging_folder"]

#: Environment variable naming the local folder sessions for network folders are recorded in.
STAGING_ENV = "SPECTROGUI_STAGING_DIR"


def staging_folder() -> Path:
    """The local, writable folder sessions bound for a network folder are recorded in.
    SessionError (naming the candidates) when none is local and writable."""
    env = os.environ.get(STAGING_ENV)
    candidates = [Path(env)] if env else []
    candidates += [
        Path.home() / ".cache" / "spectrogui" / "staging",
        Path("/var/tmp/spectrogui-staging"),
        Path(tempfile.gettempdir())
        / f"spectrogui-staging-{os.getuid() if hasattr(os, 'getuid') else 0}",
    ]
    for folder in candidates:
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError:
            continue
        if os.access(folder, os.W_OK) and not network_filesystem(folder):
            return folder
    raise SessionError(
        candidates[0],
        "no local folder to record in before moving the session to the network folder "
        f"(tried {', '.join(str(c) for c in candidates)}): set {STAGING_ENV} to a local folder.",
    )


@dataclass
class Staging:
    """A session recorded at ``local`` for ``target`` on the network filesystem ``fstype``."""

    target: Path
    local: Path
    fstype: str
    existed: bool
    #: Local files of earlier recordings for the same target that never got moved (the
    #: process that recorded them is gone: it crashed or was killed).
    stranded: tuple[Path, ...] = ()

    def announce(self) -> str:
        """One line saying what happens."""
        what = "a copy of it" if self.existed else "it"
        earlier = ""
        if self.stranded:
            earlier = (
                f" An earlier recording for it was never moved: {', '.join(map(str, self.stranded))}"
                " (check it with spectrogui check, move it with spectrogui copy)."
            )
        return (
            f"{self.target} is on a network filesystem ({self.fstype}), where SQLite's "
            f"write-ahead log is unsafe: recording {what} in {self.local} and moving the "
            f"finished file there (should this stop before, the session stays in {self.local})."
            + earlier
        )

    def publish(self) -> Path:
        """Move the closed session at ``local`` to ``target`` (one rename on the share, so
        the target is the old file or the new one, never half). Returns the target.
        SessionError (the local file is kept and named) if the move fails."""
        if not self.local.exists():
            return self.target
        tmp = self.target.with_name(f".{self.target.name}.{os.getpid()}.partial")
        try:  # rollback-journal mode on the share: readers there need no -shm/-wal
            conn = sqlite3.connect(self.local)
            try:
                conn.execute("PRAGMA journal_mode=DELETE")
            finally:
                conn.close()
        except sqlite3.Error:
            pass  # still a whole file: the WAL was folded in when the session closed
        try:
            with open(self.local, "rb") as src, open(tmp, "wb") as dst:
                shutil.copyfileobj(src, dst, 1 << 20)
                dst.flush()
                os.fsync(dst.fileno())
            os.replace(tmp, self.target)
            _fsync_folder(self.target.parent)
        except OSError as err:
            try:
                tmp.unlink(missing_ok=True)
            except OSError:
                pass
            raise SessionError(
                self.target,
                f"could not receive the recorded session ({describe_os_error(err)}); it is "
                f"kept in {self.local}: move it there yourself (spectrogui copy).",
            ) from None
        for suffix in ("", "-wal", "-shm"):
            try:
                Path(f"{self.local}{suffix}").unlink(missing_ok=True)
            except OSError:
                pass
        return self.target


def _fsync_folder(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def stage_for(target: str | os.PathLike) -> Staging | None:
    """A :class:`Staging` when ``target`` is on a network filesystem (an existing target
    copied to the local folder first), else None. SessionError when no local folder is
    found or the existing target cannot be read."""
    target = Path(os.path.abspath(target))
    fstype = network_filesystem(target)
    if not fstype:
        return None
    folder = staging_folder()
    local = folder / f"{os.getpid()}-{target.name}"
    for suffix in ("", "-wal", "-shm"):
        Path(f"{local}{suffix}").unlink(missing_ok=True)
    stranded = tuple(
        p for p in sorted(folder.glob(f"*-{target.name}")) if _stranded(p, target.name)
    )
    existed = target.exists()
    if existed:
        try:
            src = sqlite3.connect(f"file:{target}?mode=ro", uri=True)
            try:
                dst = sqlite3.connect(local)
                try:
                    src.backup(dst)
                finally:
                    dst.close()
            finally:
                src.close()
        except sqlite3.Error as err:
            local.unlink(missing_ok=True)
            raise SessionError(target, f"could not be copied to {local} ({err}).") from None
    return Staging(target, local, fstype, existed, stranded)


def _stranded(path: Path, name: str) -> bool:
    """``PID-NAME`` of a process that is gone."""
    pid = path.name[: -len(name) - 1]
    if not pid.isdigit() or int(pid) == os.getpid():
        return False
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return True
    except OSError:
        return False
    return False
