"""The MAVLink router core: no sockets, no clock.

    router.add_link(name, kind, owner)         -> link id
    router.receive(link, data, now_s)          # bytes that arrived on a link
    router.poll(now_s) -> [(link, frame bytes)] # what is due to go out, and where

Rules, as mavlink-router has them:
- A link learns every (sysid, compid) that sends on it.
- A frame with a target system goes only to links that have seen that system (and that
  component, unless the target component is 0); with none, it is dropped (unroutable).
- Any other frame (broadcast, or an id without target fields, or an id the dialect does
  not know) goes to every other link.
- Never back to the link it came from, and never what a link's outbound filter
  (:class:`OutFilter`, mavlink-router's AllowMsgIdOut) does not take: a sensor's link takes
  nothing, a planner's only the messages it reads, a vehicle's only what is addressed to it. Frames are forwarded byte for byte: MAVLink 1 and 2,
  signed frames untouched, unknown ids unchecked.
- Between links, the :class:`sim_bridge.linkmodel.LinkModel` decides what arrives and when;
  it learns each UAV's position from its GLOBAL_POSITION_INT.
- Corrupt frames are dropped and counted per link; the framer finds the next frame.
"""

from __future__ import annotations

import heapq
import struct
from dataclasses import dataclass, field

from disomp_mav.mavlink.framing import MESSAGE_INFO, Frame, Framer
from disomp_mav.mavlink.tlog import TlogWriter

from .linkmodel import LinkModel, LinkSettings

__all__ = ["Router", "LinkStats", "OutFilter", "SEND_ONLY"]

_GLOBAL_POSITION_INT = 33
_LATLON = struct.Struct("<ii")


@dataclass
class LinkStats:
    rx_msgs: int = 0
    rx_bytes: int = 0
    tx_msgs: int = 0
    tx_bytes: int = 0
    corrupt: int = 0       # frames failing their CRC
    junk_bytes: int = 0    # bytes outside any frame
    dropped_loss: int = 0
    dropped_range: int = 0
    dropped_bandwidth: int = 0
    unroutable: int = 0    # targeted at a system no link has seen

    @property
    def drops(self) -> int:
        return self.corrupt + self.dropped_loss + self.dropped_range + self.dropped_bandwidth + self.unroutable


# Messages that are addressed to a system (they carry target_system): commands, missions,
# parameters... as opposed to broadcast telemetry.
ADDRESSED_IDS = frozenset(i for i, info in MESSAGE_INFO.items() if info.target_system_ofs is not None)


@dataclass(frozen=True)
class OutFilter:
    """What a link takes: only these message ids (None: any), and with ``addressed_only``
    only addressed messages (commands, missions, parameters), not broadcast telemetry."""

    msgids: frozenset[int] | None = None
    addressed_only: bool = False

    def accepts(self, msgid: int) -> bool:
        if self.msgids is not None and msgid not in self.msgids:
            return False
        return not self.addressed_only or msgid in ADDRESSED_IDS


SEND_ONLY = OutFilter(frozenset())  # a sensor's link: nothing is routed to it


@dataclass
class _Link:
    name: str
    out: OutFilter | None = None
    framer: Framer = field(default_factory=Framer)
    seen: set[tuple[int, int]] = field(default_factory=set)
    stats: LinkStats = field(default_factory=LinkStats)
    tlog: TlogWriter | None = None


