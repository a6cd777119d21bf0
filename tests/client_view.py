"""What one client sees of an ArduPlane-like vehicle, as a flat dict of observations.

The differential tests run :func:`view` against the real ArduPlane SITL and against
``disomp vehicle``, each flying in LOITER, and compare the two dicts key by key. A key names
what was looked at (``stream.ATTITUDE``, ``param.WP_RADIUS.type``, ``command.MISSION_START
range.LOITER``, ``mission.count after clear``, ...); its value is what the client got, in a
form two vehicles can agree on (a rate in Hz of vehicle time, a result's name, a list of
answers). :func:`differences` says which keys differ; ``docs/arduplane.md`` lists the ones
that are meant to.

Run by hand against any vehicle flying in LOITER near its home: ``python tests/client_view.py
udpin:127.0.0.1:14550 SPEEDUP LAT,LON,ALT [PARAM,...]`` prints the dict as JSON.
"""

from __future__ import annotations

import json
import math
import os
import re
import sys
import time
from dataclasses import dataclass, field

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as M

GCS = (255, 190)
GUIDED, LOITER, AUTO, RTL = 15, 12, 10, 11
MODE_NAMES = {GUIDED: "GUIDED", LOITER: "LOITER", AUTO: "AUTO", RTL: "RTL"}
_PARAM_TYPES = {getattr(M, n): n[len("MAV_PARAM_TYPE_"):] for n in dir(M) if n.startswith("MAV_PARAM_TYPE_")
                and n != "MAV_PARAM_TYPE_ENUM_END"}
_RESULTS = {v.name[len("MAV_RESULT_"):]: k for k, v in M.enums["MAV_RESULT"].items()}
_MISSION_RESULTS = {k: v.name[len("MAV_MISSION_"):] for k, v in M.enums["MAV_MISSION_RESULT"].items()}
# streamed messages a ground station uses; the rest are compared as present or absent
_RATE_COMPARED = ("ATTITUDE", "GLOBAL_POSITION_INT", "VFR_HUD", "SYS_STATUS", "GPS_RAW_INT", "HEARTBEAT",
                  "MISSION_CURRENT", "NAV_CONTROLLER_OUTPUT", "BATTERY_STATUS", "SYSTEM_TIME")


# what a vehicle sends as answers or events, not as streams
_ANSWERS = frozenset(("PARAM_VALUE", "STATUSTEXT", "COMMAND_ACK", "MISSION_ACK", "MISSION_COUNT", "MISSION_ITEM_INT",
                      "HOME_POSITION", "AUTOPILOT_VERSION", "MISSION_ITEM_REACHED", "PARAM_ERROR"))


def result_name(code: int) -> str:
    return M.enums["MAV_RESULT"][code].name[len("MAV_RESULT_"):] if code in M.enums["MAV_RESULT"] else str(code)


@dataclass
class Client:
    """A pymavlink ground station (sysid 255, compid 190) on ``url``; every message it hears
    is kept in ``heard`` with the wall time, so one wait serves several questions."""

    url: str
    speedup: float
    target: int = 0
    heard: list = field(default_factory=list)

    def __post_init__(self):
        self.m = mavutil.mavlink_connection(self.url, source_system=GCS[0], source_component=GCS[1],
                                            dialect="ardupilotmega")
        hb = self.m.wait_heartbeat(timeout=30)
        if hb is None:
            raise RuntimeError(f"no heartbeat on {self.url}")
        self.target = hb.get_srcSystem()
        self.mav = self.m.mav

    def wall(self, vehicle_s: float) -> float:
        return vehicle_s / self.speedup

    def pump(self, wall_s: float, until=None):
        """Messages for ``wall_s`` (or until ``until(msg)`` is true); returns the new ones."""
        new = []
        end = time.monotonic() + wall_s
        while time.monotonic() < end:
            msg = self.m.recv_match(blocking=True, timeout=min(0.05, max(end - time.monotonic(), 0.001)))
            if msg is None or msg.get_type() == "BAD_DATA" or msg.get_srcSystem() != self.target:
                continue
            self.heard.append((time.monotonic(), msg))
            new.append(msg)
            if until is not None and until(msg):
                break
        return new

    def ask(self, send, want, wall_s: float = 1.5):
        """Send (a callable), then the first message ``want(msg)`` accepts, or None."""
        send()
        got = self.pump(wall_s, until=want)
        return got[-1] if got and want(got[-1]) else None

    def texts(self, msgs) -> list[str]:
        return [m.text for m in msgs if m.get_type() == "STATUSTEXT"]

    def command_long(self, command, *p, wall_s=1.5):
        p = list(p) + [0.0] * (7 - len(p))
        ack = self.ask(lambda: self.mav.command_long_send(self.target, 1, command, 0, *p),
                       lambda m: m.get_type() == "COMMAND_ACK" and m.command == command, wall_s)
        return "no answer" if ack is None else result_name(ack.result)

    def command_int(self, command, frame, p, x, y, z, wall_s=1.5):
        ack = self.ask(lambda: self.mav.command_int_send(self.target, 1, frame, command, 0, 0, *p, x, y, z),
                       lambda m: m.get_type() == "COMMAND_ACK" and m.command == command, wall_s)
        return "no answer" if ack is None else result_name(ack.result)

    def mode(self, custom: int) -> str:
        return self.command_long(M.MAV_CMD_DO_SET_MODE, 1, custom)

    def current_mode(self) -> int | None:
        hb = self.ask(lambda: None, lambda m: m.get_type() == "HEARTBEAT", self.wall(3) + 1)
        return None if hb is None else hb.custom_mode


