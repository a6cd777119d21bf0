"""The realtime driver of a MAVLink core: a few lines around its links and a pacer.

Each tick: feed the core what each of its links received, poll it, send what it returned on
the link it named (or on ``default_link`` when it named one this driver does not have), then
sleep ``tick_s`` of wall time. Time is the :class:`~disomp_mav.mavlink.clock.Pacer`'s virtual
time, so several processes sharing a pacer origin share one clock.
"""

from __future__ import annotations

import time

from .clock import Pacer

__all__ = ["run_core"]


def run_core(core, links: dict, pacer: Pacer, *, default_link: str, stop=None, until_s: float | None = None,
             tick_s: float = 0.01, on_tick=None) -> float:
    """Drive ``core`` until ``stop()`` is true or virtual time reaches ``until_s``; returns
    the virtual time at the end. ``on_tick(now_s)`` runs after every tick."""
    now = pacer.now()
    while not (stop and stop()) and (until_s is None or now < until_s):
        now = pacer.now()
        for name, link in links.items():
            for data in link.recv_all():
                core.receive(name, data, now, datagram=link.datagram)
        out: dict[str, list[bytes]] = {}
        for name, data in core.poll(now):
            out.setdefault(name if name in links else default_link, []).append(data)
        for name, frames in out.items():
            links[name].send(frames)
        if on_tick is not None:
            on_tick(now)
        time.sleep(tick_s)
    return now
