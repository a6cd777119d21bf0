"""The ground station's side of the MAVLink mission protocol, sans-IO: upload a mission,
geofence or rally list to an autopilot, download one, and verify an upload by downloading it
back and comparing it item by item the way the autopilot stores it.

    client = MissionClient(target_sysid=None)       # None: the first autopilot heard
    client.start([Job("upload", MISSION, items), Job("download", MISSION)])
    while not client.done:                          # or first until client.ready, then start()
        client.receive("mavlink", data, now)        # bytes from the link
        for out in client.poll(now): send(out.data)

It sends a ground station's HEARTBEAT once a second and waits for the autopilot's (to learn
whether it is ArduPilot or PX4), then runs the jobs in order. Lost frames are handled as MAVProxy and MAVSDK do: the last message is
sent again after ``timeout_s`` without an answer, up to ``retries`` times; a request for an
item is answered however often it comes. An upload ends when the autopilot acknowledges it;
an ACK that refuses it (NO_SPACE, INVALID_PARAMn, ...) ends the job with that reason, and
INVALID_SEQUENCE (a duplicate or a skip, which ArduPilot answers and then waits on) does not.
An upload whose final ACK never arrives is not failed for that, nor one whose last item, sent
again, gets MAV_MISSION_ERROR (ArduPilot's answer to an item once it is no longer receiving:
its final ACK was lost): its verifying download decides.

Stored forms (:func:`as_stored`): ArduPilot keeps its home in mission item 0 and packs every
item as :func:`.ardupilot_store.ardupilot_stored` says (its frames: the ``_INT`` ones as their
float twins, GLOBAL for a command without a location; its packing of each command's
parameters; altitudes in whole centimetres); fence and rally lists have no home item. PX4 has
no home item at all, gives positions back in the ``_INT`` frames (GLOBAL_RELATIVE_ALT, 3, as 6)
and keeps its own fields of each command (:func:`.px4_store.px4_stored`, measured on PX4 1.15
SITL).
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field, replace

from .ardupilot_store import ardupilot_stored
from .core import Outgoing
from .framing import pack
from .mission import FENCE, MISSION, RALLY, MissionItem
from .px4_store import px4_stored

__all__ = ["MissionClient", "Job", "MissionItem", "as_stored", "same_item", "MISSION", "FENCE", "RALLY",
           "ARDUPILOT", "PX4"]

ARDUPILOT, PX4 = 3, 12          # MAV_AUTOPILOT
_ACCEPTED, _ERROR, _INVALID_SEQUENCE = 0, 1, 13
_TYPES = {MISSION: "mission", FENCE: "fence", RALLY: "rally"}


@dataclass
class Job:
    """``upload`` (``items``) or ``download`` of one mission type; filled in as it runs."""

    kind: str
    mission_type: int = MISSION
    items: list[MissionItem] = field(default_factory=list)
    done: bool = False
    error: str | None = None
    received: list[MissionItem] = field(default_factory=list)   # a download's items
    acknowledged: bool = False                              # an upload's final ACK arrived
    refused_seq: int | None = None                          # the item an upload's refusing ACK answered
    refusal: str | None = None                              # its MAV_MISSION_RESULT name
    retries: int = 0
    clearing: bool = False                                  # an empty upload, so that the next is new to it


def _f32(v: float) -> float:
    return struct.unpack("<f", struct.pack("<f", v))[0]


def as_stored(item: MissionItem, autopilot: int) -> MissionItem:
    """``item`` as the autopilot gives it back on download (floats as float32): ArduPilot's
    packing (:func:`.ardupilot_store.ardupilot_stored`), or PX4's (:func:`.px4_store.px4_stored`)."""
    if autopilot == ARDUPILOT:
        return ardupilot_stored(item)
    if autopilot == PX4:
        return px4_stored(item)
    p = [_f32(v) for v in (item.param1, item.param2, item.param3, item.param4)]  # another autopilot: float32
    return replace(item, current=0, param1=p[0], param2=p[1], param3=p[2], param4=p[3], z=_f32(item.z))


def same_item(sent: MissionItem, got: MissionItem, autopilot: int) -> str | None:
    """None when ``got`` is how the autopilot stores ``sent``, else what differs."""
    want = as_stored(sent, autopilot)
    for name in ("seq", "frame", "command", "x", "y", "mission_type"):
        if getattr(want, name) != getattr(got, name):
            return f"{name} {getattr(got, name)} (sent as {getattr(want, name)})"
    for name in ("param1", "param2", "param3", "param4", "z"):
        a, b = getattr(want, name), getattr(got, name)
        if not (a == b or (math.isnan(a) and math.isnan(b)) or abs(a - b) <= 1e-3 * max(1.0, abs(a))):
            return f"{name} {b:g} (sent as {a:g})"
    if sent.mission_type == MISSION and bool(want.autocontinue) != bool(got.autocontinue):
        return f"autocontinue {got.autocontinue} (sent as {want.autocontinue})"
    return None


