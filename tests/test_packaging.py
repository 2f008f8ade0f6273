"""The project installs what it ships: packages, resources, entry points, the two commands."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]


def test_every_subpackage_is_listed_in_pyproject():
    listed = set(
        tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"]
    )
    found = {
        ".".join(p.parent.relative_to(ROOT).parts)
        for p in (ROOT / "spectrogui").rglob("__init__.py")
    }
    missing = found - listed
    assert not missing, f"add these to [tool.setuptools] packages: {sorted(missing)}"


def test_core_and_devices_do_not_import_qt():
    for layer in ("core", "devices"):
        for path in (ROOT / "spectrogui" / layer).rglob("*.py"):
            text = path.read_text()
            for qt in ("PySide6", "pyqtgraph", "shiboken6"):
                assert f"import {qt}" not in text and f"from {qt}" not in text, (
                    f"{path.relative_to(ROOT)} imports {qt}: core/ and devices/ stay Qt-free"
                )


def test_core_imports_without_qt_loaded():
    code = (
        "import sys, spectrogui.core.acquisition.hub, spectrogui.core.spectra.spectrum, "
        "spectrogui.core.spectra.calibration_procedure, spectrogui.devices.sim, spectrogui.app; "
        "assert 'PySide6' not in sys.modules, 'Qt was imported'"
    )
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)


def test_command_line_help_and_version():
    out = subprocess.run(
        [sys.executable, "-m", "spectrogui", "--help"], check=True, capture_output=True, text=True
    ).stdout
    assert "simulated rig" in out
    out = subprocess.run(
        [sys.executable, "-m", "spectrogui", "--version"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    assert out.startswith("spectrogui ")


def test_unknown_rig_is_a_clear_message_not_a_traceback(tmp_path):
    res = subprocess.run(
        [sys.executable, "-m", "spectrogui", "--rig", "nonsense", "--home", str(tmp_path)],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 2
    assert "unknown rig 'nonsense'" in res.stderr
    assert "Traceback" not in res.stderr


def test_readme_first_screen_names_the_two_commands():
    first_screen = "\n".join((ROOT / "README.md").read_text().splitlines()[:25])
    assert "make run" in first_screen and "make test" in first_screen
    assert "docs/screenshot.png" in first_screen
    ci = (ROOT / ".ci" / "run").read_text()
    assert "make test" in ci
