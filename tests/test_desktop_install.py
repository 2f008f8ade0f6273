"""`spectrogui install-desktop`: a valid menu entry for this installation, and its removal."""

from __future__ import annotations

import configparser
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from spectrogui.cli import main
from spectrogui.commands.install_desktop import desktop_entry, exec_quote

VALIDATOR = shutil.which("desktop-file-validate")


def read_entry(path: Path) -> dict[str, str]:
    parser = configparser.ConfigParser(interpolation=None, strict=True)
    parser.optionxform = str  # keys are case-sensitive
    parser.read_string(path.read_text(encoding="utf-8"))
    return dict(parser["Desktop Entry"])


def validate(path: Path) -> None:
    """desktop-file-validate's verdict (apt package desktop-file-utils); skipped without it."""
    if VALIDATOR is None:
        pytest.skip("desktop-file-validate not installed (apt-get install desktop-file-utils)")
    res = subprocess.run([VALIDATOR, str(path)], capture_output=True, text=True)
    assert res.returncode == 0 and not res.stdout.strip(), res.stdout + res.stderr


@pytest.fixture
def xdg_home(tmp_path, monkeypatch) -> Path:
    data = tmp_path / "xdg-data"
    monkeypatch.setenv("XDG_DATA_HOME", str(data))
    return data


def test_install_desktop_writes_a_valid_entry_that_starts_this_installation(xdg_home, capsys):
    assert main(["install-desktop"]) == 0
    entry_path = xdg_home / "applications" / "spectrogui.desktop"
    icon = xdg_home / "icons" / "hicolor" / "scalable" / "apps" / "spectrogui.svg"
    assert str(entry_path) in capsys.readouterr().out
    validate(entry_path)
    entry = read_entry(entry_path)
    assert entry["Name"] == "SpectroGUI"
    assert entry["Terminal"] == "false"  # the app writes its log file instead
    assert entry["Icon"] == "spectrogui" and icon.read_text().lstrip().startswith("<")
    program = shlex.split(entry["Exec"])
    # The script beside this interpreter (the venv's bin/spectrogui), not a bare name.
    assert program == [str(Path(sys.executable).absolute().parent / "spectrogui")]
    assert entry["TryExec"] == program[0]
    out = subprocess.run([*program, "--version"], capture_output=True, text=True, timeout=60)
    assert out.stdout.startswith("spectrogui ")


def test_install_desktop_with_a_rig_file_opens_that_rig(xdg_home, tmp_path):
    rig = tmp_path / "lab rig.toml"  # a space: the Exec line must quote it
    rig.write_text("# rig\n")
    assert main(["install-desktop", "--rig", str(rig)]) == 0
    entry_path = xdg_home / "applications" / "spectrogui.desktop"
    validate(entry_path)
    assert shlex.split(read_entry(entry_path)["Exec"])[1:] == ["--rig", str(rig)]


def test_uninstall_removes_the_entry_and_the_icon(xdg_home, capsys):
    assert main(["install-desktop"]) == 0
    assert main(["install-desktop", "--uninstall"]) == 0
    assert "removed" in capsys.readouterr().out
    assert not (xdg_home / "applications" / "spectrogui.desktop").exists()
    assert not list((xdg_home / "icons").rglob("spectrogui.svg"))
    assert main(["install-desktop", "--uninstall"]) == 0
    assert "nothing to remove" in capsys.readouterr().out


def test_a_missing_rig_file_is_one_line_not_a_traceback(xdg_home, tmp_path):
    with pytest.raises(SystemExit, match="does not exist"):
        main(["install-desktop", "--rig", str(tmp_path / "nope.toml")])
    assert not (xdg_home / "applications" / "spectrogui.desktop").exists()


def test_exec_arguments_are_quoted_as_the_desktop_entry_spec_says():
    assert exec_quote("/opt/spectrogui/spectrogui") == "/opt/spectrogui/spectrogui"
    assert exec_quote("/home/a b/x") == '"/home/a b/x"'
    assert exec_quote("100%") == "100%%"
    assert exec_quote('/a"$b') == '"/a\\\\"\\\\$b"'  # \" and \$, each backslash doubled
    assert "Exec=/x/spectrogui --rig emulated\n" in desktop_entry(
        ["/x/spectrogui", "--rig", "emulated"]
    )
