"""A bounded, thread-safe buffer of the newest items of one stream, for display."""

from __future__ import annotations

import threading
from collections import deque
from typing import Generic, TypeVar

T = TypeVar("T")

__all__ = ["RingBuffer"]


class RingBuffer(Generic[T]):
    """Keeps the newest ``capacity`` items; older ones fall off.

    One writer (a reader thread) appends; any thread reads. Reads never block the writer for
    longer than a list copy of at most ``capacity`` references.
    """

    def __init__(self, capacity: int) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        self.capacity = int(capacity)
        self._items: deque[T] = deque(maxlen=self.capacity)
        self._lock = threading.Lock()
        self._appended = 0

    def append(self, item: T) -> None:
        """Add the newest item."""
        with self._lock:
            self._items.append(item)
            self._appended += 1

    @property
    def total_appended(self) -> int:
        """How many items were ever appended (including those that fell off)."""
        return self._appended

    def latest(self) -> T | None:
        """The newest item, or None when empty."""
        with self._lock:
            return self._items[-1] if self._items else None

    def last(self, n: int) -> list[T]:
        """Up to ``n`` newest items, oldest first."""
        with self._lock:
            if n >= len(self._items):
                return list(self._items)
            return list(self._items)[-n:]

    def snapshot(self) -> list[T]:
        """All buffered items, oldest first."""
        with self._lock:
            return list(self._items)

    def clear(self) -> None:
        """Drop every buffered item."""
        with self._lock:
            self._items.clear()

    def __len__(self) -> int:
        return len(self._items)
