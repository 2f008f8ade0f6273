"""Command line: ``spectrogui`` opens the app; ``spectrogui COMMAND`` runs a headless command."""

from __future__ import annotations

import argparse
import logging
import sys

from spectrogui import __version__
from spectrogui.commands import COMMANDS, load

__all__ = ["build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``spectrogui`` command."""
    p = argparse.ArgumentParser(
        prog="spectrogui",
        description="Record, calibrate and classify pre-grasp spectra from a robot gripper. "
        "Without arguments the app opens on the simulated rig.",
    )
    p.add_argument("--version", action="version", version=f"spectrogui {__version__}")
    p.add_argument(
        "--rig",
        default="sim",
        metavar="sim|emulated|FILE",
        help="rig to drive: 'sim' (default) is simulated, 'emulated' runs the real "
        "gripper and arm drivers against protocol emulators, FILE is a rig "
        "file (see `spectrogui examples`)",
    )
    p.add_argument(
        "--home",
        metavar="DIR",
        help="folder for settings, layout and calibration "
        "(default $SPECTROGUI_HOME or ~/.local/share/spectrogui)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the simulated rig (default 0)")
    p.add_argument(
        "--rate",
        type=float,
        default=100.0,
        metavar="HZ",
        help="simulated spectrometer rate in spectra/s (default 100)",
    )
    p.add_argument("-v", "--verbose", action="store_true", help="log debug messages")
    if COMMANDS:
        sub = p.add_subparsers(
            dest="command", metavar="COMMAND", title="headless commands (no display needed)"
        )
        for name in COMMANDS:
            mod = load(name)
            cmd = sub.add_parser(mod.NAME, help=mod.HELP, description=mod.HELP)
            mod.add_arguments(cmd)
            cmd.set_defaults(run=mod.run)
    return p


def main(argv: list[str]) -> int:
    """Run the command line; returns the process exit code."""
    args = build_parser().parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
    )
    if getattr(args, "run", None) is not None:
        from spectrogui.core.session import SessionError

        try:
            return args.run(args)
        except SessionError as err:
            print(f"spectrogui {args.command}: {err}", file=sys.stderr)
            return 1
        except KeyboardInterrupt:
            print(f"spectrogui {args.command}: interrupted", file=sys.stderr)
            return 130
    from spectrogui.app import app_home, build_context
    from spectrogui.devices.base import DeviceError
    from spectrogui.log_file import install_log_file

    # Started from the desktop menu there is no terminal: the log file keeps what happened.
    install_log_file(app_home(args.home), level=logging.DEBUG if args.verbose else logging.INFO)

    try:
        ctx = build_context(
            rig=args.rig, home=args.home, seed=args.seed, spectrometer_rate_hz=args.rate
        )
    except (ValueError, DeviceError) as err:
        print(f"spectrogui: {err}", file=sys.stderr)
        return 2
    from spectrogui.ui.qt_app import run_gui

    return run_gui(ctx)
