"""`spectrogui install-udev`: the shipped rules, printed or installed, and which groups to join."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from spectrogui.cli import main

ROOT = Path(__file__).resolve().parents[1]
RULES = (ROOT / "packaging" / "udev" / "99-spectrogui.rules").read_text()


def test_print_writes_the_shipped_rules_to_stdout_and_how_to_install_to_stderr(capsys):
    assert main(["install-udev", "--print"]) == 0
    out = capsys.readouterr()
    assert out.out == RULES  # pipeable into sudo tee
    assert 'ATTR{idVendor}=="0bd7"' in out.out  # the StellarNet rule
    assert "sudo" in out.err and "install-udev" in out.err
    assert "plugdev" in out.err and "spectrogui probe" in out.err


@pytest.mark.skipif(os.geteuid() != 0, reason="installing needs root")
def test_as_root_it_installs_the_rules_and_names_the_groups(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("SUDO_USER", "technician")
    target = tmp_path / "rules.d"
    assert main(["install-udev", "--rules-dir", str(target)]) == 0
    installed = target / "99-spectrogui.rules"
    assert installed.read_text() == RULES
    assert oct(installed.stat().st_mode & 0o777) == "0o644"
    out = capsys.readouterr().out
    assert f"installed {installed}" in out
    # The person behind sudo is told what to join (or that the group is missing here).
    assert "technician" in out or "no group" in out


def test_a_folder_that_cannot_be_written_is_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(os, "geteuid", lambda: 0)
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert main(["install-udev", "--rules-dir", str(blocker / "sub")]) == 1
    err = capsys.readouterr().err
    assert err.startswith("spectrogui install-udev: cannot write") and "\n" == err[-1]
