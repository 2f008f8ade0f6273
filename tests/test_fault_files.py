"""Session files in unlucky places and states: read-only folders (as a user without root's
privileges), network filesystems, left after a crash (the -wal), leftovers of killed runs;
``spectrogui check`` and ``spectrogui copy``."""

from __future__ import annotations

import os
import pwd
import shutil
import sqlite3
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

from spectrogui import cli
from spectrogui.core.session import Session
from spectrogui.core.session.file_access import filesystem_type, network_filesystem
from spectrogui.core.session.integrity import check_session


def make_session(path: Path, n: int = 5) -> Path:
    with Session.create(path, metadata={"rig": "sim"}) as s:
        s.register_stream("spectrometer", "spectrum", wavelengths=np.linspace(400, 900, 8))
        tid = s.begin_trial(t_ns=0, label="kiwi/real")
        s.insert_spectra(
            [
                ("spectrometer", tid, i, i, i, None, 10.0, 1, None, np.full(8, float(i)))
                for i in range(n)
            ]
        )
        s.end_trial(tid, t_ns=n)
    return path


def crashed_session(path: Path, n_before: int = 5, n_after: int = 7) -> Path:
    """A session whose last ``n_after`` spectra are only in its -wal, as after a SIGKILL
    (a second connection keeps the WAL from being folded in when the writer closes)."""
    make_session(path, n_before)
    holder = sqlite3.connect(path)
    holder.execute("PRAGMA wal_autocheckpoint=0")
    holder.execute("BEGIN")
    holder.execute("SELECT count(*) FROM spectra").fetchone()  # a reader pins the WAL
    w = sqlite3.connect(path)
    w.execute("PRAGMA wal_autocheckpoint=0")
    blob = np.zeros(8).tobytes()
    w.executemany(
        "INSERT INTO spectra(stream, trial_id, seq, t_ns, integration_ms, scans, dtype, "
        "n_pixels, counts) VALUES ('spectrometer', 1, ?, ?, 10.0, 1, '<f8', 8, ?)",
        [(100 + i, 100 + i, blob) for i in range(n_after)],
    )
    w.commit()
    # Keep the -wal: copy the three files as they are now, as a crash would leave them.
    crash = path.with_name("crash-" + path.name)
    for suffix in ("", "-wal", "-shm"):
        shutil.copy(f"{path}{suffix}", f"{crash}{suffix}")
    w.close()
    holder.rollback()
    holder.close()
    return crash


def main_file_spectra(path: Path) -> int:
    """Spectra in the main file alone, as a technician who copied only it would have."""
    alone = path.with_name("alone-" + path.name)
    shutil.copy(path, alone)
    with sqlite3.connect(alone) as c:
        return c.execute("SELECT count(*) FROM spectra").fetchone()[0]


def test_check_reports_spectra_only_in_the_wal_and_copy_makes_one_file(tmp_path, capsys):
    crash = crashed_session(tmp_path / "k.sgsession")
    assert main_file_spectra(crash) == 5
    before = [Path(f"{crash}{s}").read_bytes() for s in ("", "-wal")]
    report = check_session(crash)
    assert report.ok and report.spectra == 12 and report.spectra_in_main_file == 5
    assert any("7 spectra the main file does not have" in n for n in report.notes)
    assert [Path(f"{crash}{s}").read_bytes() for s in ("", "-wal")] == before  # read-only
    assert cli.main(["copy", str(crash), str(tmp_path / "one.sgsession")]) == 0
    assert "one file" in capsys.readouterr().out
    assert main_file_spectra(tmp_path / "one.sgsession") == 12
    assert not Path(f"{tmp_path / 'one.sgsession'}-wal").exists()


def test_opening_a_crashed_session_for_writing_folds_its_wal_into_the_file(tmp_path):
    crash = crashed_session(tmp_path / "k.sgsession")
    Session.open(crash).close()
    assert main_file_spectra(crash) == 12
    assert not Path(f"{crash}-wal").exists() or Path(f"{crash}-wal").stat().st_size == 0


