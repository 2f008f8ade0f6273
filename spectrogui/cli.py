"""Command line: ``spectrogui`` opens the app; ``spectrogui COMMAND`` runs a headless command.

:func:`main` is the error boundary: whatever a command or the app's start raises becomes one
line on stderr naming the file and what is wrong (:mod:`spectrogui.failure_line`), exit 2 for
bad input; ``-v`` also logs the traceback. Leftover partial files of killed exports, imports
and copies are removed first (see :mod:`spectrogui.leftovers`).
"""

from __future__ import annotations

import argparse
import logging
import sys

from spectrogui import __version__
from spectrogui.commands import COMMANDS, load
from spectrogui.commands.arg_types import non_negative_int, positive_rate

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
        metavar="sim|emulated|replay:SESSION|FILE",
        help="rig to drive: 'sim' (default) is simulated, 'emulated' runs the real "
        "gripper and arm drivers against protocol emulators, 'replay:SESSION' plays a "
        "recorded session's streams as the devices, FILE is a rig "
        "file (see `spectrogui examples`)",
    )
    p.add_argument(
        "--speed",
        type=float,
        default=1.0,
        metavar="X",
        help="replay speed, times real time (default 1; --rig replay:SESSION only)",
    )
    p.add_argument(
        "--model",
        metavar="MODEL",
        help="classify live with this model file (.sgmodel) from the start",
    )
    p.add_argument(
        "--demo",
        action="store_true",
        help="demo workspace: the live belief chart and decision banner raised and large "
        "(e.g. --rig replay:SESSION --model MODEL --demo)",
    )
    p.add_argument(
        "--loop",
        action="store_true",
        help="replay the session again and again (--rig replay:SESSION only)",
    )
    p.add_argument(
        "--home",
        metavar="DIR",
        help="folder for settings, layout and calibration "
        "(default $SPECTROGUI_HOME or ~/.local/share/spectrogui)",
    )
    p.add_argument(
        "--seed", type=non_negative_int, default=0, help="seed of the simulated rig (default 0)"
    )
    p.add_argument(
        "--rate",
        type=positive_rate,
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


def _fail(prefix: str, err: BaseException, files: list[str], verbose: bool) -> int:
    from spectrogui.failure_line import describe_failure

    line, code = describe_failure(err, files)
    if verbose:
        logging.getLogger("spectrogui").exception("%s failed", prefix)
    print(f"{prefix}: {line}", file=sys.stderr)
    return code


def main(argv: list[str]) -> int:
    """Run the command line; returns the process exit code."""
    args = build_parser().parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
    )
    from spectrogui.failure_line import input_files

    files = input_files(args)
    if getattr(args, "run", None) is not None:
        prefix = f"spectrogui {args.command}"
        try:
            _report_leftovers(prefix, files + [getattr(args, "out", None) or ""])
            return args.run(args)
        except KeyboardInterrupt:
            print(f"{prefix}: interrupted", file=sys.stderr)
            return 130
        except SystemExit:
            raise
        except BaseException as err:  # the error boundary: one line, never a traceback
            return _fail(prefix, err, files, args.verbose)
    from spectrogui.app import app_home
    from spectrogui.core.session.errors import SessionError
    from spectrogui.devices.base import DeviceError
    from spectrogui.log_file import install_log_file

    # Started from the desktop menu there is no terminal: the log file keeps what happened.
    install_log_file(app_home(args.home), level=logging.DEBUG if args.verbose else logging.INFO)

    try:
        from spectrogui.app import build_context

        ctx = build_context(
            rig=args.rig,
            home=args.home,
            seed=args.seed,
            spectrometer_rate_hz=args.rate,
            replay_speed=args.speed,
            replay_loop=args.loop,
            model_path=args.model,
            demo=args.demo,
        )
    except (ValueError, DeviceError, SessionError) as err:
        print(f"spectrogui: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except Exception as err:
        return _fail(
            "spectrogui",
            err,
            [args.rig] if args.rig not in ("sim", "emulated") else [],
            args.verbose,
        )
    _report_start_problems(ctx)
    from spectrogui.ui.qt_app import run_gui

    return run_gui(ctx)


def _report_leftovers(prefix: str, paths: list[str]) -> None:
    """Remove partial files killed runs left beside the files this command uses; say so."""
    from spectrogui.leftovers import clean_leftovers

    for line in clean_leftovers(paths):
        print(f"{prefix}: {line}", file=sys.stderr)


def _report_start_problems(ctx) -> None:
    """Settings or taxonomy files that could not be read at start (set aside): one line each."""
    settings = getattr(ctx, "settings", None)
    for warning in getattr(settings, "load_warnings", []) or []:
        print(f"spectrogui: {warning}", file=sys.stderr)
    taxonomy = getattr(ctx, "taxonomy", None)
    if getattr(taxonomy, "load_error", ""):
        print(f"spectrogui: {taxonomy.load_error}", file=sys.stderr)
