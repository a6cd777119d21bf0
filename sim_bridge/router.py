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

Trust, so that the world and the link model can believe the sysid a frame arrives with: an
``onboard`` link may only originate its own UAV's sysid, and a ``ground`` link only sysids no
UAV owns; anything else is dropped at the door and counted (``spoofed``). A link learns at most
``MAX_SEEN_PER_LINK`` (sysid, compid) pairs (a flood of made-up systems is still forwarded as
broadcast, but not learnt; ``unlearnt``), and a targeted frame finds its links in one lookup.
A tlog that cannot be written is reported once in ``warnings`` and stops; routing goes on.
Frames of ids the dialect does not know are forwarded but not logged (``not_logged``): pymavlink
would lose the valid frame after one in a tlog.
"""

from __future__ import annotations

import heapq
import struct
from collections import deque
from dataclasses import dataclass, field

from disomp_mav.mavlink.framing import MESSAGE_INFO, Frame, Framer
from disomp_mav.mavlink.tlog import TlogWriter

from .linkmodel import LinkModel, LinkSettings

__all__ = ["Router", "LinkStats", "OutFilter", "SEND_ONLY", "MAX_SEEN_PER_LINK"]

MAX_SEEN_PER_LINK = 4096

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
    spoofed: int = 0       # a sysid this link may not originate (dropped)
    unlearnt: int = 0      # from a (sysid, compid) beyond MAX_SEEN_PER_LINK: routed, not learnt
    not_logged: int = 0    # ids the dialect does not know: forwarded, kept out of the tlogs

    @property
    def drops(self) -> int:
        return self.corrupt + self.dropped_loss + self.dropped_range + self.dropped_bandwidth + self.unroutable


# Messages that are addressed to a system (they carry target_system): commands, missions,
# parameters... as opposed to broadcast telemetry.
ADDRESSED_IDS = frozenset(i for i, info in MESSAGE_INFO.items() if info.target_system_ofs is not None)


@dataclass(frozen=True)
class OutFilter:
    """What a link takes: only these message ids (None: any), and with ``addressed_only``
    only addressed messages (commands, missions, parameters), not broadcast telemetry, but
    for the broadcast ids in ``also``."""

    msgids: frozenset[int] | None = None
    addressed_only: bool = False
    also: frozenset[int] = frozenset()

    def accepts(self, msgid: int) -> bool:
        if self.msgids is not None and msgid not in self.msgids:
            return False
        return not self.addressed_only or msgid in ADDRESSED_IDS or msgid in self.also


SEND_ONLY = OutFilter(frozenset())  # a sensor's link: nothing is routed to it


@dataclass
class _Link:
    name: str
    kind: str = "ground"
    owner: int | None = None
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
        # frames on their way, (due, order, dst, raw): those falling due no sooner than the one
        # queued before them (a fixed latency) wait in a FIFO, the others (jitter, a bandwidth
        # queue) in a heap; both are taken out by (due, order), as one queue would be
        self._queue: list[tuple[float, int, int, bytes]] = []
        self._fifo: deque[tuple[float, int, int, bytes]] = deque()
        self._order = 0
        self._next_link = 0
        self._now: list[tuple[int, bytes]] = []  # frames on perfect hops: out at the next poll
        self._routes: dict[int, dict[int, set[int]]] = {}  # sysid -> compid -> links that saw it
        self._by_sys: dict[int, tuple[int, ...]] = {}        # sysid -> links that saw any of its compids
        self._owners: dict[int, int] = {}                     # UAV sysid -> its onboard links
        self._fanout: dict[tuple[int, int], list[int]] = {}   # (from link, msgid) -> where a broadcast goes
        self.warnings: list[str] = []                         # each said once: a tlog that failed
        self.merged_tlog = merged_tlog
        if merged_tlog is not None:
            merged_tlog.on_error = self._tlog_failed

    # ------------------------------------------------------------------ links

    def add_link(self, name: str, kind: str = "ground", owner: int | None = None,
                 settings: LinkSettings | None = None, tlog: TlogWriter | None = None,
                 out: OutFilter | None = None) -> int:
        """A new link; ``out`` filters what is routed to it (default: everything)."""
        link = self._next_link
        self._next_link += 1
        self._fanout.clear()
        self.model.add(link, kind, owner, settings)
        self._links[link] = _Link(name, kind, owner, out, tlog=tlog)
        if kind == "onboard":
            self._owners[owner] = self._owners.get(owner, 0) + 1
        if tlog is not None:
            tlog.on_error = self._tlog_failed
        return link

    def remove_link(self, link: int) -> None:
        """Forget a link (a TCP client gone): its routes, its tlog (closed), its stats."""
        lk = self._links.pop(link)
        self._fanout.clear()
        for sysid, compid in lk.seen:
            links = self._routes.get(sysid, {}).get(compid)
            if links is not None:
                links.discard(link)
                if not links:
                    del self._routes[sysid][compid]
            self._refresh_sys(sysid)
        if lk.kind == "onboard":
            self._owners[lk.owner] -= 1
            if not self._owners[lk.owner]:
                del self._owners[lk.owner]
        if lk.tlog is not None:
            lk.tlog.close()
        self.model.remove(link)
        self._queue = [q for q in self._queue if q[2] != link]
        heapq.heapify(self._queue)
        self._fifo = deque(q for q in self._fifo if q[2] != link)
        self._now = [(d, raw) for d, raw in self._now if d != link]

    def _tlog_failed(self, error: str) -> None:
        self.warnings.append(f"tlog {error}; logging to it stopped, routing goes on")

    def _refresh_sys(self, sysid: int) -> None:
        by_comp = self._routes.get(sysid)
        links = tuple(sorted(set().union(*by_comp.values()))) if by_comp else ()
        if links:
            self._by_sys[sysid] = links
        else:
            self._by_sys.pop(sysid, None)
            self._routes.pop(sysid, None)

    def seen_count(self, link: int) -> int:
        return len(self._links[link].seen)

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
        if compid == 0:
            return list(self._by_sys.get(sysid, ()))
        by_comp = self._routes.get(sysid)
        return sorted(by_comp.get(compid, ())) if by_comp else []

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
        st = lk.stats
        st.rx_msgs += 1
        st.rx_bytes += len(fr.raw)
        if (fr.sysid != lk.owner) if lk.kind == "onboard" else (fr.sysid in self._owners):
            st.spoofed += 1
            return
        key = (fr.sysid, fr.compid)
        if key not in lk.seen:
            if len(lk.seen) < MAX_SEEN_PER_LINK:
                lk.seen.add(key)
                self._routes.setdefault(fr.sysid, {}).setdefault(fr.compid, set()).add(link)
                self._refresh_sys(fr.sysid)
            else:
                st.unlearnt += 1
        if not fr.known:
            st.not_logged += 1
        else:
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
            dests = self._fanout.get((link, mid))
            if dests is None:
                dests = [i for i, lk in links.items() if i != link and (lk.out is None or lk.out.accepts(mid))]
                if fr.known:  # the dialect's ids only: a stream of made-up ones must not grow it
                    self._fanout[(link, mid)] = dests
        else:
            seeing = self._by_sys.get(ts, ()) if tc == 0 else self.links_seeing(ts, tc)
            dests = [i for i in seeing if i != link and (links[i].out is None or links[i].out.accepts(mid))]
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
            item = (verdict.due_s, self._order, dst, fr.raw)
            fifo = self._fifo
            if not fifo or fifo[-1][0] <= item[0]:
                fifo.append(item)
            else:
                heapq.heappush(self._queue, item)

    def poll(self, now_s: float) -> list[tuple[int, bytes]]:
        """Frames due by ``now_s``, in the order they fall due."""
        out = []
        q, fifo = self._queue, self._fifo
        while fifo and fifo[0][0] <= now_s:
            if q and q[0] < fifo[0]:
                _, _, dst, raw = heapq.heappop(q)
            else:
                _, _, dst, raw = fifo.popleft()
            out.append((dst, raw))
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
        heads = [w[0][0] for w in (self._queue, self._fifo) if w]
        return min(heads) if heads else None

    def close(self) -> None:
        for lk in self._links.values():
            if lk.tlog is not None:
                lk.tlog.close()
        if self.merged_tlog is not None:
            self.merged_tlog.close()
