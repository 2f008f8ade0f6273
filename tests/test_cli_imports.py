"""A ``spectrogui`` command loads only what it runs: no ML stack or Qt to parse arguments.

Checked in a fresh interpreter (``sys.modules`` of this one already holds everything).
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from spectrogui.commands import COMMANDS

ROOT = Path(__file__).resolve().parents[1]
HEAVY = ("sklearn", "scipy", "PySide6", "pyqtgraph", "cv2", "h5py")


def heavy_modules_after(code: str) -> list[str]:
    """Top-level packages of :data:`HEAVY` that ``code`` leaves in ``sys.modules``."""
    script = textwrap.dedent(code) + textwrap.dedent(
        f"""
        import json, sys
        print(json.dumps(sorted({{m.split(".")[0] for m in sys.modules}} & set({HEAVY!r}))))
        """
    )
    res = subprocess.run(
        [sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True, timeout=60
    )
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout.strip().splitlines()[-1])


def test_the_cli_and_every_command_module_import_without_ml_or_qt():
    found = heavy_modules_after(
        f"""
        import importlib
        import spectrogui.cli
        for name in {COMMANDS!r}:
            importlib.import_module("spectrogui.commands." + name)
        spectrogui.cli.build_parser()
        """
    )
    assert found == []


@pytest.mark.xfail(
    strict=True,
    reason="since main's info.py reads model files (MODEL_SUFFIX, load_model from "
    "core.model.model_file), `spectrogui info` imports core.model and with it scipy.signal: "
    "core/model/__init__.py needs lazy imports (open)",
)
def test_info_on_a_session_runs_without_ml_or_qt(tmp_path):
    from tests.test_cli_sessions import make_session

    path = make_session(tmp_path / "s.sgsession")
    found = heavy_modules_after(
        f"""
        import contextlib, io
        from spectrogui.cli import main
        with contextlib.redirect_stdout(io.StringIO()) as out:
            assert main(["info", {str(path)!r}, "--json"]) == 0
        assert '"trials"' in out.getvalue()
        """
    )
    assert found == []


def test_the_train_commands_model_choices_are_the_estimators():
    from spectrogui.commands.train import MODEL_CHOICES, NMF_MODEL_CHOICES
    from spectrogui.core.model.estimators import MODELS, NMF_MODELS

    assert MODEL_CHOICES == MODELS and NMF_MODEL_CHOICES == NMF_MODELS
