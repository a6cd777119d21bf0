"""``disomp upload`` and ``disomp download``: missions, fences and rally points to and from
any MAVLink autopilot over the mission protocol, an upload verified by reading it back."""

from __future__ import annotations

import math
import time
from pathlib import Path

from .common import URL_HELP, UserError, positive_float, sysid, url


def _add_link_args(p) -> None:
    p.add_argument("--connect", type=url, required=True, help=f"the autopilot: {URL_HELP}")
    p.add_argument("--sysid", type=sysid, default=None, help="the autopilot's system id (default: the first one heard)")
    p.add_argument("--gcs-sysid", type=sysid, default=255, help="our system id (ArduPilot's MAV_GCS_SYSID, default 255)")
    p.add_argument("--timeout-s", type=positive_float, default=60.0, help="give up after this long")


def add_parser(sub) -> None:
    p = sub.add_parser("upload", help="upload a WPL or .plan file (mission, fence, rally) and verify it by reading it back")
    p.add_argument("file", metavar="FILE", help="QGC WPL 110 (.waypoints, .txt) or QGroundControl .plan")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--atomic", dest="keep_partial", action="store_false", default=False,
                   help="an upload the autopilot refuses midway is cleared, so it never flies half of it (the default)")
    g.add_argument("--keep-partial", dest="keep_partial", action="store_true",
                   help="leave the items the autopilot took before it refused one")
    _add_link_args(p)
    p.set_defaults(func=main_upload)
    p = sub.add_parser("download", help="write what an autopilot holds (mission, fence, rally) as WPL or .plan")
    p.add_argument("--out", required=True, metavar="FILE", help="FILE.plan for QGroundControl JSON, anything else for WPL")
    _add_link_args(p)
    p.set_defaults(func=main_download)


def run_client(client, link, timeout_s: float, until=None, tick_s: float = 0.01) -> None:
    """Drive a MissionClient over a link until ``until()`` (default: it is done) or
    ``timeout_s`` has passed."""
    until = until or (lambda: client.done)
    t0 = time.monotonic()
    while not until() and time.monotonic() - t0 < timeout_s:
        now = time.monotonic()
        for data in link.recv_all():
            client.receive("mavlink", data, now, datagram=link.datagram)
        out = [o.data for o in client.poll(now)]
        if out:
            link.send(out)
        time.sleep(tick_s)


def _connected(args):
    """A MissionClient that has heard its autopilot, and the link; or a one-line error."""
    from disomp_mav.mavlink.links import open_link
    from disomp_mav.mavlink.mission_client import MissionClient

    client = MissionClient(target_sysid=args.sysid, sysid=args.gcs_sysid,
                           heartbeat_timeout_s=min(10.0, args.timeout_s))
    link = open_link(args.connect)

    def refused():  # nothing listens there: said at once, not after the heartbeat wait
        return getattr(link, "last_error", None) == "connection refused"

    run_client(client, link, client.heartbeat_timeout_s + 1.0,
               until=lambda: client.ready or client.error is not None or refused())
    if not client.ready:
        link.close()
        if refused():
            raise UserError(f"{args.connect}: connection refused (no autopilot listens there)")
        who = "an autopilot" if args.sysid is None else f"sysid {args.sysid}"
        raise UserError(f"no HEARTBEAT from {who} on {args.connect} within {client.heartbeat_timeout_s:g} s")
    return client, link


