"""argparse ``type=`` checks shared by the commands: a bad value is argparse's one-line
usage error (exit 2), never a traceback further on.

:func:`add_sim_rig_arguments` gives ``record``, ``collect`` and ``calibrate`` the same
``--seed``, ``--rate`` and ``--time-scale`` with the same checks, so a value one command
refuses is refused by all three with the same words.
"""

from __future__ import annotations

import argparse
import math

__all__ = [
    "MAX_SIM_RATE_HZ",
    "MAX_TIME_SCALE",
    "add_sim_rig_arguments",
    "non_negative_int",
    "positive_rate",
    "sim_rate",
    "sim_rig_values",
    "time_scale",
    "time_scale_problem",
]

#: Fastest rate the simulated spectrometer reaches as the commands configure it: its
#: shortest integration is 0.1 ms and ``record.integration_for`` leaves a fifth of the
#: period free (spectra/s).
MAX_SIM_RATE_HZ = 8000.0

#: Largest ``--time-scale``: beyond it a simulated grasp is over before the spectrometer
#: sees it, and a replay skips most of its spectra.
MAX_TIME_SCALE = 100.0


def non_negative_int(text: str) -> int:
    """An integer >= 0 (seeds)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number, not {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be 0 or more, not {value}")
    if value >= 2**63:
        raise argparse.ArgumentTypeError(f"must be below 2**63, not {value}")
    return value


def positive_rate(text: str) -> float:
    """A finite rate > 0 (spectra or frames per second)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, not {text!r}") from None
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"must be a positive number, not {text}")
    return value


def sim_rate(text: str) -> float:
    """A simulated spectrometer rate: above 0 and at most :data:`MAX_SIM_RATE_HZ` spectra/s."""
    value = positive_rate(text)
    if value > MAX_SIM_RATE_HZ:
        raise argparse.ArgumentTypeError(
            f"must be at most {MAX_SIM_RATE_HZ:g} spectra/s (the simulated spectrometer's "
            f"shortest integration is 0.1 ms), not {value:g}"
        )
    return value


def time_scale(text: str) -> float:
    """A time scale: above 0 and at most :data:`MAX_TIME_SCALE` times real time."""
    value = positive_rate(text)
    if value > MAX_TIME_SCALE:
        raise argparse.ArgumentTypeError(f"must be at most {MAX_TIME_SCALE:g}, not {value:g}")
    return value


def add_sim_rig_arguments(parser: argparse.ArgumentParser) -> None:
    """``--seed N``, ``--rate HZ`` and ``--time-scale X`` of a command that drives a rig.

    Defaults are ``argparse.SUPPRESS``: without the option the top-level ``--seed`` and
    ``--rate`` (or their defaults) apply; read them with ``getattr(args, "seed", 0)``,
    ``getattr(args, "rate", 100.0)``, ``getattr(args, "time_scale", 1.0)``.
    """
    parser.add_argument(
        "--seed",
        type=non_negative_int,
        metavar="N",
        default=argparse.SUPPRESS,
        help="seed of the simulated rig (default 0)",
    )
    parser.add_argument(
        "--rate",
        type=sim_rate,
        metavar="HZ",
        default=argparse.SUPPRESS,
        help=f"simulated spectrometer rate in spectra/s (default 100, at most {MAX_SIM_RATE_HZ:g})",
    )
    parser.add_argument(
        "--time-scale",
        type=time_scale,
        metavar="X",
        default=argparse.SUPPRESS,
        help="the rig's clock, times real time (default 1): the simulated arm and fingers "
        "move X times faster; a replay plays X times faster",
    )


def sim_rig_values(args: argparse.Namespace) -> tuple[int, float, float | None]:
    """``(seed, rate_hz, time_scale)`` of parsed ``args``, checked as
    :func:`add_sim_rig_arguments` checks them (a value may come from the top-level
    ``--seed``/``--rate``, parsed with laxer types). ValueError: one line naming the option.
    ``time_scale`` is None without ``--time-scale``: the simulated rig's own default (1,
    or ``$SPECTROGUI_SIM_TIME_SCALE``, which the test suite sets)."""
    out = []
    for option, attr, default, check in (
        ("--seed", "seed", 0, non_negative_int),
        ("--rate", "rate", 100.0, sim_rate),
        ("--time-scale", "time_scale", None, time_scale),
    ):
        value = getattr(args, attr, default)
        if value is None:
            out.append(None)
            continue
        try:
            out.append(check(str(value)))
        except argparse.ArgumentTypeError as err:
            raise ValueError(f"{option} {err}.") from None
    scale = None if out[2] is None else float(out[2])
    return int(out[0]), float(out[1]), scale


def time_scale_problem(rig: object, scale: float | None) -> str | None:
    """Why ``--time-scale`` ``scale`` cannot apply to ``--rig`` ``rig``, or None: only the
    simulated rig and replays run on a clock of their own."""
    name = str(rig)
    if scale is None or scale == 1.0 or name == "sim" or name.startswith("replay:"):
        return None
    return (
        f"--time-scale applies to the simulated rig and to replays, not to --rig {name} "
        "(real and emulated devices keep real time)."
    )
