"""The shape every MAVLink core of ours has (DESIGN.md section 3), h11's way.

    core.receive(link, data, now_s)   # bytes that arrived on one of the core's links
    core.poll(now_s) -> [Outgoing]    # what to send now, and on which link

A core has no sockets and no clock: its drivers (lockstep or realtime) pass bytes and time in.
"""

from __future__ import annotations

from typing import NamedTuple, Protocol

__all__ = ["Outgoing", "MavlinkCore"]


class Outgoing(NamedTuple):
    """One frame (or several, concatenated) to send on the core's link ``link``."""

    link: str
    data: bytes


class MavlinkCore(Protocol):
    def receive(self, link: str, data: bytes, now_s: float, datagram: bool = True) -> None: ...

    def poll(self, now_s: float) -> list[Outgoing]: ...
