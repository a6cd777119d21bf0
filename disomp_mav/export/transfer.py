"""Missions (the files' model, :mod:`.mission`) to and from the items the mission protocol
carries (:mod:`disomp_mav.mavlink.mission_client`), and the verification of an upload.

An upload to ArduPilot sends home as item 0 (ArduPilot overwrites it with its own) and the
items from 1, as MAVProxy's ``wp load`` does; to PX4 the items from 0. Fence and rally lists
start at 0 on both. Verification downloads what was uploaded and compares item by item in
the form the autopilot stores (``as_stored``): only then is an upload reported as done.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..mavlink.mission_client import ARDUPILOT, FENCE, MISSION, RALLY, Job, MissionClient, MissionItem, same_item
from .mission import CMD, FRAME, Item, Mission

__all__ = ["raw_items", "mission_from_raw", "upload_jobs", "download_jobs", "Verdict", "verify"]


def _raw(seq: int, it: Item, current: int = 0) -> MissionItem:
    scaled = it.frame != FRAME.MISSION
    x = int(round(it.lat_deg * 1e7)) if scaled else int(it.lat_deg)
    y = int(round(it.lon_deg * 1e7)) if scaled else int(it.lon_deg)
    return MissionItem(seq, it.frame, it.command, current, int(it.autocontinue), it.param1, it.param2, it.param3, it.param4,
                   x, y, it.alt_m, it.mission_type)


def raw_items(mission: Mission, autopilot: int) -> dict[int, list[MissionItem]]:
    """Each mission type's items as uploaded to ``autopilot``."""
    items = []
    if autopilot == ARDUPILOT:
        lat, lon, alt = mission.home or (0.0, 0.0, 0.0)
        items.append(_raw(0, Item(CMD.WAYPOINT, FRAME.GLOBAL, lat_deg=lat, lon_deg=lon, alt_m=alt)))
    first = len(items)  # 1 after ArduPilot's home, else 0 (the first item is then the current one)
    items += [_raw(first + k, it, current=int(first == 0 and k == 0)) for k, it in enumerate(mission.items)]
    return {MISSION: items,
            FENCE: [_raw(k, it) for k, it in enumerate(mission.fence)],
            RALLY: [_raw(k, it) for k, it in enumerate(mission.rally)]}


def _item(r: MissionItem, mission_type: int) -> Item:
    scaled = r.frame != FRAME.MISSION
    return Item(r.command, r.frame, r.param1, r.param2, r.param3, r.param4, r.x / 1e7 if scaled else float(r.x),
                r.y / 1e7 if scaled else float(r.y), r.z, bool(r.autocontinue), mission_type)


def mission_from_raw(lists: dict[int, list[MissionItem]], autopilot: int) -> Mission:
    """A downloaded mission, fence and rally as a Mission (ArduPilot's item 0 as its home)."""
    items = list(lists.get(MISSION, []))
    home = None
    if autopilot == ARDUPILOT and items and items[0].seq == 0:
        h = items.pop(0)
        home = (h.x / 1e7, h.y / 1e7, h.z)
    return Mission(home, [_item(r, MISSION) for r in items], [_item(r, FENCE) for r in lists.get(FENCE, [])],
                   [_item(r, RALLY) for r in lists.get(RALLY, [])], "ardupilot" if autopilot == ARDUPILOT else "px4")


def upload_jobs(lists: dict[int, list[MissionItem]], types: tuple[int, ...], empty_first: bool = False) -> list[Job]:
    """Upload then download each of ``types``: the download is the verification. With
    ``empty_first`` an empty mission goes before the mission: PX4 checks a mission (its
    MIS_TKO_LAND_REQ, MIS_DIST_1WP, the fence) only when its items differ from those it holds
    (their CRC, its mission_id), so the mission it holds, uploaded again after a parameter change,
    would not be checked again; after an empty one it is."""
    jobs = []
    for t in types:
        if empty_first and t == MISSION:
            jobs.append(Job("upload", t, [], clearing=True))
        jobs += [Job("upload", t, lists[t]), Job("download", t)]
    return jobs


def download_jobs(types: tuple[int, ...] = (MISSION, FENCE, RALLY)) -> list[Job]:
    return [Job("download", t) for t in types]


@dataclass(frozen=True)
class Verdict:
    ok: bool
    text: str          # one line: what was verified, or what failed and where


_NAMES = {MISSION: "mission", FENCE: "fence", RALLY: "rally"}


def verify(client: MissionClient) -> Verdict:
    """The outcome of :func:`upload_jobs` run by ``client``: verified, or what went wrong."""
    if client.error is not None:
        return Verdict(False, client.error)
    failed = next((j for j in client.jobs if j.error), None)
    if failed is not None:
        return Verdict(False, failed.error)
    if not client.done:
        return Verdict(False, "the transfer did not finish")
    said = []
    jobs = [j for j in client.jobs if not j.clearing]
    for up, down in zip(jobs[::2], jobs[1::2]):
        name = _NAMES[up.mission_type]
        skip = 1 if up.mission_type == MISSION and client.autopilot == ARDUPILOT else 0  # its own home
        if len(down.received) != len(up.items):
            return Verdict(False, f"{name}: the autopilot holds {len(down.received)} items after uploading "
                                  f"{len(up.items)}: not the uploaded {name}")
        for sent, got in list(zip(up.items, down.received))[skip:]:
            diff = same_item(sent, got, client.autopilot)
            if diff is not None:
                field = diff.split()[0]
                route = field in ("seq", "frame", "command", "x", "y", "z", "mission_type")
                usable = ("its copy is not the mission sent: do not fly it" if route else
                          "its copy flies the same positions, but that parameter differs: check it before flying")
                return Verdict(False, f"{name} item {sent.seq} (command {sent.command}): the autopilot holds {diff}; "
                                      f"{usable}")
        said.append(f"{len(up.items) - skip} {name} items")
    return Verdict(True, "verified: " + ", ".join(said) + " read back as sent")
