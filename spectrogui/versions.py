"""Versions of SpectroGUI and the libraries it runs on, for Help > About and bug reports.

Qt-free and import-free: versions are read from installed package metadata, so listing
ur_rtde's version does not load ur_rtde (it only ever runs in its worker process) and a
headless command can call this too.
"""

from __future__ import annotations

import platform
import sys
from importlib import metadata

from spectrogui import __version__

__all__ = ["component_versions", "versions_text"]

#: (shown name, distributions to try): the first one installed gives the version.
LIBRARIES: list[tuple[str, tuple[str, ...]]] = [
    ("PySide6", ("PySide6-Essentials", "PySide6")),
    ("numpy", ("numpy",)),
    ("scipy", ("scipy",)),
    ("scikit-learn", ("scikit-learn",)),
    ("pyqtgraph", ("pyqtgraph",)),
    ("pymodbus", ("pymodbus",)),
    ("ur_rtde", ("ur_rtde", "ur-rtde")),
]


def _distribution_version(names: tuple[str, ...]) -> str | None:
    for name in names:
        try:
            return metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    return None


def component_versions(*, qt: str | None = None, rig: str | None = None) -> list[tuple[str, str]]:
    """``[(name, version)]``: SpectroGUI, Python, the libraries, then Qt and the rig if given.

    ``qt`` is the Qt runtime version (``QtCore.qVersion()``, passed in by the UI so this
    module stays Qt-free); ``rig`` describes the rig, e.g. ``"simulated rig"``. A library
    that is not installed reads ``"not installed"``.
    """
    rows = [
        ("SpectroGUI", __version__),
        (
            "Python",
            f"{platform.python_version()} ({platform.python_implementation()}"
            f"{', bundled' if getattr(sys, 'frozen', False) else ''})",
        ),
        ("OS", platform.platform()),
    ]
    if qt:
        rows.append(("Qt", qt))
    for shown, names in LIBRARIES:
        rows.append((shown, _distribution_version(names) or "not installed"))
    if rig:
        rows.append(("Rig", rig))
    return rows


def versions_text(rows: list[tuple[str, str]]) -> str:
    """``rows`` as plain text, one ``name: version`` a line (what *Copy* puts on the
    clipboard)."""
    width = max(len(name) for name, _ in rows)
    return "\n".join(f"{name + ':':<{width + 1}} {value}" for name, value in rows) + "\n"