def test_a_periodic_checkpoint_keeps_the_main_file_current(tmp_path, monkeypatch):
    import spectrogui.core.session.session_file as store

    monkeypatch.setattr(store, "CHECKPOINT_INTERVAL_S", 0.0)
    s = Session.create(tmp_path / "p.sgsession")
    s.register_stream("spectrometer", "spectrum", wavelengths=np.linspace(400, 900, 8))
    pin = sqlite3.connect(tmp_path / "p.sgsession")  # keeps close() from hiding the result
    s.insert_spectra(
        [("spectrometer", None, i, i, i, None, 1.0, 1, None, np.zeros(8)) for i in range(3)]
    )
    s.commit()
    assert main_file_spectra(tmp_path / "p.sgsession") == 0  # still only in the -wal
    assert s.checkpoint_if_due()  # runs on the checkpoint thread
    deadline = time.monotonic() + 10
    while main_file_spectra(tmp_path / "p.sgsession") < 3 and time.monotonic() < deadline:
        time.sleep(0.02)
    assert main_file_spectra(tmp_path / "p.sgsession") == 3
    pin.close()
    s.close()


def test_copy_refuses_an_existing_target_and_leaves_both_as_they_were(tmp_path, capsys):
    make_session(tmp_path / "a.sgsession")
    (tmp_path / "b.sgsession").write_text("mine")
    assert cli.main(["copy", str(tmp_path / "a.sgsession"), str(tmp_path / "b.sgsession")]) == 1
    assert "already exists" in capsys.readouterr().err
    assert (tmp_path / "b.sgsession").read_text() == "mine"


# --------------------------------------------------------------- read-only, without root
def _as_nobody(argv: list[str], log: Path) -> int:
    """Run ``spectrogui ARGV`` in a forked child with nobody's uid/gid (root ignores file
    permissions, so a read-only test must drop them); stderr goes to ``log``."""
    nobody = pwd.getpwnam("nobody")
    pid = os.fork()
    if pid == 0:  # pragma: no cover - the child
        code = 99
        try:
            fd = os.open(log, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o666)
            os.dup2(fd, 2)
            os.dup2(fd, 1)
            os.setgroups([])
            os.setgid(nobody.pw_gid)
            os.setuid(nobody.pw_uid)
            sys.stderr = os.fdopen(2, "w", buffering=1)
            sys.stdout = os.fdopen(1, "w", buffering=1)
            code = cli.main(argv)
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 2
        except BaseException:
            code = 98
        finally:
            os._exit(code)
    _, status = os.waitpid(pid, 0)
    return os.waitstatus_to_exitcode(status)


@pytest.fixture
def readonly_folder():
    if os.geteuid() != 0:
        pytest.skip("needs root to create a folder another user cannot write")
    try:
        pwd.getpwnam("nobody")
    except KeyError:
        pytest.skip("no 'nobody' user to drop privileges to")
    folder = Path(tempfile.mkdtemp(prefix="sg-ro-"))
    folder.chmod(0o755)
    yield folder
    shutil.rmtree(folder, ignore_errors=True)


def test_a_session_in_a_folder_the_user_cannot_write_opens_read_only(readonly_folder):
    path = make_session(readonly_folder / "cd.sgsession")
    path.chmod(0o644)
    log = readonly_folder / "log.txt"
    log.touch()
    log.chmod(0o666)
    before = sorted(p.name for p in readonly_folder.iterdir())
    assert _as_nobody(["info", str(path), "--json"], log) == 0, log.read_text()
    assert '"spectrometer": 5' in log.read_text()
    assert _as_nobody(["check", str(path)], log) == 0, log.read_text()
    assert "read-only" in log.read_text()
    assert sorted(p.name for p in readonly_folder.iterdir()) == before  # no -wal, no -shm


