"""The router core with the cores of this process and links to the outside attached to it.

    hub = Hub(router)
    hub.add_core("planner1", agent_link, kind="onboard", owner=1)   # in memory
    hub.add_link("vehicle1", open_link("udpin:0.0.0.0:14551"), kind="onboard", owner=1)  # a socket
    hub.step(now_s)

One step: read every outside link into the router; deliver what the router lets through
(its link model decides what and when) to the cores and the outside links; poll every core
and hand what it sends to the router. The lockstep SITL driver and ``disomp fly`` are this
loop with different cores and clocks. A core that stops (a lost UAV) is removed: its links
stay in the router (their statistics with them) but carry nothing more.
"""

from __future__ import annotations

from dataclasses import dataclass

from disomp_mav.mavlink.core import Outgoing

from .router import Router

__all__ = ["Hub", "VehicleCore"]


@dataclass
class _Attached:
    core: object
    core_link: str


class VehicleCore:
    """A simulated vehicle in the core shape: its MAVLink face, stepped by the driver."""

    def __init__(self, vehicle, face):
        self.vehicle = vehicle
        self.face = face

    def receive(self, link: str, data: bytes, now_s: float, datagram: bool = True) -> None:
        self.face.receive(data, now_s, datagram=datagram)

    def poll(self, now_s: float) -> list[Outgoing]:
        return [Outgoing("mavlink", f) for f in self.face.poll(now_s)]


class Hub:
    def __init__(self, router: Router):
        self.router = router
        self._cores: dict[int, _Attached] = {}        # router link -> the core behind it
        self._core_links: dict[int, dict[str, int]] = {}  # id(core) -> its link names -> router links
        self._order: list[tuple] = []                  # (core, its links, its first link), in polling order
        self._external: dict[int, object] = {}         # router link -> a Link of disomp_mav.mavlink.links

    def add_core(self, name: str, core, kind: str = "ground", owner: int | None = None, core_link: str = "mavlink",
                 out=None, tlog=None) -> int:
        """Attach ``core``'s link ``core_link`` as router link ``name`` (``out``: its outbound
        filter); a core may have several links (add it once per link). Returns the router link."""
        link = self.router.add_link(name, kind, owner, tlog=tlog, out=out)
        self._cores[link] = _Attached(core, core_link)
        links = self._core_links.setdefault(id(core), {})
        if not links:
            self._order.append((core, links, link))  # its first link takes frames that name none
        links[core_link] = link
        return link

    def add_link(self, name: str, link, kind: str = "ground", owner: int | None = None, tlog=None, out=None) -> int:
        """Attach an outside link (socket, serial port) as router link ``name``."""
        rl = self.router.add_link(name, kind, owner, tlog=tlog, out=out)
        self._external[rl] = link
        return rl

    def remove_core(self, core) -> None:
        links = self._core_links.pop(id(core), {})
        for link in links.values():
            self._cores.pop(link, None)
        self._order = [o for o in self._order if o[0] is not core]

    def remove_link(self, name: str) -> None:
        """Detach the outside link ``name`` (it stays in the router, carrying nothing more)."""
        for rl in [rl for rl in self._external if self.router.name_of(rl) == name]:
            del self._external[rl]

    def step(self, now_s: float) -> None:
        self.read(now_s)
        self.deliver(now_s)
        self.poll(now_s)

    def read(self, now_s: float) -> None:
        """What the outside links received, into the router."""
        for link, ext in self._external.items():
            for data in ext.recv_all():
                self.router.receive(link, data, now_s, datagram=ext.datagram)

    def deliver(self, now_s: float) -> None:
        """What the router lets through by ``now_s``, to its cores and outside links."""
        out: dict[int, list[bytes]] = {}
        for link, raw in self.router.poll(now_s):
            att = self._cores.get(link)
            if att is not None:
                att.core.receive(att.core_link, raw, now_s)
            elif link in self._external:
                out.setdefault(link, []).append(raw)
        for link, frames in out.items():
            self._external[link].send(frames)

    def poll(self, now_s: float) -> None:
        """Every core's frames, to the router (on the core's link each frame names)."""
        receive = self.router.receive
        for core, links, default in self._order:
            for out in core.poll(now_s):
                receive(links.get(out.link, default), out.data, now_s)

    def close(self) -> None:
        for ext in self._external.values():
            ext.close()
        self.router.close()
