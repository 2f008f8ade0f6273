"""``spectrogui calibrate-gripper --rig rig.toml``: measure the Robotiq 2F-85's stroke.

A 2F-85's position counts run from about 3 (open, 85 mm) to about 230 (closed), and each
unit's ends differ a little, so the openings the app reads are only right once this unit's
ends are known. The command opens the gripper's connection from the rig file, activates it
if needed, opens fully, closes fully with nothing between the fingers (at the minimum force),
opens again, and writes the two counts into the rig file's ``[gripper]`` section as
``open_count`` / ``closed_count``. Exit 0 on success, 1 with a one-line reason otherwise.
"""

from __future__ import annotations

import argparse
import sys

NAME = "calibrate-gripper"
HELP = "measure the gripper's open and closed position counts and store them in the rig file"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``spectrogui calibrate-gripper``."""
    parser.add_argument("--rig", required=True, help="rig file (TOML) with the [gripper] section")
    parser.add_argument(
        "--dry-run", action="store_true", help="measure and print, do not write the rig file"
    )


def run(args) -> int:
    """Measure, print ``open_count=.. closed_count=..``, and save them (unless --dry-run)."""
    from spectrogui.devices.base import DeviceError
    from spectrogui.devices.config import RigConfigError, load_rig_config
    from spectrogui.devices.factory import build_device

    try:
        config = load_rig_config(args.rig)
        if config.gripper.is_sim:
            raise RigConfigError(f"{args.rig}: [gripper] is simulated: nothing to calibrate.")
        gripper = build_device(config, "gripper")
    except (RigConfigError, DeviceError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    calibrate = getattr(gripper, "calibrate", None)
    if calibrate is None:
        print(f"error: the {config.gripper.backend} gripper cannot be calibrated.", file=sys.stderr)
        return 1
    try:
        gripper.open()
        try:
            scale = calibrate()
        finally:
            gripper.close()
    except DeviceError as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    print(f"open_count={scale.open_count} closed_count={scale.closed_count}")
    if not args.dry_run:
        try:
            path = config.with_gripper_scale(scale.open_count, scale.closed_count).save()
        except (RigConfigError, OSError) as err:
            print(f"error: cannot write the rig file: {err}", file=sys.stderr)
            return 1
        print(f"written to {path}")
    return 0
