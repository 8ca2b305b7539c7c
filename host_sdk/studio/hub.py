"""The stream hub: the hand's states and events, fanned out to every open page.

:class:`StreamHub` is fed from the SDK's threads (``Hand.on_state``/``on_event`` callbacks run on
the dispatcher thread) and delivers on the server's asyncio loop: each message is encoded to JSON
once and put on every page's queue. A page that cannot keep up loses its oldest-first *new*
messages once its queue holds :data:`PAGE_QUEUE` of them; every drop is counted, per page, and the
page sees it as a gap in the running index ``n`` (a slow page never slows the hand, the SDK or
the other pages).
"""

from __future__ import annotations

import asyncio
import json
import logging
import threading
from dataclasses import dataclass, field
from typing import Any

__all__ = ["PAGE_QUEUE", "PageStream", "StreamHub"]

log = logging.getLogger(__name__)

PAGE_QUEUE = 600
"""Messages a page may fall behind before new ones are dropped for it: 10 s of the 60 Hz stream."""


@dataclass(eq=False)
class PageStream:
    """One page's queue of encoded messages."""

    queue: asyncio.Queue[str] = field(default_factory=lambda: asyncio.Queue(PAGE_QUEUE))
    dropped: int = 0
    sent: int = 0


class StreamHub:
    """Encodes each message once and hands it to every subscribed page's queue."""

    def __init__(self) -> None:
        self._loop: asyncio.AbstractEventLoop | None = None
        self._pages: list[PageStream] = []
        self._lock = threading.Lock()
        self.published = 0
        """Messages published so far (all kinds)."""

    def attach(self, loop: asyncio.AbstractEventLoop) -> None:
        """Deliver on ``loop`` (the server's); messages published before are not kept."""
        self._loop = loop

    def detach(self) -> None:
        """Stop delivering (the server is shutting down)."""
        self._loop = None

    def subscribe(self) -> PageStream:
        """A new page's stream (call on the server's loop)."""
        page = PageStream()
        with self._lock:
            self._pages.append(page)
        return page

    def unsubscribe(self, page: PageStream) -> None:
        """Forget a page."""
        with self._lock:
            if page in self._pages:
                self._pages.remove(page)

    @property
    def pages(self) -> int:
        """Number of subscribed pages."""
        with self._lock:
            return len(self._pages)

    def publish(self, message: dict[str, Any]) -> None:
        """Send ``message`` to every page (thread-safe; returns at once)."""
        loop = self._loop
        if loop is None or loop.is_closed():
            return
        text = json.dumps(message, separators=(",", ":"), allow_nan=False)
        self.published += 1
        try:
            loop.call_soon_threadsafe(self._deliver, text)
        except RuntimeError:  # the loop closed meanwhile
            log.debug("hub: loop closed, message dropped")

    def _deliver(self, text: str) -> None:
        with self._lock:
            pages = list(self._pages)
        for page in pages:
            try:
                page.queue.put_nowait(text)
                page.sent += 1
            except asyncio.QueueFull:
                page.dropped += 1
