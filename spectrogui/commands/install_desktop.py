"""``spectrogui install-desktop [--rig FILE] [--uninstall]``: SpectroGUI in the desktop menu.

Writes ``spectrogui.desktop`` to ``$XDG_DATA_HOME/applications`` and the icon to
``$XDG_DATA_HOME/icons/hicolor/scalable/apps`` (default ``~/.local/share``), for this user
only. The entry starts this installation (see :func:`~spectrogui.commands.launcher.
launcher_command`) without a terminal: the app writes what it logs to its log file
(``spectrogui.log`` in the app's home, Help > Open log file). ``--uninstall`` removes both.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
from pathlib import Path

NAME = "install-desktop"
HELP = "add SpectroGUI to this user's desktop menu (or remove it: --uninstall)"

DESKTOP_FILE = "spectrogui.desktop"
ICON_NAME = "spectrogui"
_RESERVED = set(" \t\n\"'\\><~|&;$*?#()`")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments: ``--rig FILE`` and ``--uninstall``."""
    parser.add_argument(
        "--rig",
        metavar="sim|emulated|FILE",
        help="rig the menu entry opens (default: the simulated rig); a FILE is stored "
        "with its absolute path",
    )
    parser.add_argument(
        "--uninstall", action="store_true", help="remove the menu entry and the icon"
    )


def data_home() -> Path:
    """``$XDG_DATA_HOME`` or ``~/.local/share``."""
    value = os.environ.get("XDG_DATA_HOME")
    return Path(value) if value and os.path.isabs(value) else Path.home() / ".local" / "share"


def desktop_path() -> Path:
    """Where the menu entry goes."""
    return data_home() / "applications" / DESKTOP_FILE


def icon_path() -> Path:
    """Where the icon goes (the hicolor theme's scalable size)."""
    return data_home() / "icons" / "hicolor" / "scalable" / "apps" / f"{ICON_NAME}.svg"


def exec_quote(arg: str) -> str:
    """One argument of an ``Exec=`` line as the Desktop Entry Specification wants it:
    quoted when it holds a reserved character, ``%`` doubled, escapes for the key file."""
    arg = arg.replace("%", "%%")
    if any(c in _RESERVED for c in arg):
        inner = "".join("\\" + c if c in '"`$\\' else c for c in arg)
        arg = f'"{inner}"'
    return _keyfile_escape(arg)


def _keyfile_escape(value: str) -> str:
    """A string value as the key file stores it (backslash doubled)."""
    return value.replace("\\", "\\\\")


def desktop_entry(command: list[str]) -> str:
    """The ``.desktop`` file's text for ``command`` (absolute program path first)."""
    from spectrogui import __version__

    exec_line = " ".join(exec_quote(a) for a in command)
    return (
        "[Desktop Entry]\n"
        "Type=Application\n"
        "Version=1.0\n"
        "Name=SpectroGUI\n"
        "GenericName=Spectroscopy gripper\n"
        "Comment=Record, calibrate and classify pre-grasp spectra from a robot gripper\n"
        f"Exec={exec_line}\n"
        f"TryExec={_keyfile_escape(command[0])}\n"
        f"Icon={ICON_NAME}\n"
        "Terminal=false\n"
        "StartupNotify=true\n"
        "StartupWMClass=SpectroGUI\n"
        "Categories=Science;Physics;Robotics;\n"
        "Keywords=spectrometer;gripper;robot;classification;UR3e;Robotiq;\n"
        f"X-SpectroGUI-Version={__version__}\n"
    )


def _refresh_menu(applications: Path) -> None:
    """Tell the desktop about the change where the tool exists (menus also notice alone)."""
    tool = shutil.which("update-desktop-database")
    if tool:
        subprocess.run([tool, "-q", str(applications)], check=False, capture_output=True)


def _rig_argument(rig: str | None) -> list[str]:
    if rig is None or rig == "sim":
        return []
    if rig == "emulated":
        return ["--rig", "emulated"]
    path = Path(rig).expanduser().absolute()
    if not path.is_file():
        raise SystemExit(f"spectrogui install-desktop: rig file {rig} does not exist")
    return ["--rig", str(path)]


def run(args) -> int:
    """Write (or remove) the entry and the icon; prints what it did."""
    entry, icon = desktop_path(), icon_path()
    if args.uninstall:
        removed = [p for p in (entry, icon) if p.exists()]
        for p in removed:
            p.unlink()
        _refresh_menu(entry.parent)
        print("removed " + ", ".join(map(str, removed)) if removed else "nothing to remove")
        return 0
    from spectrogui.commands.launcher import launcher_command
    from spectrogui.resources import resource_path

    command = launcher_command() + _rig_argument(args.rig)
    try:
        entry.parent.mkdir(parents=True, exist_ok=True)
        icon.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(resource_path("spectrogui.svg"), icon)
        tmp = entry.with_suffix(".tmp")
        tmp.write_text(desktop_entry(command), encoding="utf-8")
        os.replace(tmp, entry)
    except OSError as err:
        print(
            f"spectrogui install-desktop: cannot write {err.filename}: {err.strerror}",
            file=sys.stderr,
        )
        return 1
    _refresh_menu(entry.parent)
    print(f"menu entry {entry}\n  runs {' '.join(command)}\nicon {icon}")
    return 0
