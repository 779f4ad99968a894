"""Newest frame wins: one slot per page, so a slow or paused page drops frames and never holds up the stream.

Every client (a page's WebSocket, an SSE follower) owns a :class:`Mailbox` of one frame slot and one status slot.
The producer's packet replaces whatever frame the slot still holds (counted as dropped); the client's sender takes
the slot when its last send has gone out. Memory per client is bounded by one packet plus what its socket's
transport buffers before it stops accepting (the sender awaits the transport's drain), whatever the number of
frames or clients.
"""
from __future__ import annotations

import asyncio


class Mailbox:
    """One frame slot and one status slot; :meth:`get` waits for either."""

    def __init__(self):
        self.frame = None
        self.status = None
        self.dropped = 0
        self.event = asyncio.Event()

    def put(self, packet) -> None:
        if self.frame is not None:
            self.dropped += 1
        self.frame = packet
        self.event.set()

    def put_status(self, status) -> None:
        self.status = status
        self.event.set()

    async def get(self):
        """The newest frame if there is one, else the new status (waits while both are empty): a status that
        follows the last frame (the source ended) reaches the page after it."""
        while self.frame is None and self.status is None:
            self.event.clear()
            await self.event.wait()
        if self.frame is not None:
            item, self.frame = self.frame, None
        else:
            item, self.status = self.status, None
        return item


class Hub:
    """The latest packet, the source's status, and the clients' mailboxes (used on the event loop only)."""

    def __init__(self, status):
        self.latest = None
        self.status = status
        self.clients: set = set()
        self.published = 0

    def publish(self, packet) -> None:
        self.latest = packet
        self.published += 1
        for box in self.clients:
            box.put(packet)

    def set_status(self, status) -> None:
        self.status = status
        for box in self.clients:
            box.put_status(status)

    def join(self) -> Mailbox:
        box = Mailbox()
        if self.latest is not None:
            box.put(self.latest)
        if self.status.state != "running":
            box.put_status(self.status)
        self.clients.add(box)
        return box

    def leave(self, box: Mailbox) -> None:
        self.clients.discard(box)
