"""``spectrogui install-udev [--print] [--rules-dir DIR]``: USB access for a normal user.

As root: writes ``99-spectrogui.rules`` (shipped in ``spectrogui.udev``, in the repository
``packaging/udev/``) to ``/etc/udev/rules.d``, reloads udev and says which groups the user
must join. Otherwise (or with ``--print``): prints the rules on stdout, so
``spectrogui install-udev | sudo tee /etc/udev/rules.d/99-spectrogui.rules`` works, and how to
install them on stderr.
"""

from __future__ import annotations

import argparse
import grp
import os
import pwd
import shutil
import subprocess
import sys
from importlib.resources import files
from pathlib import Path

NAME = "install-udev"
HELP = "install (as root) or print the udev rules that let a normal user open the rig's USB devices"

RULES_FILE = "99-spectrogui.rules"
SYSTEM_RULES_DIR = Path("/etc/udev/rules.d")
#: plugdev opens the spectrometers and adapters (our rules), dialout any serial port.
GROUPS = ("plugdev", "dialout")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments: ``--print`` and ``--rules-dir DIR``."""
    parser.add_argument(
        "--print", action="store_true", help="print the rules instead of installing them"
    )
    parser.add_argument(
        "--rules-dir",
        type=Path,
        default=SYSTEM_RULES_DIR,
        metavar="DIR",
        help=f"where to install them (default {SYSTEM_RULES_DIR}; udev is reloaded only there)",
    )


def rules_text() -> str:
    """The shipped udev rules."""
    return files("spectrogui.udev").joinpath(RULES_FILE).read_text(encoding="utf-8")


def _user() -> str:
    """The person to add to the groups: the one behind sudo, else the current user."""
    name = os.environ.get("SUDO_USER")
    if name:
        return name
    try:
        return pwd.getpwuid(os.getuid()).pw_name
    except KeyError:
        return os.environ.get("USER", "$USER")


def group_advice(user: str) -> str:
    """Which of :data:`GROUPS` ``user`` still has to join, and the command to do it."""
    missing, absent = [], []
    for group in GROUPS:
        try:
            members = grp.getgrnam(group)
        except KeyError:
            absent.append(group)
            continue
        try:
            primary = pwd.getpwnam(user).pw_gid == members.gr_gid
        except KeyError:
            primary = False
        if user not in members.gr_mem and not primary:
            missing.append(group)
    lines = []
    if missing:
        lines.append(
            f"Join the groups {', '.join(missing)}: sudo usermod -aG {','.join(missing)} {user}"
            " (then log out and in again)."
        )
    else:
        lines.append(f"{user} is already in {', '.join(g for g in GROUPS if g not in absent)}.")
    if absent:
        lines.append(
            f"This system has no group {', '.join(absent)}: sudo groupadd {absent[0]} first, "
            "or rely on uaccess (the logged-in desktop user gets access anyway)."
        )
    lines.append("Replug the devices, then check with: spectrogui probe")
    return "\n".join(lines)


def _reload_udev() -> str | None:
    """Reload the rules and re-trigger devices; a warning when that is not possible."""
    udevadm = shutil.which("udevadm")
    if udevadm is None:
        return "udevadm not found: reboot or restart udev to apply the rules."
    for cmd in ([udevadm, "control", "--reload-rules"], [udevadm, "trigger"]):
        res = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if res.returncode != 0:
            why = (res.stderr or res.stdout).strip().splitlines()
            return f"{' '.join(cmd[1:])} failed ({why[-1] if why else res.returncode}): replug or reboot."
    return None


def run(args) -> int:
    """Install or print the rules; returns the exit code."""
    text = rules_text()
    if args.print or os.geteuid() != 0:
        sys.stdout.write(text)
        from spectrogui.commands.launcher import launcher_command

        me = " ".join(launcher_command())
        print(
            f"\nTo install these rules run as root:  sudo {me} install-udev\n"
            f"(or: {me} install-udev --print | sudo tee {SYSTEM_RULES_DIR / RULES_FILE})\n"
            + group_advice(_user()),
            file=sys.stderr,
        )
        return 0
    target = args.rules_dir / RULES_FILE
    try:
        args.rules_dir.mkdir(parents=True, exist_ok=True)
        target.write_text(text, encoding="utf-8")
        target.chmod(0o644)
    except OSError as err:
        print(f"spectrogui install-udev: cannot write {target}: {err.strerror}", file=sys.stderr)
        return 1
    print(f"installed {target}")
    if args.rules_dir == SYSTEM_RULES_DIR:
        warning = _reload_udev()
        print(warning or "udev rules reloaded")
    print(group_advice(_user()))
    return 0