def _rate_bucket(hz: float) -> str:
    """A rate as a client tells them apart: off, below 1, about 1, 2, 3-5, 6-15, above."""
    for top, name in ((0.0, "0"), (0.7, "<1"), (1.5, "1"), (2.5, "2"), (5.5, "3-5"), (15.5, "6-15")):
        if hz <= top:
            return name
    return ">15"


def streams(c: Client, vehicle_s: float = 20.0) -> dict:
    """Rates of what a fresh client gets before asking for anything, in vehicle time."""
    start = len(c.heard)
    c.pump(c.wall(vehicle_s))
    msgs = [m for _, m in c.heard[start:]]
    boots = [m.time_boot_ms for m in msgs if m.get_type() == "ATTITUDE"]
    span = (boots[-1] - boots[0]) / 1000.0 if len(boots) > 1 else vehicle_s
    counts: dict[str, int] = {}
    for m in msgs:
        if m.get_type() in _ANSWERS:
            continue
        counts[m.get_type()] = counts.get(m.get_type(), 0) + 1
    out = {}
    for name, n in counts.items():
        hz = n / span if span > 0 else 0.0
        out[f"stream.{name}"] = _rate_bucket(hz) if name in _RATE_COMPARED else "streamed"
    return out


def heartbeat(c: Client) -> dict:
    hb = c.ask(lambda: None, lambda m: m.get_type() == "HEARTBEAT", c.wall(3) + 1)
    return {"heartbeat.type": hb.type, "heartbeat.autopilot": hb.autopilot, "heartbeat.base_mode": hb.base_mode,
            "heartbeat.custom_mode": MODE_NAMES.get(hb.custom_mode, hb.custom_mode),
            "heartbeat.system_status": hb.system_status, "heartbeat.mavlink_version": hb.mavlink_version}


def params(c: Client, names) -> dict:
    """Type and value of each of ``names``, each read by name (absent: type 'missing'). By name,
    not the whole list: ArduPlane's 1418 take long on a loaded machine, and the names are ours."""
    out = {}
    for n in names:
        m = None
        for _ in range(2):  # asked again once, as a ground station does
            m = c.ask(lambda: c.mav.param_request_read_send(c.target, 1, n.encode(), -1),
                      lambda m: m.get_type() in ("PARAM_VALUE", "PARAM_ERROR") and m.param_id == n, wall_s=2.0)
            if m is not None:
                break
        if m is not None and m.get_type() == "PARAM_VALUE":
            out[f"param.{n}.type"] = _PARAM_TYPES.get(m.param_type, str(m.param_type))
            out[f"param.{n}.value"] = round(m.param_value, 4)
        else:
            out[f"param.{n}.type"] = "missing" if m is not None else "no answer"
    return out


def _param_answer(c: Client, send, name: str | None = None, index: int | None = None, tries: int = 2) -> str:
    """The answer to a parameter request about ``name``, or the one at ``index``."""
    def want(m):
        if m.get_type() == "PARAM_ERROR":
            return name is None or m.param_id == name
        return m.get_type() == "PARAM_VALUE" and (m.param_id == name if name is not None else m.param_index == index)

    for _ in range(tries):  # asked again, as a ground station does
        m = c.ask(send, want, wall_s=2.0)
        if m is not None:
            break
    if m is None:
        return "no answer"
    if m.get_type() == "PARAM_ERROR":
        return "PARAM_ERROR " + M.enums["MAV_PARAM_ERROR"][m.error].name[len("MAV_PARAM_ERROR_"):]
    return f"PARAM_VALUE {m.param_id} {m.param_value:g} index {m.param_index}"