def test_recording_into_a_folder_the_user_cannot_write_says_so(readonly_folder):
    log = readonly_folder / "log.txt"
    log.touch()
    log.chmod(0o666)
    out = readonly_folder / "new.sgsession"
    code = _as_nobody(["record", "--sim", "--seconds", "1", "--out", str(out)], log)
    text = log.read_text()
    assert code == 2, text
    assert "read-only" in text and str(readonly_folder) in text and "damaged" not in text
    assert not out.exists()


def test_a_session_opened_for_writing_in_a_read_only_folder_is_told_so(readonly_folder):
    path = make_session(readonly_folder / "cd.sgsession")
    log = readonly_folder / "log.txt"
    log.touch()
    log.chmod(0o666)
    code = _as_nobody(["record", "--sim", "--seconds", "1", "--out", str(path)], log)
    assert code == 2
    assert "read-only" in log.read_text() and "damaged" not in log.read_text()


# ---------------------------------------------------------------------- network folders
def test_network_filesystems_are_recognised_from_the_mount_table(monkeypatch):
    import spectrogui.core.session.file_access as fa

    mounts = [("/", "ext4"), ("/mnt/nas", "nfs4"), ("/mnt/smb share", "cifs")]
    monkeypatch.setattr(fa, "_mounts", lambda: mounts)
    monkeypatch.delenv("SPECTROGUI_ASSUME_NETWORK_FS", raising=False)
    assert network_filesystem("/mnt/nas/lab/run.sgsession") == "nfs4"
    assert network_filesystem("/mnt/smb share/x.sgsession") == "cifs"
    assert network_filesystem("/home/me/x.sgsession") is None
    assert filesystem_type("/mnt/nasty/x") == "ext4"  # a prefix of a name is not its mount


def _fake_share(monkeypatch, tmp_path) -> Path:
    """A folder the network-filesystem check takes for an NFS share (a fake mount table)."""
    import spectrogui.core.session.file_access as fa

    share = tmp_path / "nas"
    share.mkdir()
    mounts = [("/", "ext4"), (os.path.realpath(share), "nfs4")]
    monkeypatch.setattr(fa, "_mounts", lambda: mounts)
    monkeypatch.delenv("SPECTROGUI_ASSUME_NETWORK_FS", raising=False)
    monkeypatch.setenv("SPECTROGUI_STAGING_DIR", str(tmp_path / "local"))
    return share


