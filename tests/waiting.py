"""Polling helper for tests of threaded code without a Qt event loop."""

from __future__ import annotations

import time


def wait_for(cond, timeout: float = 10.0, step: float = 0.01) -> bool:
    """Poll ``cond()`` every ``step`` s until it is true (True) or ``timeout`` s pass (False)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if cond():
            return True
        time.sleep(step)
    return False