def param_answers(c: Client) -> dict:
    """Setting values out of range, a fraction into an integer, a NaN; reading past the end,
    an unknown name. Each value is put back after."""
    out = {}
    for name, value in (("ROLL_LIMIT_DEG", 200.0), ("WP_RADIUS", 100000.0), ("WP_RADIUS", -5.0), ("TRIM_THROTTLE", 300.0),
                        ("TRIM_THROTTLE", 55.6), ("AIRSPEED_MIN", 40.0), ("WP_RADIUS", float("nan"))):
        before = _param_answer(c, lambda: c.mav.param_request_read_send(c.target, 1, name.encode(), -1), name)
        out[f"param set.{name} {value:g}"] = _param_answer(
            c, lambda: c.mav.param_set_send(c.target, 1, name.encode(), value, M.MAV_PARAM_TYPE_REAL32), name)
        old = float(before.split()[2]) if before.startswith("PARAM_VALUE") else None
        if old is not None:
            _param_answer(c, lambda: c.mav.param_set_send(c.target, 1, name.encode(), old, M.MAV_PARAM_TYPE_REAL32), name)
    # Each try asks about another index or name: ArduPlane 4.8 now and then does not answer a
    # request it answered with PARAM_ERROR just before (measured; once, three tries in a row
    # went unanswered), a quirk not emulated.
    out["param read.index past the end"] = _first_answer(
        c, lambda k: (lambda: c.mav.param_request_read_send(c.target, 1, b"", 30000 + k), None, 30000 + k))
    tag = os.getpid() % 10000
    out["param read.unknown name"] = _first_answer(
        c, lambda k: (lambda: c.mav.param_request_read_send(c.target, 1, f"NO_SUCH_{tag}_{k}".encode(), -1),
                      f"NO_SUCH_{tag}_{k}", None))
    out["param set.unknown name"] = _first_answer(
        c, lambda k: (lambda: c.mav.param_set_send(c.target, 1, f"NO_SUCH_{tag}_S{k}".encode(), 1.0, M.MAV_PARAM_TYPE_REAL32),
                      f"NO_SUCH_{tag}_S{k}", None))
    return out


def _first_answer(c: Client, attempt, tries: int = 6) -> str:
    """The first answer over ``tries`` attempts, each ``attempt(k)`` -> (send, name, index)."""
    said = "no answer"
    for k in range(tries):
        send, name, index = attempt(k)
        said = _param_answer(c, send, name, index, tries=1)
        if said != "no answer":
            break
    return said


# ---------------------------------------------------------------- missions

def _mission_msgs(m) -> bool:
    return m.get_type() in ("MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK", "MISSION_COUNT", "MISSION_ITEM_INT",
                            "MISSION_ITEM")


def _item(c: Client, seq: int, lat: float, lon: float, alt: float, current: int = 0):
    c.mav.mission_item_int_send(c.target, 1, seq, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_NAV_WAYPOINT,
                                current, 1, 0, 0, 0, 0, int(lat * 1e7), int(lon * 1e7), alt, 0)


def upload(c: Client, points, home) -> tuple[list[str], list[str]]:
    """Upload home + ``points`` (lat, lon, rel alt); the answers in order, and the texts said."""
    answers, texts = [], []
    c.mav.mission_count_send(c.target, 1, len(points) + 1 if points is not None else 0, 0)
    deadline = time.monotonic() + 6
    while time.monotonic() < deadline:
        got = c.pump(0.5, until=_mission_msgs)
        texts += c.texts(got)
        m = got[-1] if got and _mission_msgs(got[-1]) else None
        if m is None:
            continue
        if m.get_type() == "MISSION_ACK":
            answers.append("ACK " + _MISSION_RESULTS.get(m.type, str(m.type)))
            break
        if m.get_type() in ("MISSION_REQUEST", "MISSION_REQUEST_INT"):
            answers.append(f"{m.get_type()} {m.seq}")
            if m.seq == 0:
                _item(c, 0, home[0], home[1], 0.0)
            else:
                _item(c, m.seq, *points[m.seq - 1])
    texts += c.texts(c.pump(0.3))
    return answers, texts


