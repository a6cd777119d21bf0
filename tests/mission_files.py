"""Helpers of the mission tests: the corpus of other people's mission files, read without our
reader; what an autopilot holds, downloaded; one item sent by hand."""

import json
import math
from pathlib import Path

from disomp_mav.mavlink.mission import MissionItem
from disomp_mav.mavlink.mission_client import FENCE, MISSION, RALLY

CORPUS_DIR = Path(__file__).parent / "fixtures" / "missions"
CORPUS = sorted(p for p in CORPUS_DIR.iterdir() if p.name != "README.md")


def held_now(url) -> dict:
    """What the autopilot at ``url`` holds now, downloaded: {mission type: [MissionItem]}."""
    import time

    from disomp_mav.export.transfer import download_jobs
    from disomp_mav.mavlink.links import open_link
    from disomp_mav.mavlink.mission_client import MissionClient
    from sim_bridge.cli.upload import run_client

    client = MissionClient()
    client.start([])
    jobs = download_jobs()
    link = open_link(url)
    try:
        run_client(client, link, 15.0, until=lambda: client.ready)
        client.start(jobs, time.monotonic())
        run_client(client, link, 60.0)
    finally:
        link.close()
    assert all(j.done and not j.error for j in jobs), [j.error for j in jobs]
    return {j.mission_type: j.received for j in jobs}


def file_says(path) -> dict:
    """The file read without the project's reader: {mission type: [(command, frame, p1..p4, lat, lon, alt)]}
    by pymavlink's loaders (WPL, MAVProxy's fence list) or straight from the JSON (.plan, .mission)."""
    from pymavlink import mavwp

    text = path.read_text(encoding="utf-8-sig")
    out = {MISSION: [], FENCE: [], RALLY: []}
    if text.lstrip().startswith("QGC WPL"):
        wp = mavwp.MAVWPLoader()
        wp.load(str(path))
        rows = [wp.wp(k) for k in range(wp.count())]
        if rows and rows[0].seq == 0 and rows[0].command == 16:
            rows = rows[1:]  # home
        out[MISSION] = [(r.command, r.frame, r.param1, r.param2, r.param3, r.param4, r.x, r.y, r.z) for r in rows]
    elif text.lstrip().startswith("{"):
        doc = json.loads(text)
        simple = []
        for raw in doc.get("mission", doc).get("items", []):
            simple += raw["TransectStyleComplexItem"]["Items"] if raw.get("type") == "ComplexItem" else [raw]
        for raw in simple:
            params = ([raw.get(f"param{n}") for n in range(1, 5)] + raw["coordinate"] if "param1" in raw else
                      raw["params"] + raw["coordinate"] if "coordinate" in raw else raw["params"])
            params = [math.nan if v is None else float(v) for v in params]
            out[MISSION].append((raw["command"], raw["frame"], *params))
        fence = doc.get("geoFence", {})
        polygons = fence.get("polygons", []) + ([{"polygon": fence["polygon"]}] if fence.get("polygon") else [])
        for poly in polygons:
            cmd = 5001 if poly.get("inclusion", True) else 5002
            out[FENCE] += [(cmd, 0, float(len(poly["polygon"])), 0, 0, 0, lat, lon, 0.0) for lat, lon in poly["polygon"]]
        for c in fence.get("circles", []):
            out[FENCE].append((5003 if c["inclusion"] else 5004, 0, c["circle"]["radius"], 0, 0, 0, *c["circle"]["center"], 0.0))
        for pt in doc.get("rallyPoints", {}).get("points", []):
            frame, pt = (pt["frame"], pt["coordinate"]) if isinstance(pt, dict) else (3, pt)
            out[RALLY].append((5100, frame, 0, 0, 0, 0, *pt))
    else:  # MAVProxy's fence list: the return point, then the polygon closed by its first vertex
        fl = mavwp.MAVFenceLoader()
        fl.load(str(path))
        pts = [(p.lat, p.lng) for p in fl.points]
        vertices = pts[1:-1] if pts[-1] == pts[1] else pts[1:]
        out[FENCE] = [(5000, 0, 0, 0, 0, 0, *pts[0], 0.0)] + [(5001, 0, float(len(vertices)), 0, 0, 0, lat, lon, 0.0)
                                                             for lat, lon in vertices]
    return out


def send_one(link, item: MissionItem, timeout_s: float = 5.0, home: bool = True):
    """Upload ``item`` to the autopilot ``link`` heard (its target) by the mission protocol,
    after a home item when ``home`` (ArduPilot's
    item 0): (the MAV_MISSION_RESULT, the item as downloaded back, as [frame, command, param1 ..
    param4, x, y, z], or None when refused)."""
    import time

    first = 1 if home else 0
    link.mav.mission_count_send(link.target_system, link.target_component, first + 1, 0)
    end, result = time.monotonic() + timeout_s, None
    while result is None and time.monotonic() < end:
        m = link.recv_match(type=["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], blocking=True, timeout=1)
        if m is None:  # not asked yet (an autopilot still starting): the count again, as a client would
            link.mav.mission_count_send(link.target_system, link.target_component, first + 1, 0)
            continue
        if m.get_type() == "MISSION_ACK":
            result = m.type
        elif m.seq < first:
            link.mav.mission_item_int_send(link.target_system, link.target_component, 0, 0, 16, 0, 1, 0, 0, 0, 0, -352500000, 1492500000, 584, 0)
        else:
            link.mav.mission_item_int_send(link.target_system, link.target_component, first, item.frame, item.command, 0, 1, item.param1, item.param2,
                                           item.param3, item.param4, item.x, item.y, item.z, 0)
    assert result is not None, f"no MISSION_ACK for command {item.command} within {timeout_s} s"
    if result != 0:
        return result, None
    if not home:
        time.sleep(0.2)  # PX4 can answer a download sent at once after its ACK with the list it held before
    tgt = (link.target_system, link.target_component)
    count = _ask(link, lambda: link.mav.mission_request_list_send(*tgt, 0), "MISSION_COUNT", end)
    assert count is not None and count.count == first + 1, (item, count)
    back = _ask(link, lambda: link.mav.mission_request_int_send(*tgt, first, 0), "MISSION_ITEM_INT", end)
    link.mav.mission_ack_send(*tgt, 0, 0)
    assert back is not None, item
    return result, [back.frame, back.command, back.param1, back.param2, back.param3, back.param4, back.x, back.y, back.z]


def _ask(link, send, answer: str, end: float):
    """``send()`` once a second until ``answer`` comes (a busy link drops some) or ``end``."""
    import time

    while time.monotonic() < end + 5.0:
        send()
        m = link.recv_match(type=answer, blocking=True, timeout=1)
        if m is not None:
            return m
    return None