def test_recording_onto_a_network_share_records_locally_then_moves_the_finished_file(
    tmp_path, monkeypatch, capsys
):
    share = _fake_share(monkeypatch, tmp_path)
    out = share / "n.sgsession"
    assert cli.main(["record", "--sim", "--seconds", "0.5", "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "is on a network filesystem (nfs4)" in err and "recording it in" in err
    assert f"moved the session to {out}" in err
    # one file on the share, nothing of SQLite beside it, nothing left in the local folder
    assert sorted(p.name for p in share.iterdir()) == ["n.sgsession"]
    assert list((tmp_path / "local").iterdir()) == []
    with Session.open(out, read_only=True) as s:
        (trial,) = s.trials()
        assert trial.status == "completed" and trial.counts["spectrometer"] > 0

    # recording into it again: a local copy is recorded into and moved back, one more trial
    assert cli.main(["record", "--sim", "--seconds", "0.5", "--out", str(out)]) == 0
    assert "recording a copy of it in" in capsys.readouterr().err
    with Session.open(out, read_only=True) as s:
        assert [t.status for t in s.trials()] == ["completed", "completed"]
    assert sorted(p.name for p in share.iterdir()) == ["n.sgsession"]


def test_collect_onto_a_network_share_also_records_locally_and_moves_the_file(
    tmp_path, monkeypatch, capsys
):
    share = _fake_share(monkeypatch, tmp_path)
    plan = tmp_path / "plan.toml"
    plan.write_text(
        'format = "spectrogui-plan"\nversion = 1\nrepeats = 1\nclasses = ["kiwi/real"]\n'
    )
    out = share / "c.sgsession"
    argv = ["collect", "--plan", plan, "--out", out, "--yes", "--time-scale", "4"]
    assert cli.main([str(a) for a in argv]) == 0
    err = capsys.readouterr().err
    assert "is on a network filesystem (nfs4)" in err and f"moved the session to {out}" in err
    assert sorted(p.name for p in share.iterdir()) == ["c.sgsession"]
    with Session.open(out, read_only=True) as s:
        assert [(t.label, t.status) for t in s.trials()] == [("kiwi/real", "completed")]


def test_a_local_recording_for_the_share_left_by_a_crash_is_named_at_the_next_recording(
    tmp_path, monkeypatch, capsys
):
    share = _fake_share(monkeypatch, tmp_path)
    dead = 2**22 + 12345  # above pid_max's default: no such process
    (tmp_path / "local").mkdir()
    stranded = make_session(tmp_path / "local" / f"{dead}-n.sgsession")
    assert (
        cli.main(["record", "--sim", "--seconds", "0.3", "--out", str(share / "n.sgsession")]) == 0
    )
    err = capsys.readouterr().err
    assert f"An earlier recording for it was never moved: {stranded}" in err
    assert stranded.exists()  # never removed: it holds a recording


def test_a_session_that_cannot_be_moved_to_the_share_is_kept_locally_and_named(
    tmp_path, monkeypatch, capsys
):
    share = _fake_share(monkeypatch, tmp_path)
    out = share / "n.sgsession"
    import spectrogui.core.session.staging as staging

    def unplugged(*_args, **_kw):
        raise OSError(5, "Input/output error", str(out))

    monkeypatch.setattr(staging.os, "replace", unplugged)
    assert cli.main(["record", "--sim", "--seconds", "0.5", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    (kept,) = (tmp_path / "local").glob("*n.sgsession")
    assert f"it is kept in {kept}" in err and "Traceback" not in err
    assert not out.exists() and list(share.iterdir()) == []
    with Session.open(kept, read_only=True) as s:
        assert s.trials()[0].counts["spectrometer"] > 0


def test_with_every_folder_taken_for_a_network_one_recording_is_refused(
    tmp_path, monkeypatch, capsys
):
    monkeypatch.setenv("SPECTROGUI_ASSUME_NETWORK_FS", "1")
    out = tmp_path / "n.sgsession"
    assert cli.main(["record", "--sim", "--seconds", "1", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "no local folder to record in" in err and "SPECTROGUI_STAGING_DIR" in err
    assert not out.exists()


# ------------------------------------------------------------------------------ leftovers
def test_leftovers_of_killed_exports_and_imports_are_removed_with_a_message(tmp_path, capsys):
    dead = 2**22 + 12345  # above pid_max's default: no such process
    make_session(tmp_path / "s.sgsession")
    (tmp_path / f".s.csv.{dead}.partial").write_text("half a file")
    (tmp_path / f".out.{dead}.partial").mkdir()
    (tmp_path / f".out.{dead}.partial" / "x.csv").write_text("x" * 1000)
    (tmp_path / f".x.sgsession.{dead}.importing").write_text("half")
    (tmp_path / f".x.sgsession.{dead}.importing-wal").write_text("half")
    mine = tmp_path / f".y.csv.{os.getpid()}.partial"  # a live process: kept
    mine.write_text("in progress")
    assert cli.main(["info", str(tmp_path / "s.sgsession")]) == 0
    err = capsys.readouterr().err
    assert "removed 4 unfinished file(s)" in err and str(tmp_path) in err
    left = sorted(p.name for p in tmp_path.iterdir() if not p.name.endswith(("-wal", "-shm")))
    assert left == sorted(["s.sgsession", mine.name])
