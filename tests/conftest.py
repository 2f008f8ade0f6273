"""Shared fixtures: offscreen Qt, an isolated app home, and leak checks (napari-style)."""

from __future__ import annotations

import gc
import logging
import os
import subprocess
import threading
import time
from pathlib import Path

import pytest
from hypothesis import settings as hypothesis_settings

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
# These machines stall for 100 ms at times: no hypothesis example may fail on its duration.
hypothesis_settings.register_profile("spectrogui", deadline=None)
hypothesis_settings.load_profile("spectrogui")

#: ../shared/data beside the repository (present on developer machines and in CI).
SHARED_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


def shared_data(*parts: str) -> Path:
    """Path into ../shared/data; skips the test with a reason when it is absent."""
    path = SHARED_DATA.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"shared data not found at {path}")
    return path


#: Test modules that share a session-wide fixture: run in one process under pytest-xdist,
#: so the fixture is built once (``make test`` runs ``-n 2 --dist loadgroup``).
SHARED_FIXTURE_GROUPS = {
    "test_live_classification.py": "live_model",
    "test_belief_chart.py": "live_model",
    "test_model_file.py": "four_estimators",
    "test_evaluate_command.py": "four_estimators",
}


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    """Under pytest-xdist, keep each module's tests in one process (its module fixtures are
    built once) and modules sharing a session fixture together (:data:`SHARED_FIXTURE_GROUPS`)."""
    if not config.pluginmanager.hasplugin("xdist"):
        return
    for item in items:
        if item.get_closest_marker("xdist_group") is None:
            name = item.path.name
            item.add_marker(
                pytest.mark.xdist_group(SHARED_FIXTURE_GROUPS.get(name, str(item.path)))
            )


@pytest.fixture(autouse=True)
def no_leaked_threads():
    """Fail a test that leaves a non-daemon thread running (every thread needs an owner)."""
    before = set(threading.enumerate())
    yield
    deadline = time.monotonic() + 2.0
    while True:
        leaked = [
            t for t in threading.enumerate() if t not in before and t.is_alive() and not t.daemon
        ]
        if not leaked or time.monotonic() > deadline:
            break
        time.sleep(0.02)
    assert not leaked, f"threads left running: {[t.name for t in leaked]}"


@pytest.fixture(autouse=True)
def no_leaked_widgets(request):
    """Fail a GUI test that leaves top-level widgets alive after it closed its windows."""
    try:
        from PySide6 import QtCore, QtWidgets
    except ImportError:  # pragma: no cover
        yield
        return
    app = QtWidgets.QApplication.instance()
    before = {id(w) for w in app.topLevelWidgets()} if app else set()
    yield
    app = QtWidgets.QApplication.instance()
    if app is None or "qtbot" not in request.fixturenames:
        return
    for _ in range(3):
        app.sendPostedEvents(None, QtCore.QEvent.Type.DeferredDelete)
        app.processEvents()
        gc.collect()
    leaked = [
        w
        for w in app.topLevelWidgets()
        if id(w) not in before and w.isVisible() and not isinstance(w, (QtWidgets.QMenu,))
    ]
    assert not leaked, f"widgets left open: {[type(w).__name__ for w in leaked]}"


@pytest.fixture
def run_cli(capsys, caplog):
    """``run_cli(*args)``: ``spectrogui ARGS`` in this process, as a CompletedProcess.

    Its stderr also holds every log record of level INFO or above, as a process's would
    (``spectrogui`` logs INFO and up to stderr); an exception escaping ``main`` fails the test.
    """
    from spectrogui import cli

    def run(*args) -> subprocess.CompletedProcess:
        argv = [str(a) for a in args]
        capsys.readouterr()
        caplog.clear()
        with caplog.at_level(logging.INFO):
            try:
                code = cli.main(argv)
            except SystemExit as exit_:  # argparse's usage errors
                code = exit_.code
        out, err = capsys.readouterr()
        logged = "".join(f"{r.levelname} {r.name}: {r.getMessage()}\n" for r in caplog.records)
        return subprocess.CompletedProcess(["spectrogui", *argv], code, out, err + logged)

    return run


@pytest.fixture
def app_home(tmp_path, monkeypatch) -> Path:
    """An empty settings folder for the app, used instead of the user's."""
    home = tmp_path / "home"
    home.mkdir()
    monkeypatch.setenv("SPECTROGUI_HOME", str(home))
    return home


# -- trained models, one per test session (training takes seconds; tests only read them) ----

#: Visually similar pairs (real vs fake twin) and two other fruits: the live-grasp classes.
LIVE_CLASSES = (
    "green apple/real",
    "green apple/fake",
    "banana/real",
    "banana/fake",
    "kiwi/real",
    "lemon/fake",
)
#: Two fruits and their fakes at 150 pixels, 420-1000 nm: the command-line data sets
#: (tests/test_train_command.py writes CSV files of the same kind).
CLI_CLASSES = ("kiwi/real", "kiwi/fake", "banana/real", "banana/fake")
CLI_WAVELENGTHS = (420.0, 1000.0, 150)


@pytest.fixture(scope="session")
def live_model():
    """A small real model of :data:`LIVE_CLASSES`: logistic regression on NMF features of
    simulated grasps (TrainedModel; test accuracy > 0.9). Shared: do not modify it."""
    from spectrogui.core.model.synthetic import make_sim_dataset
    from spectrogui.core.model.training import TrainingConfig, train

    data = make_sim_dataset(960, classes=list(LIVE_CLASSES), trials_per_class=4, seed=3)
    result = train(
        data,
        TrainingConfig(models=("logistic",), components=(6, 8), folds=3, split="trial", seed=0),
    )
    assert result.best.test_accuracy > 0.9, result.format_table()
    return result.model


@pytest.fixture(scope="session")
def four_estimators():
    """``(dataset, TrainingResult)``: all four estimators (one grid point each, 4 NMF components)
    trained on 480 simulated spectra of :data:`CLI_CLASSES` at :data:`CLI_WAVELENGTHS`.
    Shared: do not modify it."""
    import numpy as np

    from spectrogui.core.model.synthetic import make_sim_dataset
    from spectrogui.core.model.training import TrainingConfig, train

    ds = make_sim_dataset(
        480,
        classes=list(CLI_CLASSES),
        trials_per_class=4,
        seed=1,
        wavelengths=np.linspace(*CLI_WAVELENGTHS),
        integration_time_ms=0.3,
    )
    cfg = TrainingConfig(
        components=(4,),
        folds=2,
        grids={
            "logistic": {"C": [1.0]},
            "linear_svm": {"C": [1.0]},
            "rbf_svm": {"C": [10.0], "gamma": [0.1]},
            "mlp": {"hidden_layer_sizes": [[16]]},
        },
    )
    return ds, train(ds, cfg)