def download(c: Client) -> dict:
    """MISSION_COUNT, and every item's (seq, command, current flag)."""
    cnt = c.ask(lambda: c.mav.mission_request_list_send(c.target, 1, 0), lambda m: m.get_type() == "MISSION_COUNT")
    if cnt is None:
        return {"count": "no answer"}
    items = []
    for seq in range(cnt.count):
        it = c.ask(lambda: c.mav.mission_request_int_send(c.target, 1, seq, 0),
                   lambda m: m.get_type() in ("MISSION_ITEM_INT", "MISSION_ACK"))
        if it is None or it.get_type() == "MISSION_ACK":
            items.append("no item")
            break
        items.append((it.seq, it.command, it.current))
    c.mav.mission_ack_send(c.target, 1, 0, 0)
    return {"count": cnt.count, "items": items}


def missions(c: Client, home) -> dict:
    lat, lon = home[0], home[1]
    pts = [(lat + 0.004, lon, 120.0), (lat + 0.004, lon + 0.005, 120.0)]
    out = {}
    ack = c.ask(lambda: c.mav.mission_clear_all_send(c.target, 1, 0), lambda m: m.get_type() == "MISSION_ACK")
    out["mission.clear all"] = "no answer" if ack is None else _MISSION_RESULTS[ack.type]
    d = download(c)
    out["mission.count after clear"] = d["count"]
    a, t = upload(c, pts, home)
    out["mission.upload 2 answers"] = a
    out["mission.upload 2 texts"] = t
    d = download(c)
    out["mission.download count"] = d["count"]
    out["mission.download current flags"] = [x[2] for x in d.get("items", []) if isinstance(x, tuple)]
    cur = c.ask(lambda: None, lambda m: m.get_type() == "MISSION_CURRENT", c.wall(3) + 1)
    out["mission.MISSION_CURRENT after upload"] = None if cur is None else (cur.seq, cur.total, cur.mission_state)
    # an item after the upload ended
    ack = c.ask(lambda: _item(c, 1, lat, lon, 100.0), lambda m: m.get_type() == "MISSION_ACK")
    out["mission.item after the upload ended"] = "no answer" if ack is None else _MISSION_RESULTS[ack.type]
    ack = c.ask(lambda: c.mav.mission_count_send(c.target, 1, 60000, 0), lambda m: m.get_type() == "MISSION_ACK")
    out["mission.count beyond capacity"] = "no answer" if ack is None else _MISSION_RESULTS[ack.type]
    a, t = upload(c, [], home)  # count 1: home only
    out["mission.upload home only"] = a
    out["mission.count after home only"] = download(c)["count"]
    a, t = upload(c, None, home)  # count 0
    out["mission.upload 0 answers"] = a
    out["mission.upload 0 texts"] = t
    out["mission.count after 0 upload"] = download(c)["count"]
    cur = c.ask(lambda: None, lambda m: m.get_type() == "MISSION_CURRENT", c.wall(3) + 1)
    out["mission.MISSION_CURRENT after 0 upload"] = None if cur is None else (cur.seq, cur.total, cur.mission_state)
    out["command.DO_SET_MISSION_CURRENT no mission.LOITER"] = c.command_long(M.MAV_CMD_DO_SET_MISSION_CURRENT, 1)
    return out


# ---------------------------------------------------------------- commands