class Router:
    def __init__(self, model: LinkModel | None = None, merged_tlog: TlogWriter | None = None, tap=None):
        """``tap(now_s, frame)``, if given, sees every frame the router takes in, once."""
        self.model = model or LinkModel()
        self.tap = tap
        self._links: dict[int, _Link] = {}
        self._queue: list[tuple[float, int, int, bytes]] = []  # (due, order, dst, raw)
        self._order = 0
        self._now: list[tuple[int, bytes]] = []  # frames on perfect hops: out at the next poll
        self._routes: dict[int, dict[int, set[int]]] = {}  # sysid -> compid -> links that saw it
        self.merged_tlog = merged_tlog

    # ------------------------------------------------------------------ links

    def add_link(self, name: str, kind: str = "ground", owner: int | None = None,
                 settings: LinkSettings | None = None, tlog: TlogWriter | None = None,
                 out: OutFilter | None = None) -> int:
        """A new link; ``out`` filters what is routed to it (default: everything)."""
        link = len(self._links)
        self._links[link] = _Link(name, out, tlog=tlog)
        self.model.add(link, kind, owner, settings)
        return link

    def name_of(self, link: int) -> str:
        return self._links[link].name

    def flush_tlogs(self, now_s: float) -> None:
        """Give every tlog the chance to flush (they flush at most every half second)."""
        for lk in self._links.values():
            if lk.tlog is not None:
                lk.tlog.maybe_flush(now_s)
        if self.merged_tlog is not None:
            self.merged_tlog.maybe_flush(now_s)

    def stats(self) -> dict[str, LinkStats]:
        return {lk.name: lk.stats for lk in self._links.values()}

    def links_seeing(self, sysid: int, compid: int = 0) -> list[int]:
        """Links that have seen ``sysid`` (and ``compid``, unless 0), in link order."""
        by_comp = self._routes.get(sysid)
        if not by_comp:
            return []
        if compid == 0:
            return sorted(set().union(*by_comp.values()))
        return sorted(by_comp.get(compid, ()))

    # ------------------------------------------------------------------ traffic

    def receive(self, link: int, data: bytes, now_s: float, datagram: bool = True) -> None:
        """Bytes from ``link``: one UDP datagram (``datagram``) or a piece of a TCP stream."""
        lk = self._links[link]
        before_bad, before_junk = lk.framer.dropped, lk.framer.junk_bytes
        frames = lk.framer.feed(data, datagram=datagram)
        lk.stats.corrupt += lk.framer.dropped - before_bad
        lk.stats.junk_bytes += lk.framer.junk_bytes - before_junk
        for fr in frames:
            self._route(link, lk, fr, now_s)

    def _route(self, link: int, lk: _Link, fr: Frame, now_s: float) -> None:
        lk.stats.rx_msgs += 1
        lk.stats.rx_bytes += len(fr.raw)
        key = (fr.sysid, fr.compid)
        if key not in lk.seen:
            lk.seen.add(key)
            self._routes.setdefault(fr.sysid, {}).setdefault(fr.compid, set()).add(link)
        if lk.tlog is not None:
            lk.tlog.write(now_s, fr.raw)
        if self.merged_tlog is not None:
            self.merged_tlog.write(now_s, fr.raw)
        if self.tap is not None:
            self.tap(now_s, fr)
        if fr.msgid == _GLOBAL_POSITION_INT and fr.compid == 1 and len(fr.payload) >= 12:
            lat, lon = _LATLON.unpack_from(fr.payload.ljust(12, b"\0"), 4)
            self.model.positions[fr.sysid] = (lat / 1e7, lon / 1e7)
        ts, tc = fr.target()
        links = self._links
        mid = fr.msgid
        if ts == 0:
            dests = [i for i, lk in links.items() if i != link and (lk.out is None or lk.out.accepts(mid))]
        else:
            dests = [i for i in self.links_seeing(ts, tc) if i != link and (links[i].out is None or links[i].out.accepts(mid))]
            if not dests:
                lk.stats.unroutable += 1
                return
        for dst in dests:
            if self.model.is_perfect(link, dst):
                self._now.append((dst, fr.raw))
                continue
            verdict = self.model.judge(link, dst, len(fr.raw), now_s)
            if verdict.due_s is None:
                st = self._links[dst].stats
                if verdict.reason == "range":
                    st.dropped_range += 1
                elif verdict.reason == "loss":
                    st.dropped_loss += 1
                else:
                    st.dropped_bandwidth += 1
                continue
            self._order += 1
            heapq.heappush(self._queue, (verdict.due_s, self._order, dst, fr.raw))

    def poll(self, now_s: float) -> list[tuple[int, bytes]]:
        """Frames due by ``now_s``, in the order they fall due."""
        out = []
        q = self._queue
        while q and q[0][0] <= now_s:
            _, _, dst, raw = heapq.heappop(q)
            out.append((dst, raw))
        if self._now:
            out += self._now
            self._now = []
        for dst, raw in out:
            lk = self._links[dst]
            lk.stats.tx_msgs += 1
            lk.stats.tx_bytes += len(raw)
            if lk.tlog is not None:
                lk.tlog.write(now_s, raw)
        return out

    def next_due_s(self) -> float | None:
        if self._now:
            return float("-inf")
        return self._queue[0][0] if self._queue else None

    def close(self) -> None:
        for lk in self._links.values():
            if lk.tlog is not None:
                lk.tlog.close()
        if self.merged_tlog is not None:
            self.merged_tlog.close()
