"""Where a session file may be written, and how to open one that may not be.

SQLite in WAL mode writes two files beside the session (``-wal``, ``-shm``), even to read,
unless the file is opened ``immutable``. A session on a CD, a write-protected share or in
another user's folder is perfectly readable that way; these helpers decide which way to
open it and say, in one line, what is read-only.

Network filesystems (NFS, SMB/CIFS, SSHFS, ...) do not give SQLite's WAL mode the shared
memory it relies on: :func:`network_filesystem` names the one a path is on, so recording
can go to a local folder and the finished file be moved there.
"""

from __future__ import annotations

import errno
import os
from pathlib import Path

__all__ = [
    "NAME_MAX",
    "describe_os_error",
    "filesystem_type",
    "folder_problem",
    "name_problem",
    "network_filesystem",
    "read_only_reason",
]

#: Longest file name (bytes) most filesystems accept.
NAME_MAX = 255

# Filesystem types (from /proc/mounts) on which SQLite's WAL shared memory is unsafe.
_NETWORK_FS = {
    "nfs",
    "nfs4",
    "cifs",
    "smb3",
    "smbfs",
    "sshfs",
    "fuse.sshfs",
    "afs",
    "9p",
    "ncpfs",
    "fuse.rclone",
    "fuse.gvfsd-fuse",
    "davfs",
    "fuse.davfs2",
    "glusterfs",
    "fuse.glusterfs",
    "ceph",
    "fuse.ceph",
    "lustre",
    "gpfs",
}


def _mounts() -> list[tuple[str, str]]:
    """``[(mount point, fs type), ...]`` from /proc/mounts (empty where there is none)."""
    try:
        with open("/proc/mounts", encoding="utf-8", errors="replace") as fh:
            lines = fh.read().splitlines()
    except OSError:
        return []
    out = []
    for line in lines:
        parts = line.split()
        if len(parts) >= 3:
            # /proc/mounts escapes spaces etc. as octal (\040)
            point = parts[1].encode().decode("unicode_escape")
            out.append((point, parts[2]))
    return out


def filesystem_type(path: str | os.PathLike) -> str | None:
    """The type (``ext4``, ``nfs4``, ``tmpfs``, ...) of the filesystem holding ``path`` (or
    its nearest existing parent); None where /proc/mounts cannot tell."""
    try:
        real = os.path.realpath(path)  # resolves the part that exists
    except (OSError, ValueError):
        real = os.path.abspath(path)
    best, best_type = "", None
    for point, fstype in _mounts():
        if (real == point or real.startswith(point.rstrip("/") + "/")) and len(point) >= len(best):
            best, best_type = point, fstype
    return best_type


def network_filesystem(path: str | os.PathLike) -> str | None:
    """The network filesystem type ``path`` is on (``nfs4``, ``cifs``, ...), None if local.

    ``SPECTROGUI_ASSUME_NETWORK_FS=1`` makes every path count as on a network filesystem
    (for tests and for a share this check does not recognise).
    """
    if os.environ.get("SPECTROGUI_ASSUME_NETWORK_FS") == "1":
        return "network (SPECTROGUI_ASSUME_NETWORK_FS)"
    fstype = filesystem_type(path)
    if fstype is None:
        return None
    if fstype in _NETWORK_FS or fstype.startswith("fuse.") and "ssh" in fstype:
        return fstype
    return None


def _writable(path: Path) -> bool:
    return os.access(path, os.W_OK)


def read_only_reason(path: str | os.PathLike) -> str | None:
    """Why ``path`` (an existing session file) cannot be opened for writing, or None.

    SQLite needs to write the file and create ``-wal``/``-shm`` files in its folder.
    """
    p = Path(path)
    folder = p.parent if str(p.parent) else Path(".")
    if not _writable(p):
        return f"the file is read-only (no write permission on {p})"
    if not _writable(folder):
        return f"its folder {folder} is read-only (SQLite must create {p.name}-wal there)"
    return None


def name_problem(path: str | os.PathLike) -> str | None:
    """What is wrong with ``path`` as the name of a new file, or None."""
    p = Path(path)
    if len(os.fsencode(p.name)) > NAME_MAX:
        return (
            f"the file name is too long ({len(os.fsencode(p.name))} bytes; "
            f"most filesystems allow {NAME_MAX}): choose a shorter name."
        )
    return None


def folder_problem(path: str | os.PathLike) -> str | None:
    """What stops a new file being written at ``path`` (name, folder), or None.

    Checks the name length (of every part), that the parent chain is made of folders (not a
    file named like one), and that the nearest existing folder is writable.
    """
    for part in Path(path).parts:
        problem = name_problem(part)
        if problem:
            return problem
    p = Path(os.path.abspath(path))
    parent = p.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        return f"{parent} is a file, not a folder: choose a path inside a folder."
    if not _writable(parent):
        return f"the folder {parent} is read-only (or not yours): choose another folder."
    return None


def describe_os_error(err: OSError) -> str:
    """One line for an OSError while writing (disk full, read-only, name too long ...)."""
    names = {
        errno.ENOSPC: "the disk is full",
        errno.EDQUOT: "the disk quota is exhausted",
        errno.EROFS: "the filesystem is read-only",
        errno.EACCES: "permission denied",
        errno.EPERM: "permission denied",
        errno.ENAMETOOLONG: "the file name is too long",
        errno.ENOTDIR: "a part of the path is a file, not a folder",
        errno.EISDIR: "it is a folder",
    }
    what = names.get(err.errno or 0, err.strerror or str(err))
    where = f" ({err.filename})" if err.filename else ""
    return f"{what}{where}"
