"""The mission protocol of the vehicle's MAVLink face: missions, fences and rally points, as
ArduPilot's MissionItemProtocol runs it.

Upload: MISSION_COUNT (refused with MAV_MISSION_NO_SPACE above ``CAPACITY``, DENIED while
another client uploads), then MISSION_REQUEST_INT for each item, re-sent after 1 s without an
answer; the upload is cancelled after 8 s without an item. An item of the wrong sequence
number gets MAV_MISSION_INVALID_SEQUENCE and the upload goes on; an item that fails its
checks (:mod:`vehicles.limits`) ends the upload with its MAV_MISSION_RESULT, and the vehicle
then holds what ArduPlane holds (measured on 4.8: it writes items as they arrive over its
earlier list): the items before the refused one, then the earlier list's items after them, up
to the count announced. An upload cut off midway (no item for 8 s) leaves the list it had.

Download: MISSION_COUNT is the items held, 0 after a clear; a mission starts with home (item 0,
frame GLOBAL, altitude AMSL; asked for with no mission, home is still given), no item is
marked current, and items
come back as ArduPlane stores them (:func:`disomp_mav.mavlink.ardupilot_store.ardupilot_stored`:
its frames, its packing of each command's parameters, altitudes in whole centimetres), and
the vehicle flies what it stores, as ArduPlane does. A guided go-to is a MISSION_ITEM_INT with current = 2, checked as an item is.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from pymavlink.dialects.v20 import ardupilotmega as M

from disomp_mav.mavlink.ardupilot_store import PLANE_MISSION_COMMANDS, ardupilot_stored, nan_refused

from .limits import alt_rel_ok
from .vehicle import _RELATIVE_FRAMES, FENCE, MISSION, RALLY, MissionItem

__all__ = ["MissionProtocol", "CAPACITY", "UPLOAD_TIMEOUT_S", "UPLOAD_GIVE_UP_S"]

_MAV_CMDS = frozenset(M.enums["MAV_CMD"])
_ITEM_FRAMES = frozenset((M.MAV_FRAME_GLOBAL, M.MAV_FRAME_MISSION, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_FRAME_GLOBAL_INT,
                          M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_FRAME_GLOBAL_TERRAIN_ALT, M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT))
# items whose x, y, z this vehicle never flies to (DO and condition commands, return to launch):
# their positions are not checked. Fence vertices and circles (5001-5004) and rally points (5100) are.
_NO_POSITION = frozenset(c for c in _MAV_CMDS if 93 <= c < 5000 or c == M.MAV_CMD_NAV_RETURN_TO_LAUNCH)
# Items each list holds. A count above is refused with MAV_MISSION_NO_SPACE before any item is sent.
CAPACITY = {MISSION: 655, FENCE: 84, RALLY: 10}  # mission: 655 with home, as ArduPlane 4.8 SITL (measured)
LOCATION_ALT_MAX_M = 83000.0  # AP_Mission: an altitude is stored in 24 bits of centimetres
UPLOAD_TIMEOUT_S = 1.0       # an item not received for this long is asked for again
UPLOAD_GIVE_UP_S = 8.0       # and an upload that receives nothing for this long is cancelled (ArduPilot's figures)


@dataclass
class _Upload:
    mission_type: int
    count: int
    peer: tuple[int, int]
    items: list = field(default_factory=list)
    last_s: float = 0.0          # the last request sent
    received_s: float = 0.0      # the last item received (or the count)


class MissionProtocol:
    """The mission protocol's handlers, mixed into :class:`vehicles.mavlink_face.VehicleMavlink`
    (which gives ``vehicle``, ``mav``, ``_send``, ``_statustext`` and ``_alt_amsl``)."""

    _upload: _Upload | None = None
    _last_seq_reported: int = -1

    def _mission_ack(self, peer: tuple[int, int], result: int, mission_type: int) -> None:
        self._send(self.mav.mission_ack_encode(peer[0], peer[1], result, mission_type))

    def _mission_poll(self, now_s: float) -> None:
        """Re-requests and the upload timeout; MISSION_ITEM_REACHED."""
        up = self._upload
        if up is not None and now_s - up.received_s > UPLOAD_GIVE_UP_S:
            self._mission_ack(up.peer, M.MAV_MISSION_OPERATION_CANCELLED, up.mission_type)
            if up.mission_type == MISSION:
                self._statustext(M.MAV_SEVERITY_WARNING, "Mission upload timeout")
            self._upload = None
        elif up is not None and now_s - up.last_s > UPLOAD_TIMEOUT_S:
            self._request_item(up, now_s)
        v = self.vehicle
        while v.reached:
            self._send(self.mav.mission_item_reached_encode(v.reached.pop(0)))

    def _request_item(self, up: _Upload, now_s: float) -> None:
        up.last_s = now_s
        seq = len(up.items)
        self._send(self.mav.mission_request_int_encode(up.peer[0], up.peer[1], seq, up.mission_type))

    def _on_mission_count(self, msg, now_s):
        peer = (msg.get_srcSystem(), msg.get_srcComponent())
        mtype = getattr(msg, "mission_type", MISSION)
        if mtype not in (MISSION, FENCE, RALLY):
            return self._mission_ack(peer, M.MAV_MISSION_UNSUPPORTED, mtype)
        up = self._upload
        if up is not None and up.mission_type == mtype and up.peer != peer:
            return self._mission_ack(peer, M.MAV_MISSION_DENIED, mtype)  # one uploader at a time, as ArduPilot
        if msg.count > CAPACITY[mtype]:
            self._statustext(M.MAV_SEVERITY_WARNING, f"Only {CAPACITY[mtype]} items are supported")
            return self._mission_ack(peer, M.MAV_MISSION_NO_SPACE, mtype)
        if msg.count == 0:
            self.vehicle.set_mission(mtype, [])
            self._upload = None
            self._mission_ack(peer, M.MAV_MISSION_ACCEPTED, mtype)
            if mtype == MISSION:
                self._statustext(M.MAV_SEVERITY_INFO, "Flight plan received")
            return
        self._upload = _Upload(mtype, msg.count, peer, received_s=now_s)
        self._request_item(self._upload, now_s)

    def _check_item(self, item: MissionItem, goto: bool = False) -> int:
        """MAV_MISSION_ACCEPTED, or the MAV_MISSION_RESULT that refuses ``item``. A mission item's
        altitude is checked as AP_Mission checks it (within +-83 km: a deep-stall landing at 0 m
        AMSL is a mission ArduPlane takes); a guided go-to's must be one the vehicle may fly to."""
        if item.command not in _MAV_CMDS:
            return M.MAV_MISSION_UNSUPPORTED
        bad = nan_refused(item.command, (item.param1, item.param2, item.param3, item.param4))
        if bad is not None:  # checked first, as AP_Mission does: a NaN in a command Plane lacks is INVALID_PARAMn
            return getattr(M, f"MAV_MISSION_INVALID_PARAM{bad}")
        if item.mission_type == MISSION and item.seq > 0 and item.command not in PLANE_MISSION_COMMANDS:
            return M.MAV_MISSION_INVALID if item.command in (0, 1) else M.MAV_MISSION_UNSUPPORTED  # as Plane does
        if item.frame not in _ITEM_FRAMES:
            return M.MAV_MISSION_UNSUPPORTED_FRAME
        if item.frame == M.MAV_FRAME_MISSION or item.command in _NO_POSITION:
            return M.MAV_MISSION_ACCEPTED  # no position: a DO command, or a NAV one flown where the vehicle is
        lat, lon = item.x / 1e7, item.y / 1e7
        if not abs(lat) <= 90.0:
            return M.MAV_MISSION_INVALID_PARAM5_X
        if not abs(lon) <= 180.0:
            return M.MAV_MISSION_INVALID_PARAM6_Y
        if not math.isfinite(item.z):
            return M.MAV_MISSION_INVALID_PARAM7
        if item.mission_type == MISSION and item.seq == 0:
            return M.MAV_MISSION_ACCEPTED  # home: replaced by the vehicle's own
        if item.mission_type == FENCE:
            return M.MAV_MISSION_ACCEPTED  # a fence vertex or circle: z holds nothing
        if not goto:
            return M.MAV_MISSION_ACCEPTED if abs(item.z) < LOCATION_ALT_MAX_M else M.MAV_MISSION_INVALID_PARAM7
        relative_zero = item.z == 0 and item.frame in _RELATIVE_FRAMES  # "at the current altitude"
        if not relative_zero and not alt_rel_ok(self._alt_amsl(item.z, item.frame) - self.vehicle.home[2]):
            return M.MAV_MISSION_INVALID_PARAM7
        return M.MAV_MISSION_ACCEPTED

    def _take_item(self, item: MissionItem, peer, now_s) -> None:
        up = self._upload
        if up is None or item.mission_type != up.mission_type:  # not uploading that: a stray or late duplicate
            return self._mission_ack(peer, M.MAV_MISSION_ERROR, item.mission_type)  # as ArduPlane answers it
        if item.seq != len(up.items):  # a duplicate or a skip: said so; the re-request on timeout asks again
            return self._mission_ack(peer, M.MAV_MISSION_INVALID_SEQUENCE, item.mission_type)
        if peer != up.peer:
            return self._mission_ack(peer, M.MAV_MISSION_DENIED, item.mission_type)
        result = self._check_item(item)
        if result != M.MAV_MISSION_ACCEPTED:  # the upload ends, and the vehicle holds what ArduPlane would:
            self._upload = None             # the items written so far over its earlier list, up to the count
            if up.items:
                old = self.vehicle.missions[up.mission_type]
                self.vehicle.set_mission(up.mission_type, up.items + list(old[len(up.items):up.count]))
            return self._mission_ack(peer, result, item.mission_type)
        up.items.append(ardupilot_stored(item))
        up.received_s = now_s
        if len(up.items) < up.count:
            return self._request_item(up, now_s)
        self.vehicle.set_mission(up.mission_type, up.items)
        self._upload = None
        self._mission_ack(peer, M.MAV_MISSION_ACCEPTED, item.mission_type)
        if item.mission_type == MISSION:
            self._statustext(M.MAV_SEVERITY_INFO, "Flight plan received")

    def _goto_item(self, item: MissionItem, peer) -> None:
        """A guided go-to (current = 2), checked as a mission item is."""
        result = self._check_item(replace(item, seq=1), goto=True)
        if result == M.MAV_MISSION_ACCEPTED and item.frame == M.MAV_FRAME_MISSION:
            result = M.MAV_MISSION_UNSUPPORTED_FRAME
        if result == M.MAV_MISSION_ACCEPTED:
            self.vehicle.goto(item.x / 1e7, item.y / 1e7, self._alt_amsl(item.z, item.frame))
        self._send(self.mav.mission_ack_encode(peer[0], peer[1], result, item.mission_type))

    def _on_mission_item_int(self, msg, now_s):
        peer = (msg.get_srcSystem(), msg.get_srcComponent())
        item = MissionItem(msg.seq, msg.frame, msg.command, msg.current, msg.autocontinue, msg.param1, msg.param2,
                           msg.param3, msg.param4, msg.x, msg.y, msg.z, getattr(msg, "mission_type", MISSION))
        if msg.current == 2:  # guided go-to, as ArduPlane
            return self._goto_item(item, peer)
        self._take_item(item, peer, now_s)

    def _on_mission_item(self, msg, now_s):
        peer = (msg.get_srcSystem(), msg.get_srcComponent())
        x, y = (int(round(c * 1e7)) if abs(c) <= 1000.0 else 2**31 - 1 for c in (msg.x, msg.y))  # NaN and inf: out of range
        item = MissionItem(msg.seq, msg.frame, msg.command, msg.current, msg.autocontinue, msg.param1, msg.param2,
                           msg.param3, msg.param4, x, y, msg.z, getattr(msg, "mission_type", MISSION))
        if msg.current == 2:
            return self._goto_item(item, peer)
        self._take_item(item, peer, now_s)

    def _uploading(self, mtype: int) -> bool:
        return self._upload is not None and self._upload.mission_type == mtype

    def _count(self, mtype: int) -> int:
        """Items a download gets: those held, home (item 0) among them once a mission is; none
        after a clear or an empty upload, as ArduPlane 4.8 (measured)."""
        return len(self.vehicle.missions.get(mtype, []))

    def _on_mission_request_list(self, msg, now_s):
        mtype = getattr(msg, "mission_type", MISSION)
        peer = (msg.get_srcSystem(), msg.get_srcComponent())
        if self._uploading(mtype):
            return self._mission_ack(peer, M.MAV_MISSION_DENIED, mtype)  # no download during an upload
        self._send(self.mav.mission_count_encode(peer[0], peer[1], self._count(mtype), mtype))

    def _item_for(self, msg) -> tuple[MissionItem, int] | None:
        """The stored item a download asks for, and its current flag; home in item 0, as ArduPilot."""
        mtype = getattr(msg, "mission_type", MISSION)
        peer = (msg.get_srcSystem(), msg.get_srcComponent())
        if self._uploading(mtype):
            self._mission_ack(peer, M.MAV_MISSION_DENIED, mtype)
            return None
        items = self.vehicle.missions.get(mtype, [])
        if mtype == MISSION and msg.seq == 0 and not items:  # home, which ArduPlane gives even with no mission
            items = [MissionItem(0, M.MAV_FRAME_GLOBAL, M.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0, 0, 0, 0, 0, 0.0)]
        if not 0 <= msg.seq < len(items):
            if mtype == MISSION:  # ArduPilot tells the client how many there are
                self._send(self.mav.mission_count_encode(peer[0], peer[1], self._count(mtype), mtype))
                self._mission_ack(peer, M.MAV_MISSION_ERROR, mtype)
            else:
                self._mission_ack(peer, M.MAV_MISSION_INVALID_SEQUENCE, mtype)
            return None
        it = replace(items[msg.seq], autocontinue=1)  # ArduPilot stores no autocontinue: every item continues
        if mtype != MISSION:
            return it, 0
        if it.seq == 0:
            lat, lon, alt = self.vehicle.home
            it = replace(it, frame=M.MAV_FRAME_GLOBAL, command=M.MAV_CMD_NAV_WAYPOINT, param1=0.0, param2=0.0, param3=0.0,
                         param4=0.0, x=int(round(lat * 1e7)), y=int(round(lon * 1e7)), z=alt)
        return it, 0  # ArduPlane marks no item current in a download (measured)

    def _on_mission_request_int(self, msg, now_s):
        got = self._item_for(msg)
        if got is not None:
            it, current = got
            self._send(self.mav.mission_item_int_encode(msg.get_srcSystem(), msg.get_srcComponent(), it.seq, it.frame, it.command,
                                                        current, it.autocontinue, it.param1, it.param2, it.param3, it.param4,
                                                        it.x, it.y, it.z, it.mission_type))

    def _on_mission_request(self, msg, now_s):
        got = self._item_for(msg)
        if got is not None:
            it, current = got
            self._send(self.mav.mission_item_encode(msg.get_srcSystem(), msg.get_srcComponent(), it.seq, it.frame, it.command,
                                                    current, it.autocontinue, it.param1, it.param2, it.param3, it.param4,
                                                    it.x / 1e7, it.y / 1e7, it.z, it.mission_type))

    def _on_mission_clear_all(self, msg, now_s):
        mtype = getattr(msg, "mission_type", MISSION)
        if self._upload is not None and mtype in (self._upload.mission_type, M.MAV_MISSION_TYPE_ALL):
            return self._mission_ack((msg.get_srcSystem(), msg.get_srcComponent()), M.MAV_MISSION_ERROR, mtype)
        if mtype == M.MAV_MISSION_TYPE_ALL:
            for t in (MISSION, FENCE, RALLY):
                self.vehicle.set_mission(t, [])
        elif mtype in (MISSION, FENCE, RALLY):
            self.vehicle.set_mission(mtype, [])
        self._send(self.mav.mission_ack_encode(msg.get_srcSystem(), msg.get_srcComponent(), M.MAV_MISSION_ACCEPTED, mtype))

    def _on_mission_set_current(self, msg, now_s):
        self.vehicle.set_current(msg.seq)
        self._last_seq_reported = -1  # poll() reports MISSION_CURRENT
