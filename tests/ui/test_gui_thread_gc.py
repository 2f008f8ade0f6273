"""While a window is open, reference cycles (and the Qt widgets in them) are collected on
the GUI thread, never on a device or recorder thread, where Qt's destructors deadlock."""

from __future__ import annotations

import gc
import threading
import weakref

from PySide6 import QtWidgets


class _Cycle:
    """A widget kept alive only by a reference cycle, noting where it was collected."""

    def __init__(self, where: list) -> None:
        self.me = self
        self.widget = QtWidgets.QLabel("garbage")
        self._finalizer = weakref.finalize(
            self, lambda: where.append(threading.current_thread().name)
        )


def test_while_the_window_is_open_cycles_are_collected_on_the_gui_thread_only(qtbot, open_window):
    gc.enable()  # as in the app before its window opens (the suite turns it off per test)
    win = open_window()
    assert not gc.isenabled(), "automatic collection would run on any thread"
    where: list[str] = []
    _Cycle(where)
    # a device thread allocating a lot: with automatic collection on, it would collect
    worker = threading.Thread(target=lambda: [[] for _ in range(200_000)], name="allocator")
    worker.start()
    worker.join()
    assert where == [], "collected off the GUI thread"
    for _ in range(1000):  # fill generation 0 past its threshold for the timer
        _Cycle([])
    qtbot.waitUntil(lambda: bool(where), timeout=5000)
    assert where == [threading.main_thread().name]
    win.close()
    assert gc.isenabled(), "closing the last window gives automatic collection back"
