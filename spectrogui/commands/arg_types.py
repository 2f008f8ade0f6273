"""argparse ``type=`` checks shared by the commands: a bad value is argparse's one-line
usage error (exit 2), never a traceback further on."""

from __future__ import annotations

import argparse
import math

__all__ = ["non_negative_int", "positive_rate"]

#: Highest simulated spectrometer rate the simulated rig delivers (spectra/s).
MAX_SIM_RATE_HZ = 2000.0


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
