"""Python's cycle collector runs on the GUI thread only, while a window is open.

The collector runs in whichever thread happens to allocate when a generation fills up. If
that is a device, recorder or training thread and the garbage holds Qt widgets (a closed
dialog, a review window in a reference cycle), their C++ destructors run on that thread:
Qt takes its object mutex there and waits for the GIL while the GUI thread, holding the
GIL, waits for the same mutex to delete a widget of its own. The app freezes (seen as a
hung test: the recorder thread in ``gc_collect_main`` -> ``~QObject``, the GUI thread in
``QBasicMutex::lockInternal``).

So while any window holds a :class:`GuiThreadCollection` started, automatic collection is
off and pyqtgraph's :class:`~pyqtgraph.util.garbage_collector.GarbageCollector` collects
on a GUI-thread timer, with the same thresholds. Stopping the last one (after the window's
threads were joined) collects once, on the GUI thread, and turns automatic collection back
on. Both are called from the GUI thread.
"""

from __future__ import annotations

import gc

__all__ = ["GuiThreadCollection"]

_running: list[GuiThreadCollection] = []
_was_enabled = True


class GuiThreadCollection:
    """Collect cycles on the GUI thread every ``interval_s`` seconds while started."""

    def __init__(self, interval_s: float = 1.0) -> None:
        self.interval_s = float(interval_s)
        self._collector = None

    @property
    def running(self) -> bool:
        """Whether this owner's timer collects (and automatic collection is off)."""
        return self._collector is not None

    def start(self) -> None:
        """Turn automatic collection off and collect on a GUI-thread timer. Idempotent."""
        global _was_enabled
        if self._collector is not None:
            return
        from pyqtgraph.util.garbage_collector import GarbageCollector

        if not _running:
            _was_enabled = gc.isenabled()
        self._collector = GarbageCollector(interval=self.interval_s)  # disables gc
        _running.append(self)

    def stop(self) -> None:
        """Stop this owner's timer; the last one collects now and restores automatic
        collection. Idempotent."""
        collector, self._collector = self._collector, None
        if collector is None:
            return
        collector.timer.stop()
        _running.remove(self)
        if not _running:
            gc.collect()
            if _was_enabled:
                gc.enable()