def main_upload(args) -> int:
    from disomp_mav.export.mission import MissionFileError, read_mission
    from disomp_mav.export.transfer import raw_items, upload_jobs, verify
    from disomp_mav.mavlink.mission_client import FENCE, MISSION, RALLY

    try:
        mission = read_mission(args.file)
    except MissionFileError as exc:
        raise UserError(str(exc)) from None
    types = {"plan": (MISSION, FENCE, RALLY), "fence": (FENCE,), "rally": (RALLY,)}.get(mission.source, (MISSION,))
    from disomp_mav.mavlink.mission_client import PX4

    client, link = _connected(args)  # its heartbeat says which autopilot it is, and so the items
    px4 = None
    try:
        lists = raw_items(mission, client.autopilot)
        client.start(upload_jobs(lists, types, empty_first=client.autopilot == PX4 and MISSION in types
                                 and _px4_holds(client, link, lists[MISSION], args.timeout_s)), time.monotonic())
        run_client(client, link, args.timeout_s)
        if client.autopilot == PX4 and MISSION in types:
            px4 = _px4_readings(link, client.target, args.gcs_sysid)
    finally:
        link.close()
    for line in client.log:
        print(f"upload: {line}")
    verdict = verify(client)
    refused = next((j for j in client.jobs if j.refused_seq is not None), None)
    if refused is not None:
        raise UserError(f"{args.file}: {verdict.text}; " + _after_refusal(args, client, refused))
    if not verdict.ok:
        raise UserError(f"{args.file}: {verdict.text}; the upload is not done")
    print(f"upload: {args.file} -> sysid {client.target}: {verdict.text}")
    for line in _px4_mission_unstartable(px4, mission.items) if px4 is not None else []:
        print(f"upload: warning: {line}")
    return 0


def _px4_holds(client, link, items, timeout_s: float) -> bool:
    """Whether PX4 holds ``items`` already, as it stores them (its mission read first). PX4
    checks a mission only when its items differ from those it holds, so such a mission goes
    after an empty one to be checked again (a parameter its check reads may have changed); any
    other is sent as it is, and a refusal midway leaves PX4 its earlier mission."""
    from disomp_mav.mavlink.mission_client import MISSION, Job, same_item

    client.start([Job("download", MISSION)], time.monotonic())
    run_client(client, link, timeout_s)
    (job,) = client.jobs
    held = job.received if job.done and job.error is None else None
    return held is not None and len(held) == len(items) and all(
        same_item(sent, got, client.autopilot) is None for sent, got in zip(items, held))


_NOT_STARTED = "it will not start this mission in AUTO.MISSION (\"Switching to Mission is currently not available\")"
_POSITION_ITEMS = {16, 17, 18, 19, 21, 22, 31}   # NAV_ commands with a position PX4 flies to


def _px4_mission_unstartable(px4: dict, items) -> list[str]:
    """Why PX4 will refuse AUTO.MISSION for the mission it was just given, from the parameters
    its feasibility check reads (MIS_TKO_LAND_REQ; MIS_DIST_1WP against where the aircraft is):
    one line each, with what to do."""
    from disomp_mav.geodesy import LocalFrame

    said = []
    unheard = [name for name in _PX4_CHECKED if name not in px4]
    if unheard:
        said.append(f"PX4 did not answer for {' and '.join(unheard)} in {_PX4_READ_S:g} s: whether it will start this "
                    f"mission in AUTO.MISSION is not checked against {'them' if len(unheard) > 1 else 'it'}")
    requirement = px4.get("MIS_TKO_LAND_REQ")
    unmet = _takeoff_landing_unmet(None if requirement is None else int(requirement), {it.command for it in items})
    if unmet:
        said.append(f"PX4's MIS_TKO_LAND_REQ is {int(requirement)} ({unmet}): {_NOT_STARTED}; add the item, or set "
                    f"MIS_TKO_LAND_REQ 0 and upload it again")
    limit, here = px4.get("MIS_DIST_1WP"), px4.get("position")
    first = next((it for it in items if it.command in _POSITION_ITEMS), None)
    if limit is not None and limit > 0 and here is not None and first is not None:
        away = math.hypot(*LocalFrame(*here).to_local(first.lat_deg, first.lon_deg))
        if away > limit:
            said.append(f"PX4's MIS_DIST_1WP is {limit:g} m and the aircraft is {away:.0f} m from the mission's first "
                        f"waypoint: {_NOT_STARTED}; upload it again from nearer, or set MIS_DIST_1WP 0 (no limit) and "
                        f"upload it again")
    elif limit is not None and limit > 0 and first is not None:
        why = "it denied a request for GLOBAL_POSITION_INT" if "position" in px4 else f"none in {_PX4_READ_S:g} s"
        said.append(f"PX4 sent no position ({why}): whether the aircraft is "
                    f"within MIS_DIST_1WP {limit:g} m of the mission's first waypoint, as PX4 requires to start it, is not checked")
    return said