class MissionClient:
    """See the module docstring. ``jobs`` hold the outcome: ``error`` None when it worked."""

    def __init__(self, target_sysid: int | None = None, target_compid: int = 1, sysid: int = 255, compid: int = 190,
                 timeout_s: float = 1.0, retries: int = 20, heartbeat_timeout_s: float = 10.0):
        from pymavlink.dialects.v20 import ardupilotmega as M

        self.M = M
        self.mav = M.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.mav.robust_parsing = True
        self.rx = M.MAVLink(None)
        self.rx.robust_parsing = True
        self.target = target_sysid
        self.target_compid = target_compid
        self.timeout_s = timeout_s
        self.max_retries = retries
        self.heartbeat_timeout_s = heartbeat_timeout_s
        self.autopilot: int | None = None
        self.error: str | None = None        # no autopilot heard in time
        self.jobs: list[Job] = []
        self.log: list[str] = []
        self._k = 0
        self._out: list[bytes] = []
        self._last = None                    # the message to send again on a timeout
        self._last_s = 0.0
        self._started_s: float | None = None
        self._heartbeat_s = -math.inf
        self._count: int | None = None       # a download's item count
        self._asked = -1                     # the highest item an upload was asked for
        self._next = 0                       # a download's next item

    # ------------------------------------------------------------------ public

    def start(self, jobs: list[Job], now_s: float = 0.0) -> None:
        """Run ``jobs`` in order, as soon as the autopilot is known (at once if it is)."""
        self.jobs = list(jobs)
        self._k = 0
        if self.autopilot is not None:
            self._begin(now_s)

    @property
    def ready(self) -> bool:
        """The autopilot has been heard (and so whether it is ArduPilot or PX4 is known)."""
        return self.autopilot is not None

    @property
    def done(self) -> bool:
        return (self.error is not None or any(j.error for j in self.jobs)
                or (self.autopilot is not None and self._k >= len(self.jobs)))

    @property
    def job(self) -> Job | None:
        return self.jobs[self._k] if self._k < len(self.jobs) else None

    # ------------------------------------------------------------------ input

    def receive(self, link: str, data: bytes, now_s: float, datagram: bool = True) -> None:
        try:
            msgs = self.rx.parse_buffer(data) or []
        except self.M.MAVError:
            return
        for msg in msgs:
            kind = msg.get_type()
            if kind == "BAD_DATA":
                continue
            src, comp = msg.get_srcSystem(), msg.get_srcComponent()
            if kind == "HEARTBEAT" and comp == self.target_compid and msg.type != self.M.MAV_TYPE_GCS \
                    and msg.autopilot != self.M.MAV_AUTOPILOT_INVALID \
                    and (self.target is None or src == self.target) and self.autopilot is None:
                # an autopilot: not a ground station, nor a component that flies nothing (a planner, the world)
                self.target = src
                self.autopilot = msg.autopilot
                self.log.append(f"autopilot sysid {src}: {'ArduPilot' if msg.autopilot == ARDUPILOT else 'PX4' if msg.autopilot == PX4 else f'MAV_AUTOPILOT {msg.autopilot}'}")
                self._begin(now_s)
                continue
            if self.autopilot is None or src != self.target or comp != self.target_compid:
                continue
            if getattr(msg, "target_system", self.mav.srcSystem) not in (0, self.mav.srcSystem):
                continue
            job = self.job
            if job is None or job.done:
                continue
            mtype = getattr(msg, "mission_type", MISSION)
            if mtype != job.mission_type:
                continue
            if job.kind == "upload":
                self._on_upload_msg(job, kind, msg, now_s)
            else:
                self._on_download_msg(job, kind, msg, now_s)

    def _on_upload_msg(self, job: Job, kind: str, msg, now_s: float) -> None:
        if kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            if 0 <= msg.seq < len(job.items):
                job.retries = 0  # it is moving: the retries count from here
                self._asked = max(self._asked, msg.seq)
                self._send(self._item_frame(job.items[msg.seq]), now_s)
        elif kind == "MISSION_ACK":
            if msg.type == _ACCEPTED:
                job.acknowledged = True
                self._finish(job, None, now_s)
            elif msg.type == _ERROR and self._asked == len(job.items) - 1:
                # the answer to the last item sent again: the autopilot is no longer receiving
                # (ArduPilot's answer then), so its final ACK was lost; the verifying download decides
                self.log.append(f"{_TYPES[job.mission_type]} upload: MAV_MISSION_ERROR to the last item sent again, "
                                "its final ACK lost")
                self._finish(job, None, now_s)
            elif msg.type != _INVALID_SEQUENCE:
                name = self.M.enums["MAV_MISSION_RESULT"].get(msg.type)
                job.refusal = name.name if name else str(msg.type)
                if self._asked >= 0:  # the refusal answers the last item it asked for
                    job.refused_seq = self._asked
                    it = job.items[self._asked]
                    why = f"{_TYPES[job.mission_type]} item {it.seq} (command {it.command}) refused: {job.refusal}"
                elif job.refusal == "MAV_MISSION_NO_SPACE":  # refused at the count: nothing was written
                    kind = _TYPES[job.mission_type]
                    why = (f"{kind} upload refused: {job.refusal}: the autopilot has no room for {len(job.items)} "
                           f"{kind} items (it keeps its earlier {kind}): split the {kind}")
                else:
                    why = f"{_TYPES[job.mission_type]} upload refused: {job.refusal}"
                self._finish(job, why, now_s)

    def _on_download_msg(self, job: Job, kind: str, msg, now_s: float) -> None:
        if kind == "MISSION_COUNT" and self._count is None:
            self._count = msg.count
            self._next = 0
            self._request_next(now_s)
        elif kind in ("MISSION_ITEM_INT", "MISSION_ITEM") and self._count is not None and msg.seq == self._next:
            scale = kind == "MISSION_ITEM" and msg.frame != 2
            x = int(round(msg.x * 1e7)) if scale else int(msg.x)
            y = int(round(msg.y * 1e7)) if scale else int(msg.y)
            job.received.append(MissionItem(msg.seq, msg.frame, msg.command, msg.current, msg.autocontinue, msg.param1,
                                        msg.param2, msg.param3, msg.param4, x, y, msg.z, job.mission_type))
            self._next += 1
            self._request_next(now_s)
        elif kind == "MISSION_ACK" and msg.type != _ACCEPTED and msg.type != _INVALID_SEQUENCE:
            name = self.M.enums["MAV_MISSION_RESULT"].get(msg.type)
            self._finish(job, f"{_TYPES[job.mission_type]} download refused: {name.name if name else msg.type}", now_s)

    # ------------------------------------------------------------------ output

    def poll(self, now_s: float) -> list[Outgoing]:
        if self._started_s is None:
            self._started_s = now_s
        if now_s - self._heartbeat_s >= 1.0:  # a ground station's 1 Hz heartbeat: a udpin autopilot learns us from it
            self._heartbeat_s = now_s
            self._out.append(pack(self.mav.heartbeat_encode(self.M.MAV_TYPE_GCS, self.M.MAV_AUTOPILOT_INVALID, 0, 0,
                                                            self.M.MAV_STATE_ACTIVE), self.mav))
        if self.autopilot is None:
            if now_s - self._started_s > self.heartbeat_timeout_s and self.error is None:
                who = "an autopilot" if self.target is None else f"sysid {self.target}"
                self.error = f"no HEARTBEAT from {who} within {self.heartbeat_timeout_s:g} s"
        elif not self.done and self._last is not None and now_s - self._last_s >= self.timeout_s:
            job = self.job
            job.retries += 1
            if job.retries > self.max_retries:
                where = (f"item {self._next} of {self._count}" if job.kind == "download" and self._count is not None
                         else "its start" if job.kind == "download" else "the items")
                if job.kind == "upload" and job.items and self._asked == len(job.items) - 1:
                    self._finish(job, None, now_s, note=f"{_TYPES[job.mission_type]} upload: no final ACK; the download decides")
                else:
                    self._finish(job, f"{_TYPES[job.mission_type]} {job.kind}: no answer after {self.max_retries} "
                                      f"retries ({where})", now_s)
            else:
                self._send(self._last, now_s)
        out, self._out = self._out, []
        return [Outgoing("mavlink", b) for b in out]

    # ------------------------------------------------------------------ steps

    def _send(self, msg, now_s: float) -> None:
        """Send ``msg`` (a pymavlink message); a timeout sends it again, with a new sequence number."""
        self._out.append(pack(msg, self.mav))
        self._last, self._last_s = msg, now_s

    def _item_frame(self, it: MissionItem):
        return self.mav.mission_item_int_encode(self.target, self.target_compid, it.seq, it.frame, it.command, it.current,
                                                it.autocontinue, it.param1, it.param2, it.param3, it.param4, it.x, it.y,
                                                it.z, it.mission_type)

    def _begin(self, now_s: float) -> None:
        job = self.job
        if job is None:
            return
        job.retries = 0
        self._count, self._next, self._asked = None, 0, -1
        if job.kind == "upload":
            self._send(self.mav.mission_count_encode(self.target, self.target_compid, len(job.items),
                                                     job.mission_type), now_s)
        else:
            self._send(self.mav.mission_request_list_encode(self.target, self.target_compid,
                                                            job.mission_type), now_s)

    def _request_next(self, now_s: float) -> None:
        job = self.job
        job.retries = 0
        if self._next < self._count:
            self._send(self.mav.mission_request_int_encode(self.target, self.target_compid, self._next,
                                                           job.mission_type), now_s)
        else:
            self._out.append(pack(self.mav.mission_ack_encode(self.target, self.target_compid, _ACCEPTED,
                                                              job.mission_type), self.mav))
            self._finish(job, None, now_s)

    def _finish(self, job: Job, error: str | None, now_s: float, note: str | None = None) -> None:
        job.done, job.error = True, error
        if note:
            self.log.append(note)
        self._last = None
        self._k += 1
        if error is None:
            self._begin(now_s)
