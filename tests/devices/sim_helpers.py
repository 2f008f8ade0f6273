"""Helpers shared by the simulated-rig tests: reading averages and calibrated spectra."""

from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

from spectrogui.devices.sim import SimSpectrometer, SimWorld

#: ../shared/data beside the repository.
SHARED_DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"
BLUEWAVE_FILE = SHARED_DATA / "stellarnet" / "bluewave_raw_spectrum.txt"


def real_bluewave() -> np.ndarray:
    """The lab's real BLUE-Wave raw spectrum, (2048, 2) wavelength/counts; skips if absent."""
    if not BLUEWAVE_FILE.exists():
        pytest.skip(
            f"real BLUE-Wave spectrum not found at {BLUEWAVE_FILE} "
            "(the shared data folder sits beside the repository)"
        )
    return np.loadtxt(BLUEWAVE_FILE)


@contextmanager
def opened(device):
    """Open ``device`` for the block, close it afterwards."""
    device.open()
    try:
        yield device
    finally:
        device.close()


def mean_counts(spec: SimSpectrometer, n: int) -> np.ndarray:
    """Mean of the next ``n`` readings' counts, (n_pixels,)."""
    return np.mean([spec.read_spectrum(2.0).counts for _ in range(n)], axis=0)


def readings(spec: SimSpectrometer, n: int) -> np.ndarray:
    """The next ``n`` readings' counts stacked, (n, n_pixels)."""
    return np.array([spec.read_spectrum(2.0).counts for _ in range(n)])


def grasp(world: SimWorld, target_id: str) -> None:
    """Put ``target_id`` on the table with the arm at GRASP and the fingers touching it."""
    world.place(target_id)
    world.tcp_pose = world.GRASP
    world.finger_opening_mm = world.target_object.width_mm


def calibrated(
    spec: SimSpectrometer, world: SimWorld, target_ids: list[str], n: int = 6
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Calibrate like the technician does and measure each target at grasp distance.

    Returns (mask of usable pixels, {target id: reflectance (S - D) / (W - D)}).
    """
    world.place("dark_cap")
    dark = mean_counts(spec, n)
    world.place("white_tile")
    white = mean_counts(spec, n)
    usable = (white - dark) > 500.0
    out = {}
    for tid in target_ids:
        grasp(world, tid)
        sample = mean_counts(spec, n)
        r = np.zeros_like(sample)
        r[usable] = (sample - dark)[usable] / (white - dark)[usable]
        out[tid] = r
    return usable, out


def band(wavelengths: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Boolean mask of ``lo <= wavelength <= hi`` (nm)."""
    return (wavelengths >= lo) & (wavelengths <= hi)
