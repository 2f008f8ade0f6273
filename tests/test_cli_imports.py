"""A ``spectrogui`` command loads only what it runs: no ML stack or Qt to parse arguments.

Checked in a fresh interpreter (``sys.modules`` of this one already holds everything).
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

from spectrogui.commands import COMMANDS

ROOT = Path(__file__).resolve().parents[1]
#: Packages (and scipy's big subpackages) a command must not load unless it runs them.
#: scipy.sparse's kernels are allowed: reading a model file evaluates a sparse SVM with them.
HEAVY = (
    "sklearn",
    "scipy.signal",
    "scipy.stats",
    "scipy.optimize",
    "PySide6",
    "pyqtgraph",
    "cv2",
    "h5py",
)


def heavy_modules_after(code: str) -> list[str]:
    """The modules of :data:`HEAVY` that ``code`` leaves in ``sys.modules``."""
    script = textwrap.dedent(code) + textwrap.dedent(
        f"""
        import json, sys
        print(json.dumps(sorted(h for h in {HEAVY!r} if h in sys.modules)))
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