_TAKEOFFS, _LANDINGS = {22, 84}, {21, 85, 189}   # NAV_(VTOL_)TAKEOFF; NAV_(VTOL_)LAND, DO_LAND_START
_REQUIRES = {1: "a take-off item required", 2: "a landing item required", 3: "a take-off and a landing required",
             4: "a take-off and a landing, or neither"}


def _takeoff_landing_unmet(requirement: int | None, commands: set[int]) -> str | None:
    """What PX4's MIS_TKO_LAND_REQ asks of a mission that it lacks (None: nothing)."""
    takeoff, landing = bool(commands & _TAKEOFFS), bool(commands & _LANDINGS)
    unmet = {1: not takeoff, 2: not landing, 3: not (takeoff and landing), 4: takeoff != landing}.get(requirement, False)
    return _REQUIRES[requirement] if unmet else None


_PX4_CHECKED = {"MIS_TKO_LAND_REQ": "int", "MIS_DIST_1WP": "float"}
_PX4_READ_S = 10.0   # asked again every 0.5 s: PX4 answers at once when its loop keeps up, later on a loaded machine


def _px4_readings(link, target: int, sysid: int, timeout_s: float = _PX4_READ_S) -> dict:
    """What PX4's mission check reads: the parameters of ``_PX4_CHECKED`` (an INT32's PARAM_VALUE
    carries the integer's bytes in the float) and the aircraft's position (its
    GLOBAL_POSITION_INT, as lat, lon degrees; None when PX4 refuses to send it). Each is absent
    when not heard in ``timeout_s``."""
    import struct

    from disomp_mav import dialect
    from disomp_mav.mavlink.framing import Framer, pack

    D = dialect.load()
    mav, rx, framer = D.MAVLink(None, srcSystem=sysid, srcComponent=190), D.MAVLink(None), Framer()
    got: dict = {}
    t_end, next_ask = time.monotonic() + timeout_s, 0.0
    while time.monotonic() < t_end and len(got) < len(_PX4_CHECKED) + 1:
        if time.monotonic() >= next_ask:
            next_ask = time.monotonic() + 0.5
            asks = [pack(mav.param_request_read_encode(target, 1, name.encode(), -1), mav)
                    for name in _PX4_CHECKED if name not in got]
            if "position" not in got:  # its stream may be off: asked for once more (MAV_CMD_REQUEST_MESSAGE)
                asks.append(pack(mav.command_long_encode(target, 1, D.MAV_CMD_REQUEST_MESSAGE, 0, 33, 0, 0, 0, 0, 0, 0), mav))
            link.send(asks)
        for data in link.recv_all():
            for fr in framer.feed(data, datagram=link.datagram):
                if fr.sysid != target or fr.msgid not in (22, 33, 77):
                    continue
                try:
                    msg = rx.decode(bytearray(fr.raw))
                except D.MAVError:
                    continue
                if fr.msgid == 77:  # COMMAND_ACK: a position asked for and refused (its stream off) is not waited for
                    if msg.command == D.MAV_CMD_REQUEST_MESSAGE and msg.result not in (D.MAV_RESULT_ACCEPTED, D.MAV_RESULT_IN_PROGRESS):
                        got.setdefault("position", None)
                    continue
                if fr.msgid == 33:
                    if abs(msg.lat) <= 900_000_000 and abs(msg.lon) <= 1_800_000_000 and (msg.lat or msg.lon):
                        got["position"] = (msg.lat / 1e7, msg.lon / 1e7)
                    continue
                name = msg.param_id.rstrip("\0")
                if name not in _PX4_CHECKED or not math.isfinite(msg.param_value):
                    continue
                if _PX4_CHECKED[name] == "int" and msg.param_type in (D.MAV_PARAM_TYPE_INT32, D.MAV_PARAM_TYPE_UINT32):
                    got[name] = struct.unpack("<i", struct.pack("<f", msg.param_value))[0]
                else:
                    got[name] = float(msg.param_value)
        time.sleep(0.01)
    return got


