"""Spectra: validation, smoothing, dark/white calibration, its procedure, and what the plot shows."""
