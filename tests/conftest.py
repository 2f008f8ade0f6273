"""Shared fixtures: offscreen Qt, an isolated app home, and leak checks (napari-style)."""

from __future__ import annotations

import gc
import os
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
def app_home(tmp_path, monkeypatch) -> Path:
    """An empty settings folder for the app, used instead of the user's."""
    home = tmp_path / "home"
    home.mkdir()
    monkeypatch.setenv("SPECTROGUI_HOME", str(home))
    return home
