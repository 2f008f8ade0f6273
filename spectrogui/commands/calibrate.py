"""``spectrogui calibrate``: take dark and white references on the rig, headless.

``spectrogui calibrate --rig sim|emulated|FILE [--out SESSION | --home] [--integration-time
MS] [--scans-to-average N] [--prompt-calibration] [--rate HZ] [--seed N]`` runs the GUI's
calibration steps (:mod:`spectrogui.commands.calibration_steps`): on a rig with a simulated
table the probe cap and the white tile are placed for you; on a real rig the terminal asks
"Cover the probe with its cap, then press Enter" and "Hold the white tile against the probe,
then press Enter". A saturated white reference, or one with too little signal, is refused
with the GUI's message and asked for again.

The references go into SESSION (``--out``: stored as the GUI stores them; a later ``collect``
or ``record`` into it reuses them while they are valid) or become the app's stored calibration
(``--home``, the default: what the GUI loads at start and ``--calibration home`` reuses).
Exit codes: 0 stored, 1 refused / device or file error / no answer, 2 bad arguments.
"""

from __future__ import annotations

import argparse
import sys

NAME = "calibrate"
HELP = "take dark and white references on the rig (into a session or the app's calibration)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``spectrogui calibrate``."""
    from spectrogui.commands import calibration_steps
    from spectrogui.commands.arg_types import add_sim_rig_arguments

    parser.add_argument(
        "--rig",
        metavar="sim|emulated|FILE",
        default=argparse.SUPPRESS,
        help="rig to calibrate: 'sim' (default), 'emulated' or a rig file",
    )
    where = parser.add_mutually_exclusive_group()
    where.add_argument(
        "--out",
        metavar="SESSION",
        help="store the references in this session file (.sgsession; created if missing)",
    )
    where.add_argument(
        "--home",
        dest="to_home",
        action="store_true",
        help="store them as the app's calibration (the default), in the app's home folder",
    )
    calibration_steps.add_spectrometer_arguments(parser)
    add_sim_rig_arguments(parser)


def _fail(message: str, code: int = 2) -> int:
    print(f"spectrogui {NAME}: {message}", file=sys.stderr, flush=True)
    return code


def run(args) -> int:
    """Take the references and store them; see the module docstring for the exit codes."""
    from spectrogui.commands import calibration_steps as steps
    from spectrogui.commands.arg_types import sim_rig_values, time_scale_problem

    try:
        seed, rate, scale = sim_rig_values(args)
    except ValueError as err:
        return _fail(str(err))
    problem = time_scale_problem(getattr(args, "rig", "sim"), scale)
    if problem:
        return _fail(problem)
    problem = steps.check_arguments(args)
    if problem:
        return _fail(problem)
    home = getattr(args, "home", None)
    from spectrogui.composition import app_home, build_station
    from spectrogui.devices.base import DeviceError

    try:
        station = build_station(
            getattr(args, "rig", "sim"),
            seed=seed,
            spectrometer_rate_hz=rate,
            n_scans=steps.n_scans(home),
            time_scale=scale,
        )
    except ValueError as err:  # RigConfigError: one line naming the file and key
        return _fail(str(err))
    except DeviceError as err:
        return _fail(str(err), 1)
    try:
        steps.configure(station.hub, steps.spectrometer_settings(args, rate))
        station.hub.start()
        try:
            cal = steps.take_references(
                station.calibration,
                ask=steps.asker(station, args),
                say=lambda line: print(line, flush=True),
            )
        except steps.CalibrationFailed as err:
            return _fail(str(err), 1)
        finally:
            station.hub.stop()
        return _store(cal, args.out, app_home(home), station.rig.name)
    finally:
        station.close()


def _store(cal, out: str | None, home, rig_name: str) -> int:
    import time
    from pathlib import Path

    from spectrogui.commands.calibration_steps import META_CALIBRATION
    from spectrogui.core.session import Session

    if out is None:
        path = Path(home) / "calibration.json"
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            cal.save(path)
        except OSError as err:
            return _fail(f"{path}: cannot be written ({err.strerror or err}).", 1)
        print(f"references saved as the app's calibration: {path}", flush=True)
        return 0
    with Session.open_or_create(
        Path(out), metadata={"rig": rig_name, "created_by": "spectrogui calibrate"}
    ) as session:
        cid = session.add_calibration(cal.to_dict(), time.monotonic_ns())
        session.set_meta(META_CALIBRATION, "references")
        session.commit()
    print(f"references stored in {out} (calibration {cid})", flush=True)
    return 0
