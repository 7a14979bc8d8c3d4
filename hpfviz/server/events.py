"""Per-session event bus: worker threads publish, SSE connections (asyncio) consume.

An event is a JSON-ready dict ``{"seq", "kind", "time", ...}``; kinds used by the lab:
``scenario`` (an edit was accepted), ``solving``, ``field`` (a new field or a solve error),
``runs`` (a comparison started), ``run`` (progress / final status of one run), ``closed``.
Queues are bounded: a slow subscriber loses its oldest events, never the server's memory.
"""

from __future__ import annotations

import asyncio
import itertools
import threading
import time
from typing import Any

CLOSED = {"kind": "closed"}


class Subscription:
    """One consumer: an asyncio queue living on ``loop`` (bounded, drops the oldest)."""

    def __init__(self, loop: asyncio.AbstractEventLoop, maxsize: int = 256):
        self.loop = loop
        self.queue: asyncio.Queue = asyncio.Queue(maxsize=maxsize)
        self.dropped = 0

    def _put(self, event: dict) -> None:  # runs on self.loop
        if self.queue.full():
            self.queue.get_nowait()
            self.dropped += 1
        self.queue.put_nowait(event)


class EventBus:
    """Thread-safe fan-out of events to every current :class:`Subscription`."""

    def __init__(self, maxsize: int = 256):
        self._subs: set[Subscription] = set()
        self._lock = threading.Lock()
        self._seq = itertools.count(1)
        self._maxsize = maxsize

    def subscribe(self, loop: asyncio.AbstractEventLoop) -> Subscription:
        sub = Subscription(loop, self._maxsize)
        with self._lock:
            self._subs.add(sub)
        return sub

    def unsubscribe(self, sub: Subscription) -> None:
        with self._lock:
            self._subs.discard(sub)

    @property
    def subscribers(self) -> int:
        with self._lock:
            return len(self._subs)

    def publish(self, kind: str, **data: Any) -> dict:
        event = {"seq": next(self._seq), "kind": kind, "time": time.time(), **data}
        with self._lock:
            subs = list(self._subs)
        for sub in subs:
            try:
                sub.loop.call_soon_threadsafe(sub._put, event)
            except RuntimeError:  # the consumer's loop is gone
                self.unsubscribe(sub)
        return event

    def close(self) -> None:
        """Tell every subscriber the session is gone (their streams end)."""
        with self._lock:
            subs = list(self._subs)
            self._subs.clear()
        for sub in subs:
            try:
                sub.loop.call_soon_threadsafe(sub._put, CLOSED)
            except RuntimeError:
                pass