def commands(c: Client, home) -> dict:
    """Results of commands a ground station sends, in LOITER (each leaves the mode as it was)."""
    out = {}
    lat, lon = home[0], home[1]
    k = "command.{}.LOITER"
    cl = c.command_long
    out[k.format("REQUEST_MESSAGE HOME_POSITION")] = cl(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_HOME_POSITION)
    out[k.format("REQUEST_MESSAGE unknown id")] = cl(M.MAV_CMD_REQUEST_MESSAGE, 9999)
    out[k.format("REQUEST_AUTOPILOT_CAPABILITIES")] = cl(M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1)
    out[k.format("GET_MESSAGE_INTERVAL ATTITUDE")] = cl(M.MAV_CMD_GET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE)
    out[k.format("GET_MESSAGE_INTERVAL unknown id")] = cl(M.MAV_CMD_GET_MESSAGE_INTERVAL, 9999)
    out[k.format("SET_MESSAGE_INTERVAL unknown id")] = cl(M.MAV_CMD_SET_MESSAGE_INTERVAL, 9999, 100000)
    out[k.format("GET_HOME_POSITION")] = cl(M.MAV_CMD_GET_HOME_POSITION)
    out[k.format("COMPONENT_ARM_DISARM 2")] = cl(M.MAV_CMD_COMPONENT_ARM_DISARM, 2)
    out[k.format("COMPONENT_ARM_DISARM arm when armed")] = cl(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    out[k.format("DO_CHANGE_SPEED")] = cl(M.MAV_CMD_DO_CHANGE_SPEED, 0, 20, -1)
    out[k.format("MISSION_START range")] = cl(M.MAV_CMD_MISSION_START, 1, 2)
    out[k.format("DO_REPOSITION as COMMAND_LONG")] = cl(M.MAV_CMD_DO_REPOSITION, -1, 0, 0, 0, lat, lon, 100)
    out[k.format("DO_REPOSITION without change-mode flag")] = c.command_int(
        M.MAV_CMD_DO_REPOSITION, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, (-1, 0, 0, 0), int(lat * 1e7), int(lon * 1e7), 100)
    for name, dlat in (("2 km", 0.018), ("1000 km", 9.0)):
        out[k.format(f"DO_SET_HOME {name} away")] = c.command_int(
            M.MAV_CMD_DO_SET_HOME, M.MAV_FRAME_GLOBAL, (0, 0, 0, 0), int((lat + dlat) * 1e7), int(lon * 1e7), home[2])
    c.command_int(M.MAV_CMD_DO_SET_HOME, M.MAV_FRAME_GLOBAL, (0, 0, 0, 0), int(lat * 1e7), int(lon * 1e7), home[2])
    out[k.format("DO_SET_MODE no custom flag")] = cl(M.MAV_CMD_DO_SET_MODE, 0, LOITER)
    out[k.format("DO_SET_MODE no such mode")] = cl(M.MAV_CMD_DO_SET_MODE, 1, 99)
    out[k.format("PREFLIGHT_CALIBRATION")] = cl(M.MAV_CMD_PREFLIGHT_CALIBRATION, 0, 0, 1)
    out[k.format("NAV_TAKEOFF in the air")] = cl(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, float("nan"), float("nan"), float("nan"), 50)
    out[k.format("NAV_LOITER_UNLIM")] = cl(M.MAV_CMD_NAV_LOITER_UNLIM)
    out[k.format("unknown command 31999")] = cl(31999)
    out["command.DO_CHANGE_SPEED.GUIDED"] = (c.mode(GUIDED), cl(M.MAV_CMD_DO_CHANGE_SPEED, 0, 20, -1))[1]
    out["command.DO_CHANGE_SPEED -2.GUIDED"] = cl(M.MAV_CMD_DO_CHANGE_SPEED, 0, -2, -1)
    c.mode(LOITER)
    return out


# ---------------------------------------------------------------- flight

def _positions(c: Client, vehicle_s: float) -> list[tuple[float, float, float]]:
    return [(m.lat / 1e7, m.lon / 1e7, m.relative_alt / 1000.0) for m in c.pump(c.wall(vehicle_s))
            if m.get_type() == "GLOBAL_POSITION_INT"]


def flight(c: Client, home) -> dict:
    """Guided arrival and the loiter circle it then flies, with WP_LOITER_RAD set the same."""
    from disomp_mav.geodesy import LocalFrame

    out = {}
    c.mav.param_set_send(c.target, 1, b"WP_LOITER_RAD", 150.0, M.MAV_PARAM_TYPE_INT16)
    c.mav.request_data_stream_send(c.target, 1, M.MAV_DATA_STREAM_POSITION, 5, 1)
    c.pump(0.3)
    lat, lon = home[0] + 0.006, home[1]
    out["flight.DO_REPOSITION with change-mode flag"] = c.command_int(
        M.MAV_CMD_DO_REPOSITION, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, (-1, 1, 0, 0), int(lat * 1e7), int(lon * 1e7), 100)
    out["flight.mode after DO_REPOSITION"] = MODE_NAMES.get(c.current_mode(), "other")
    track = _positions(c, 150.0)
    frame = LocalFrame(lat, lon)
    radii = [math.hypot(*frame.to_local(la, lo)) for la, lo, _ in track[len(track) // 2:]]  # circling the point
    mean_r = sum(radii) / len(radii) if radii else float("nan")
    out["flight.loiter radius within 30% of WP_LOITER_RAD"] = bool(radii) and abs(mean_r - 150.0) < 45.0
    out["command.DO_REPOSITION without change-mode flag.GUIDED"] = c.command_int(
        M.MAV_CMD_DO_REPOSITION, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, (-1, 0, 0, 0), int(lat * 1e7), int(lon * 1e7), 100)
    out["flight.RTL"] = c.command_long(M.MAV_CMD_NAV_RETURN_TO_LAUNCH)
    out["flight.mode after RTL"] = MODE_NAMES.get(c.current_mode(), "other")
    out["command.DO_CHANGE_SPEED.RTL"] = c.command_long(M.MAV_CMD_DO_CHANGE_SPEED, 0, 20, -1)
    c.mode(LOITER)
    out.update(mission_flight(c, home))
    c.mav.request_data_stream_send(c.target, 1, M.MAV_DATA_STREAM_POSITION, 1, 1)  # as it was
    c.mav.param_set_send(c.target, 1, b"WP_LOITER_RAD", 80.0, M.MAV_PARAM_TYPE_INT16)
    c.pump(0.5)
    return out


def _said(text: str) -> str:
    """A STATUSTEXT with its numbers as N, so two vehicles' distances compare."""
    return re.sub(r"\d+(\.\d+)?", "N", text)


def mission_flight(c: Client, home) -> dict:
    """Two waypoints 600 m apart, flown in AUTO from where the vehicle is: what it says and
    reports on the way, and the mode it ends in."""
    out = {}
    here = c.ask(lambda: None, lambda m: m.get_type() == "GLOBAL_POSITION_INT", c.wall(2) + 1)
    lat, lon = here.lat / 1e7, here.lon / 1e7
    pts = [(lat + 0.0054, lon, 100.0), (lat + 0.0054, lon + 0.0066, 100.0)]
    a, t = upload(c, pts, home)
    out["mission flight.upload"] = a[-1:]
    start = len(c.heard)
    out["command.MISSION_START.LOITER"] = c.command_long(M.MAV_CMD_MISSION_START, 0, 0)
    out["command.DO_CHANGE_SPEED.AUTO"] = c.command_long(M.MAV_CMD_DO_CHANGE_SPEED, 0, 22, -1)
    c.pump(c.wall(150), until=lambda m: m.get_type() == "STATUSTEXT" and "Mission complete" in m.text)
    c.pump(c.wall(3))
    msgs = [m for _, m in c.heard[start:]]
    out["mission flight.reached"] = [m.seq for m in msgs if m.get_type() == "MISSION_ITEM_REACHED"]
    out["mission flight.texts"] = [_said(m.text) for m in msgs if m.get_type() == "STATUSTEXT"]
    out["mission flight.mode at the end"] = MODE_NAMES.get(c.current_mode(), "other")
    c.mode(LOITER)
    return out


def ftp(c: Client) -> dict:
    """MAVLink FTP, as QGroundControl and MAVProxy try it: list the root, open the parameter file."""
    out = {}
    for key, opcode, path in (("ftp.list /", 3, b"/"), ("ftp.open @PARAM/param.pck", 4, b"@PARAM/param.pck")):
        payload = (bytes([1, 0, 0, opcode, len(path), 0, 0, 0]) + bytes(4) + path).ljust(251, b"\0")
        m = c.ask(lambda: c.mav.file_transfer_protocol_send(0, c.target, 1, list(payload)),
                  lambda m: m.get_type() == "FILE_TRANSFER_PROTOCOL")
        if m is None:
            out[key] = "no answer"
            continue
        reply = bytes(m.payload)
        out[key] = {128: "ACK", 129: f"NAK {reply[12] if reply[4] else '?'}"}.get(reply[3], str(reply[3]))
    return out


def view(url: str, speedup: float, home, param_names=()) -> dict:
    """Every observation, in a fixed order (streams first: nothing has been asked yet);
    ``param_names``: the parameters whose type and value are looked at."""
    c = Client(url, speedup)
    out = streams(c)
    out.update(heartbeat(c))
    if param_names:
        out.update(params(c, param_names))
    out.update(commands(c, home))
    out.update(missions(c, home))
    out.update(param_answers(c))
    out.update(ftp(c))
    out.update(flight(c, home))
    c.m.close()
    return out


def differences(ours: dict, theirs: dict) -> dict[str, tuple]:
    """Keys whose values differ (a key only one side has counts: the other's value is None)."""
    return {k: (ours.get(k), theirs.get(k)) for k in sorted(set(ours) | set(theirs)) if ours.get(k) != theirs.get(k)}


if __name__ == "__main__":
    h = tuple(float(x) for x in sys.argv[3].split(","))  # LAT,LON,ALT_AMSL of its home
    names = sys.argv[4].split(",") if len(sys.argv) > 4 else ()
    print(json.dumps(view(sys.argv[1], float(sys.argv[2]), h, names), indent=1, default=str))
