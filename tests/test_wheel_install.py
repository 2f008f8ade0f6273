"""The sdist and wheel install into a fresh venv and run there with no checkout around them.

``python -m build`` makes the sdist and, from it, the wheel (offline: no build isolation,
this venv's setuptools). The fresh venv gets the wheel with ``--no-deps``; the libraries it
needs come from this venv through a ``.pth`` line (a plain path: this venv's editable
install of the checkout is not activated there), so nothing is downloaded. Every command
runs from an empty folder, and spectrogui must be imported from the fresh venv.

Marked ``bundle`` (building the sdist and wheel takes a minute of CPU): ``make bundle-test``
runs it beside the bundle's tests, and CI (``.ci/run``) runs that after ``make test``.
"""

from __future__ import annotations

import os
import shlex
import subprocess
import sys
import sysconfig
import tarfile
import venv
import zipfile
from pathlib import Path

import pytest

from spectrogui import __version__

ROOT = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.bundle

SHIPPED = [
    "spectrogui/resources/taxonomy.toml",
    "spectrogui/resources/example_plan.toml",
    "spectrogui/resources/rig_example.toml",
    "spectrogui/resources/spectrogui.svg",
    "spectrogui/udev/99-spectrogui.rules",
    "spectrogui/devices/ur/rtde_worker.py",
]


class Installed:
    """A fresh venv with the built wheel installed; :meth:`run` runs its commands."""

    def __init__(self, root: Path, dist: Path) -> None:
        self.root, self.dist = root, dist
        self.bin = root / "venv" / "bin"
        self.cwd = root / "elsewhere"
        self.cwd.mkdir()
        self.home = root / "app-home"
        self.env = {
            k: v
            for k, v in os.environ.items()
            if k not in ("PYTHONPATH", "VIRTUAL_ENV", "PYTHONHOME", "PYTHONSTARTUP")
        }
        self.env.update(
            SPECTROGUI_HOME=str(self.home),
            XDG_DATA_HOME=str(root / "xdg-data"),
            QT_QPA_PLATFORM="offscreen",
            PATH=f"{self.bin}{os.pathsep}{os.environ.get('PATH', '')}",
        )

    def run(self, *args: str, timeout: float = 120) -> subprocess.CompletedProcess:
        res = subprocess.run(
            args, cwd=self.cwd, env=self.env, capture_output=True, text=True, timeout=timeout
        )
        assert res.returncode == 0, f"{shlex.join(args)}:\n{res.stdout}\n{res.stderr}"
        return res


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Installed:
    root = tmp_path_factory.mktemp("wheel")
    dist = root / "dist"
    build = subprocess.run(
        [sys.executable, "-m", "build", "--no-isolation", "--outdir", str(dist), str(ROOT)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert build.returncode == 0, build.stdout[-3000:] + build.stderr[-3000:]
    inst = Installed(root, dist)
    venv.EnvBuilder(with_pip=False).create(root / "venv")
    (wheel,) = dist.glob("spectrogui-*.whl")
    subprocess.run(
        [sys.executable, "-m", "pip", "--python", str(inst.bin / "python"), "install"]
        + ["--quiet", "--no-deps", "--no-index", str(wheel)],
        check=True,
        capture_output=True,
        timeout=300,
    )
    site = Path(
        subprocess.run(
            [
                str(inst.bin / "python"),
                "-c",
                "import sysconfig; print(sysconfig.get_path('purelib'))",
            ],
            check=True,
            capture_output=True,
            text=True,
        ).stdout.strip()
    )
    (site / "_spectrogui_test_deps.pth").write_text(sysconfig.get_path("purelib") + "\n")
    inst.site = site
    return inst


def test_wheel_and_sdist_ship_the_resources_the_udev_rules_and_the_worker(installed):
    (wheel,) = installed.dist.glob("spectrogui-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    assert set(SHIPPED) <= names, sorted(set(SHIPPED) - names)
    (sdist,) = installed.dist.glob("spectrogui-*.tar.gz")
    with tarfile.open(sdist) as tar:
        members = {m.split("/", 1)[1] for m in tar.getnames() if "/" in m}
    assert {
        "pyproject.toml",
        "README.md",
        "CHANGELOG.md",
        "packaging/udev/99-spectrogui.rules",
    } <= members
    assert f"spectrogui-{__version__}" in wheel.name  # the version from spectrogui/__init__.py


def test_installed_command_prints_its_version_and_imports_from_the_venv(installed):
    out = installed.run(str(installed.bin / "spectrogui"), "--version").stdout
    assert out.strip() == f"spectrogui {__version__}"
    where = installed.run(
        str(installed.bin / "python"),
        "-c",
        "import sys, spectrogui, spectrogui.resources as r, importlib.metadata as m; "
        "from spectrogui.commands.install_udev import rules_text; "
        "from spectrogui.core.taxonomy.classes import default_taxonomy; "
        "print(spectrogui.__file__); print(m.version('spectrogui')); "
        "print(len(default_taxonomy().classes)); print(rules_text() == open(sys.argv[1]).read()); "
        "[print(r.resource_path(n)) for n in ('example_plan.toml', 'rig_example.toml')]",
        str(ROOT / "packaging" / "udev" / "99-spectrogui.rules"),
    ).stdout.split("\n")
    assert Path(where[0]).is_relative_to(installed.site), where[0]
    assert not Path(where[0]).is_relative_to(ROOT)
    assert where[1] == __version__
    assert where[2] == "32"  # the taxonomy shipped in the wheel
    assert where[3] == "True"  # install-udev finds the rules in the package
    for shipped in where[4:6]:
        assert Path(shipped).is_relative_to(installed.site) and Path(shipped).is_file()


def test_installed_app_records_a_simulated_session_from_an_empty_folder(installed):
    out = installed.cwd / "two-seconds.sgsession"
    bin_ = str(installed.bin / "spectrogui")
    installed.run(bin_, "record", "--sim", "--seconds", "2", "--out", str(out))
    info = installed.run(bin_, "info", str(out)).stdout
    assert f"SpectroGUI {__version__}" in info
    assert "spectrometer" in info


def test_installed_app_installs_a_menu_entry_that_runs_the_venv_command(installed):
    bin_ = str(installed.bin / "spectrogui")
    installed.run(bin_, "install-desktop")
    entry = (installed.root / "xdg-data" / "applications" / "spectrogui.desktop").read_text()
    assert f"\nExec={bin_}\n" in entry  # the venv's command, not the checkout's
