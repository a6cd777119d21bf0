"""Fuzzing the planner agent's MAVLink input with Hypothesis: positions from any system,
the dialect's reports, claims and intents with NaN, inf and extreme fields, from anyone, and
mutated frames, while it flies its steps. No exception may escape, every waypoint it sends
is a real place, and only the scenario's UAVs count as neighbours."""

import math

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from test_agent_link import GUIDED, LOITER, _decode, _feed, _setup

FLOATS = st.one_of(st.sampled_from([math.nan, math.inf, -math.inf, 0.0, -1.0, 1e30, -1e30, 3.4e38, 600.0]),
                   st.floats(width=32, allow_nan=True, allow_infinity=True))
SYSIDS = st.one_of(st.sampled_from([1, 2, 3, 77, 251, 255, 0]), st.integers(0, 255))
COMPIDS = st.sampled_from([1, 100, 191, 0, 250])
INT32 = st.one_of(st.sampled_from([-2**31, 2**31 - 1, 0, -353632610, 1491652300]), st.integers(-2**31, 2**31 - 1))


@st.composite
def hostile_frame(draw, ap):
    sysid, compid = draw(SYSIDS), draw(COMPIDS)
    if (sysid, compid) == (1, 1):
        sysid = 77  # its own autopilot it must trust: the router lets sysid 1 in only on UAV 1's links
    m = ap.enc(sysid, compid)
    kind = draw(st.integers(0, 7))
    if kind == 0:
        f = m.global_position_int_encode(draw(st.integers(0, 2**32 - 1)), draw(INT32), draw(INT32), draw(INT32), draw(INT32),
                                         draw(st.integers(-2**15, 2**15 - 1)), draw(st.integers(-2**15, 2**15 - 1)), 0, 0)
    elif kind == 1:
        f = m.disomp_step_intent_encode(draw(st.integers(0, 2**32 - 1)), draw(INT32), draw(INT32), draw(FLOATS),
                                        draw(st.integers(0, 2**32 - 1)))
    elif kind == 2:
        f = m.disomp_target_status_encode(draw(st.sampled_from([0, 1, 2])), draw(COMPIDS), draw(st.integers(0, 2**32 - 1)),
                                          draw(st.integers(0, 65535)), draw(SYSIDS), draw(st.integers(0, 255)),
                                          draw(FLOATS), draw(st.integers(0, 2**32 - 1)))
    elif kind == 3:
        f = m.disomp_target_report_encode(draw(st.sampled_from([1, 0, 2])), draw(COMPIDS), 0, draw(st.integers(0, 65535)),
                                          draw(INT32), draw(INT32), draw(FLOATS), draw(FLOATS), draw(FLOATS))
    elif kind == 4:
        f = m.disomp_threat_report_encode(draw(st.sampled_from([1, 0, 2])), draw(COMPIDS), 0, draw(st.integers(0, 65535)),
                                          draw(INT32), draw(INT32), draw(FLOATS))
    elif kind == 5:
        f = m.system_time_encode(draw(st.integers(0, 2**64 - 1)), draw(st.integers(0, 2**32 - 1)))
    elif kind == 6:
        f = m.command_ack_encode(draw(st.sampled_from([176, 192, 178, 511, 0])), draw(st.integers(0, 255)), 0, 0,
                                 draw(SYSIDS), draw(COMPIDS))
    else:
        f = m.heartbeat_encode(1, 3, draw(st.integers(0, 255)), draw(st.integers(0, 2**32 - 1)), 4)
    raw = bytearray(f.pack(m))
    if draw(st.integers(0, 4)) == 0:  # a mutated copy
        i = draw(st.integers(0, len(raw) - 1))
        raw[i] = draw(st.integers(0, 255))
    return bytes(raw)


SC, CLOCK, _, AP = _setup()


@settings(max_examples=150, deadline=None, suppress_health_check=list(HealthCheck))
@given(frames=st.lists(hostile_frame(AP), min_size=1, max_size=40), when=st.lists(st.integers(0, 39), max_size=40))
def test_hostile_frames_never_raise_and_every_waypoint_is_a_real_place(frames, when):
    sc, clock, link, ap = _setup()
    _feed(link, [ap.heartbeat(LOITER), ap.position(8000, 12000, 0.0, 25.0)], 0.0)
    link.poll(0.0)
    _feed(link, [ap.heartbeat(GUIDED)], 1.0)
    link.poll(1.0)
    t = 1.0
    out = []
    for k in range(4):  # four steps, the hostile frames spread over them
        end = clock.time_of(k) - 3.0
        while t < end:
            t += 0.5
            _feed(link, [ap.position(8000 + 25 * t, 12000, 0.0, 25.0)], t)
            tick = int(t * 2) % 40
            _feed(link, [f for f, w in zip(frames, when) if w == tick], t)
            out += _decode(link.poll(t))
    assert len(link.decisions) >= 3
    for m in out:
        if m.get_type() in ("COMMAND_INT", "MISSION_ITEM_INT"):
            lat, lon = m.x / 1e7, m.y / 1e7
            x, y = ap.frame.to_local(lat, lon)
            # within a few steps of where it flies: no NaN, no far-away point from a hostile report
            assert math.hypot(x - 8000, y - 12000) < 5000, (m, x, y)
        if m.get_type() == "DISOMP_STEP_INTENT":
            assert math.isfinite(m.course_deg)
    for d in link.decisions:
        assert all(math.isfinite(v) for v in d.values() if isinstance(v, float)), d
    assert set(link._neighbours) <= {u.id for u in sc.uav} - {1}