def _after_refusal(args, client, job) -> str:
    """What the autopilot holds of a list it refused midway (ArduPilot keeps the items it took
    over its earlier list; PX4 keeps its earlier list whole), and, unless --keep-partial, a mixed
    list cleared: said in words for the one-line error."""
    from disomp_mav.mavlink.links import open_link
    from disomp_mav.mavlink.mission_client import ARDUPILOT, MISSION, PX4, Job, MissionClient, same_item

    kind = {0: "mission", 1: "fence", 2: "rally"}[job.mission_type]
    home = 1 if job.mission_type == MISSION and client.autopilot == ARDUPILOT else 0
    sent = len(job.items) - home
    check = MissionClient(target_sysid=client.target, sysid=args.gcs_sysid)
    jobs = [Job("download", job.mission_type)]
    if not args.keep_partial and client.autopilot != PX4:  # PX4 takes a list only whole: nothing to clear
        jobs += [Job("upload", job.mission_type, []), Job("download", job.mission_type)]
    check.start(jobs)
    link = open_link(args.connect)
    try:
        run_client(check, link, min(args.timeout_s, 30.0))
    finally:
        link.close()
    if not jobs[0].done or jobs[0].error:
        return f"what the autopilot holds of the {kind} now is not known: the upload is not done"
    got = jobs[0].received[home:]
    held = len(got)
    ours = 0  # how many of the held items, from the first, are this upload's
    for s_it, g_it in zip(job.items[home:], got):
        if same_item(s_it, g_it, client.autopilot) is not None:
            break
        ours += 1
    # ArduPilot writes items as they arrive over its earlier list: past them it may hold that list's items
    what = (f"{held} {kind} item{'' if held == 1 else 's'}: "
            + (f"none of the {sent} sent" if ours == 0 else f"the first {ours} of the {sent} sent")) + (
        f", then {held - ours} of its earlier {kind}" if held > ours else "")
    if held == 0:
        return f"it holds no {kind} items now, none of the {sent} sent: the upload is not done"
    if client.autopilot == PX4:  # its earlier list stands as it was (measured on PX4 1.15 SITL)
        return f"it keeps its earlier {kind} of {held} item{'' if held == 1 else 's'}, unchanged: the upload is not done"
    if args.keep_partial:
        return f"the autopilot holds {what} (--keep-partial): the upload is not done"
    if all(j.done and not j.error for j in jobs) and len(jobs[2].received) <= home:  # ArduPilot: 0 items, not even home
        return (f"it held {what}: cleared, so that none of it is flown (--keep-partial keeps them); "
                f"the upload is not done")
    why = next((j.error for j in jobs if j.error), None) or "it still holds items"
    return f"it held {held} of the {sent} {kind} items sent and could not be cleared ({why}): the upload is not done"


def main_download(args) -> int:
    from disomp_mav.export.mission import write_plan, write_wpl
    from disomp_mav.export.transfer import download_jobs, mission_from_raw

    client, link = _connected(args)
    try:
        client.start(download_jobs(), time.monotonic())
        run_client(client, link, args.timeout_s)
    finally:
        link.close()
    failed = next((j for j in client.jobs if j.error), None) or (None if client.done else "the download did not finish")
    if failed is not None:
        raise UserError(f"--connect {args.connect}: {getattr(failed, 'error', failed)}")
    lists = {j.mission_type: j.received for j in client.jobs}
    mission = mission_from_raw(lists, client.autopilot)
    out = Path(args.out)
    (write_plan if out.suffix.lower() == ".plan" else write_wpl)(mission, out)
    print(f"download: sysid {client.target}: {len(mission.items)} mission items, {len(mission.fence)} fence items, "
          f"{len(mission.rally)} rally points -> {out}"
          + ("" if out.suffix.lower() == ".plan" or not (mission.fence or mission.rally)
             else " (WPL holds the mission only: use .plan to keep the fence and rally points)"))
    return 0
