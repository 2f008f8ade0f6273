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
# ``make test`` runs FUZZ_EXAMPLES examples per property (fuzzers: per reader); the
# "thorough" profile (HYPOTHESIS_PROFILE=thorough) runs 10x as many, for a fuzzing session.
#: Examples per hypothesis test in ``make test``.
FUZZ_EXAMPLES = 40
hypothesis_settings.register_profile("spectrogui", deadline=None, max_examples=FUZZ_EXAMPLES)
hypothesis_settings.register_profile(
    "thorough", deadline=None, max_examples=10 * FUZZ_EXAMPLES, print_blob=True
)
hypothesis_settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "spectrogui"))

#: ../shared/data beside the repository (present on developer machines and in CI).
SHARED_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


def shared_data(*parts: str) -> Path:
    """Path into ../shared/data; skips the test with a reason when it is absent."""
    path = SHARED_DATA.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"shared data not found at {path}")
    return path


#: Where the suite's own fixtures live: only these tie tests together under pytest-xdist.
TESTS_DIR = Path(__file__).resolve().parent
#: Wider-scoped fixtures every process sets up for itself (autouse): they tie no tests.
PER_PROCESS_FIXTURES = frozenset({"frozen_imports"})


def _shared_fixture_keys(item) -> list[str]:
    """The suite's module-, class-, package- and session-scoped fixtures ``item`` uses
    (directly or through other fixtures), as keys: a session fixture is one key for the
    whole run, a module fixture one key per module."""
    info = getattr(item, "_fixtureinfo", None)
    if info is None:
        return []
    keys = []
    for name in info.names_closure:
        defs = info.name2fixturedefs.get(name)
        if not defs:
            continue
        fdef = defs[-1]
        if fdef.scope == "function" or name in PER_PROCESS_FIXTURES:
            continue
        code = getattr(fdef.func, "__code__", None)
        if code is None or not Path(code.co_filename).resolve().is_relative_to(TESTS_DIR):
            continue  # a plugin's (qapp, tmp_path_factory): cheap, not ours to share
        if fdef.scope == "session":
            keys.append(f"session:{name}")
        else:
            keys.append(f"{fdef.scope}:{item.path}:{name}")
    return keys


def shared_fixture_groups(items) -> dict[object, str]:
    """``{item: group}`` for the items that share one of the suite's wider-scoped fixtures
    (:func:`_shared_fixture_keys`): items tied through any chain of shared fixtures get one
    group, named after the first such fixture. Items sharing nothing get no group."""
    parent: dict[str, str] = {}

    def find(key: str) -> str:
        while parent.setdefault(key, key) != key:
            parent[key] = parent[parent[key]]
            key = parent[key]
        return key

    item_keys = {}
    for item in items:
        keys = _shared_fixture_keys(item)
        if keys:
            item_keys[item] = keys
            for key in keys[1:]:
                parent[find(key)] = find(keys[0])
    return {item: find(keys[0]) for item, keys in item_keys.items()}


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    """Under pytest-xdist (``make test``: ``-n 4 --dist loadgroup``), tests that share a
    module- or session-scoped fixture of the suite run in one process, so it is built once
    (a trained model, an emulator process); every other test is scheduled on its own, so
    the processes finish together. A test's own ``xdist_group`` mark wins."""
    if not config.pluginmanager.hasplugin("xdist"):
        return
    for item, group in shared_fixture_groups(items).items():
        if item.get_closest_marker("xdist_group") is None:
            item.add_marker(pytest.mark.xdist_group(group))


@pytest.fixture
def fast_sim(monkeypatch):
    """Simulated rigs built during the test run their arm moves and fingers
    :data:`FAST_SIM_SCALE` times faster than commanded (``$SPECTROGUI_SIM_TIME_SCALE``, so
    also in the ``spectrogui`` processes the test starts): grasps take a fraction of real
    time. For tests that do not act in the middle of a move they do not wait for."""
    from spectrogui.devices.sim import TIME_SCALE_ENV

    monkeypatch.setenv(TIME_SCALE_ENV, str(FAST_SIM_SCALE))
    return FAST_SIM_SCALE


#: Speed-up of :func:`fast_sim`.
FAST_SIM_SCALE = 4.0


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


@pytest.fixture(scope="session", autouse=True)
def frozen_imports():
    """Every module the tests imported is moved out of the collector's sight (gc.freeze), so
    the collections after each GUI test look at that test's objects only (~10 ms, not
    ~150 ms for the ~200,000 objects of Qt, numpy, scikit-learn and the app)."""
    gc.collect()
    gc.freeze()
    yield
    gc.unfreeze()


@pytest.fixture(autouse=True)
def collect_on_the_main_thread():
    """No automatic cycle collection during a test, one full collection on the main thread
    after it: Qt objects a GUI test left in cycles must not be destroyed later on a thread of
    another test (a live-classification or recorder thread), which deadlocks Qt against the
    main thread (see ui/gui_thread_gc.py; the windows do the same for the app)."""
    was_enabled = gc.isenabled()
    gc.disable()
    yield
    gc.collect()
    if was_enabled:
        gc.enable()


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
    leaked = []
    for _attempt in range(4):
        # Collect the test's widget cycles here, on the GUI thread: left to the automatic
        # collector they would be destroyed on whichever thread allocates next (a device
        # thread of the next test), which deadlocks Qt (see ui/gui_thread_gc.py).
        gc.collect()
        app.sendPostedEvents(None, QtCore.QEvent.Type.DeferredDelete)
        app.processEvents()
        leaked = [
            w
            for w in app.topLevelWidgets()
            if id(w) not in before and w.isVisible() and not isinstance(w, (QtWidgets.QMenu,))
        ]
        if not leaked:
            break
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
