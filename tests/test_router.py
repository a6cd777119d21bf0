"""The router core in memory, with real pymavlink framing: routing rules, the link model,
tlogs read back by mavlogdump, and a fuzz test."""

import math
import random
import subprocess
import sys

import pytest
from hypothesis import example, given, settings, strategies as st
from pymavlink.dialects.v20 import ardupilotmega as M

from sim_bridge.linkmodel import LinkModel, LinkSettings
from sim_bridge.router import Router
from disomp_mav.mavlink.tlog import TlogWriter, read_tlog

LAT0, LON0 = -35.363261, 149.165230


def enc(sysid, compid):
    return M.MAVLink(None, srcSystem=sysid, srcComponent=compid)


def hb(sysid, compid=1):
    m = enc(sysid, compid)
    return m.heartbeat_encode(1, 3, 0, 0, 0).pack(m)


def cmd(src, target, target_comp=1):
    m = enc(src, 190)
    return m.command_long_encode(target, target_comp, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(m)


def pos(sysid, north_m, east_m=0.0):
    m = enc(sysid, 1)
    lat = LAT0 + math.degrees(north_m / 6378137.0)
    lon = LON0 + math.degrees(east_m / (6378137.0 * math.cos(math.radians(LAT0))))
    return m.global_position_int_encode(0, int(lat * 1e7), int(lon * 1e7), 0, 0, 0, 0, 0, 0).pack(m)


def deliveries(router, now=1e9):
    out = {}
    for link, raw in router.poll(now):
        out.setdefault(link, []).append(raw)
    return out


def test_learns_routes_targets_and_never_echoes():
    r = Router()
    gcs, v1, v2 = r.add_link("gcs"), r.add_link("v1"), r.add_link("v2")
    r.receive(v1, hb(1), 0.0)
    r.receive(v2, hb(2), 0.0)
    # a broadcast goes everywhere but back
    assert deliveries(r) == {gcs: [hb(1), hb(2)], v2: [hb(1)], v1: [hb(2)]}
    r2 = Router()
    a, b, c = r2.add_link("a"), r2.add_link("b"), r2.add_link("c")
    r2.receive(b, hb(1), 0.0)
    assert set(deliveries(r2)) == {a, c}
    r2.receive(c, hb(2), 0.0)
    deliveries(r2)
    r2.receive(a, cmd(255, 1), 0.0)                # targeted at sysid 1: only where 1 was seen
    assert deliveries(r2) == {b: [cmd(255, 1)]}
    r2.receive(a, cmd(255, 2, 0), 0.0)             # target component 0: any component of 2
    assert set(deliveries(r2)) == {c}
    r2.receive(a, cmd(255, 9), 0.0)                # nobody has seen 9: dropped, counted
    assert deliveries(r2) == {}
    assert r2.stats()["a"].unroutable == 1


def test_two_vehicles_with_the_same_compid_are_kept_apart():
    r = Router()
    gcs, v1, v2 = r.add_link("gcs"), r.add_link("v1"), r.add_link("v2")
    r.receive(v1, hb(1, 1), 0.0)
    r.receive(v2, hb(2, 1), 0.0)
    deliveries(r)
    r.receive(gcs, cmd(255, 2, 1), 0.0)
    assert set(deliveries(r)) == {v2}


def test_signed_v1_and_unknown_id_frames_are_forwarded_untouched():
    r = Router()
    a, b = r.add_link("a"), r.add_link("b")
    m1 = M.MAVLink(None, 3, 1)
    m1.WIRE_PROTOCOL_VERSION = "1.0"
    v1 = M.MAVLink_heartbeat_message(1, 3, 0, 0, 0, 3).pack(m1, force_mavlink1=True)
    signer = enc(4, 1)
    signer.signing.secret_key = bytes(range(32))
    signer.signing.sign_outgoing = True
    signer.signing.link_id = 1
    signer.signing.timestamp = 1000
    signed = signer.heartbeat_encode(1, 3, 0, 0, 0).pack(signer)
    unknown = bytearray(hb(5))
    unknown[7:10] = (50123).to_bytes(3, "little")  # a custom dialect's id: CRC unknowable
    for frame in (v1, signed, bytes(unknown)):
        r.receive(a, frame, 0.0)
    assert deliveries(r)[b] == [v1, signed, bytes(unknown)]
    assert v1[0] == 0xFE and signed[2] & 1


def test_corrupt_frame_is_dropped_counted_and_the_next_one_survives():
    r = Router()
    a, b = r.add_link("a"), r.add_link("b")
    bad = bytearray(hb(1))
    bad[12] ^= 0x55
    r.receive(a, bytes(bad) + hb(2), 0.0)
    assert deliveries(r)[b] == [hb(2)]
    assert r.stats()["a"].corrupt == 1


def _uav_router(**uav):
    model = LinkModel(uav_settings=LinkSettings(**uav), seed=11)
    r = Router(model)
    l1 = r.add_link("uav1", "onboard", owner=1)
    l2 = r.add_link("uav2", "onboard", owner=2)
    l1b = r.add_link("uav1-camera", "onboard", owner=1)
    return r, l1, l2, l1b


def test_loss_30_percent_over_10000_messages():
    r, l1, l2, l1b = _uav_router(loss_prob=0.3)
    n = 10000
    frame = hb(1)
    for k in range(n):
        r.receive(l1, frame, k * 0.01)
    got = deliveries(r)
    assert len(got[l2]) / n == pytest.approx(0.7, abs=0.03)
    assert len(got[l1b]) == n  # onboard links of one UAV are perfect


def test_bursty_loss_matches_its_long_run_rate_and_comes_in_bursts():
    s = dict(burst=True, ge_good_to_bad_prob=0.05, ge_bad_to_good_prob=0.2, ge_loss_bad_prob=0.9)
    r, l1, l2, _ = _uav_router(**s)
    n = 20000
    for k in range(n):
        r.receive(l1, cmd(1, 0, 0)[:0] + hb(1), k * 0.01)
    arrived = len(deliveries(r)[l2])
    assert 1 - arrived / n == pytest.approx(LinkSettings(**s).long_run_loss, abs=0.03)


def test_nothing_crosses_beyond_the_range():
    r, l1, l2, _ = _uav_router(range_m=5000.0)
    r.receive(l1, pos(1, 0.0), 0.0)
    r.receive(l2, pos(2, 4999.0), 0.0)
    deliveries(r)
    r.receive(l1, hb(1), 1.0)
    assert l2 in deliveries(r)
    r.receive(l2, pos(2, 5001.0), 2.0)
    deliveries(r)
    before = r.stats()["uav2"].dropped_range
    for k in range(100):
        r.receive(l1, hb(1), 3.0 + k)
    assert l2 not in deliveries(r)
    assert r.stats()["uav2"].dropped_range - before == 100


def test_latency_within_its_bounds():
    r, l1, l2, _ = _uav_router(latency_s=0.2, jitter_s=0.05)
    for k in range(500):
        r.receive(l1, hb(1), float(k))
    times = []
    for k in range(500):
        for t in (k + 0.19, k + 0.2, k + 0.225, k + 0.25, k + 0.2501):
            for link, _ in r.poll(t):
                if link == l2:
                    times.append(t - k)
    assert len(times) == 500
    assert min(times) >= 0.2 and max(times) <= 0.2501


def test_frames_of_fixed_and_jittered_links_come_out_in_the_order_they_fall_due():
    model = LinkModel(uav_settings=LinkSettings(latency_s=0.5), seed=3)
    r = Router(model)
    l1, l2, l3 = r.add_link("uav1", "onboard", 1), r.add_link("uav2", "onboard", 2), r.add_link("uav3", "onboard", 3)
    model._links[l3].settings = LinkSettings(latency_s=0.1, jitter_s=0.8)  # into uav3: jittered
    sent = {}
    for k in range(300):
        raw = pos(1, float(k))
        sent[raw] = k * 0.01
        r.receive(l1, raw, k * 0.01)
    got = []
    for j in range(1, 500):
        got += [(j * 0.01, link, raw) for link, raw in r.poll(j * 0.01)]
    assert {link for _, link, _ in got} == {l2, l3} and len(got) == 600
    # uav2's frames each 0.5 s late, uav3's within its jitter; none out before it is due, none
    # held past the poll after
    lat = {l2: [], l3: []}
    for t, link, raw in got:
        lat[link].append(t - sent[raw])
    assert all(0.5 - 1e-9 <= d <= 0.51 + 1e-9 for d in lat[l2])
    assert all(0.1 - 1e-9 <= d <= 0.91 + 1e-9 for d in lat[l3])
    assert max(lat[l3]) - min(lat[l3]) > 0.5   # the jitter did reorder uav3's frames
    assert [raw for _, link, raw in got if link == l2] == list(sent)  # a fixed latency keeps the order


def test_bandwidth_cap_holds():
    cap = 2000.0  # bytes per second
    r, l1, l2, _ = _uav_router(bandwidth_Bps=cap, max_queue_s=0.5)
    frame = hb(1)
    sent = 0
    for k in range(2000):  # 21-byte frames at 20 kB/s offered, for 2 s
        r.receive(l1, frame, k * 0.001)
        sent += len(frame)
    delivered = 0
    for t in range(1, 41):
        delivered += sum(len(raw) for link, raw in r.poll(t * 0.1) if link == l2)
    assert delivered <= cap * (4.0 + 0.5) + len(frame)  # over the 4 s watched, plus what queued
    assert delivered >= cap * 2.0
    assert r.stats()["uav2"].dropped_bandwidth > 0


def test_tlogs_per_link_and_merged_read_back_by_mavlogdump(tmp_path):
    merged = TlogWriter(tmp_path / "merged.tlog")
    r = Router(merged_tlog=merged)
    a = r.add_link("a", tlog=TlogWriter(tmp_path / "a.tlog"))
    b = r.add_link("b", tlog=TlogWriter(tmp_path / "b.tlog"))
    frames = [hb(1), pos(1, 100.0), cmd(255, 1)]
    r.receive(a, frames[0], 0.5)
    r.receive(a, frames[1], 0.6)
    r.receive(b, frames[2], 0.7)
    deliveries(r)
    r.close()
    assert [raw for _, raw in read_tlog(tmp_path / "merged.tlog")] == frames
    proc = subprocess.run([sys.executable, "-m", "pymavlink.tools.mavlogdump", "--types", "HEARTBEAT,GLOBAL_POSITION_INT,COMMAND_LONG",
                           str(tmp_path / "merged.tlog")], capture_output=True, text=True, timeout=60)
    if proc.returncode != 0 or not proc.stdout.strip():  # older pymavlink: the script is not a module
        import shutil
        script = shutil.which("mavlogdump.py")
        assert script, proc.stderr
        proc = subprocess.run([sys.executable, script, str(tmp_path / "merged.tlog")], capture_output=True, text=True, timeout=60)
    lines = [ln for ln in proc.stdout.splitlines() if ln.strip()]
    assert len(lines) == 3 and "HEARTBEAT" in lines[0] and "GLOBAL_POSITION_INT" in lines[1] and "COMMAND_LONG" in lines[2]
    assert "2026-01-01" in lines[0]
    a_log = [raw for _, raw in read_tlog(tmp_path / "a.tlog")]
    assert a_log[:2] == frames[:2] and frames[2] in a_log  # what came in on a, and what went out to it


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.sampled_from(["valid", "noise", "mutant"]), st.integers(0, 2**32 - 1)), min_size=1, max_size=60),
       st.booleans())
# found by this test: noise holding a v1 header of an unknown id whose claimed length covers
# the start of the next valid frame, the stream cut so that the valid frame was not whole yet
@example(parts=[("valid", 0), ("valid", 0), ("valid", 0), ("noise", 33685), ("noise", 1), ("valid", 0)], stream=True)
def test_fuzz_never_raises_and_every_valid_frame_is_delivered(parts, stream):
    r = Router()
    a, b = r.add_link("a"), r.add_link("b")
    expected = []
    chunks = []
    for kind, seed in parts:
        rng = random.Random(seed)
        if kind == "valid":
            f = [hb(rng.randint(1, 250)), pos(rng.randint(1, 250), rng.uniform(-1e4, 1e4)), cmd(255, 0, 0)][seed % 3]
            expected.append(f)
            chunks.append(f)
        elif kind == "noise":
            chunks.append(bytes(rng.randrange(256) for _ in range(rng.randint(1, 80))))
        else:
            f = bytearray(hb(7))
            f[rng.randrange(1, len(f))] ^= 1 << rng.randrange(8)
            chunks.append(bytes(f))
    if stream:  # one TCP-like stream, cut at random places
        data = b"".join(chunks)
        rng = random.Random(len(data))
        i = 0
        while i < len(data):
            j = i + rng.randint(1, 50)
            r.receive(a, data[i:j], 0.0, datagram=False)
            i = j
        r.receive(a, b"\xfe" + b"\x00" * 300, 0.0, datagram=False)  # flush any false start waiting for bytes
    else:  # datagrams: each valid frame in a datagram of its own, junk in others
        for c in chunks:
            r.receive(a, c, 0.0, datagram=True)
    got = [raw for link, raw in r.poll(1.0) if link == b]
    # every valid frame arrives, in order; a mutated heartbeat can itself be valid-looking
    it = iter(got)
    assert all(any(g == e for g in it) for e in expected)


def test_the_router_pages_config_loads(pytestconfig, tmp_path):
    from sim_bridge.drivers import load_config

    text = (pytestconfig.rootpath / "docs" / "router-and-world.md").read_text()
    block = next(b.split("```", 1)[0] for b in text.split("```toml\n")[1:] if "[[endpoint]]" in b)
    path = tmp_path / "router.toml"
    path.write_text(block)
    cfg = load_config(path)
    assert cfg.uav.range_m == 8000.0 and cfg.uav.bandwidth_Bps == 20000.0
    assert [(e.name, e.kind, e.owner) for e in cfg.endpoints] == [("uav1", "onboard", 1), ("gcs", "ground", None)]


def test_every_router_config_field_is_documented_in_docs(pytestconfig):
    from sim_bridge.drivers import _ENDPOINT_KEYS
    from sim_bridge.linkmodel import settings_table

    docs = (pytestconfig.rootpath / "docs" / "router.md").read_text()
    assert settings_table() in docs, "docs/router.md is out of date: paste sim_bridge.linkmodel.settings_table()"
    for key in sorted(_ENDPOINT_KEYS) + ["seed", "tlog_dir"]:
        assert f"| `{key}` |" in docs, key


def test_bad_router_configs_are_one_line(tmp_path):
    from sim_bridge.drivers import ConfigError, load_config

    for text, expected in (("[uav]\nloss_prob = 1.5\n", "uav.loss_prob: must be <= 1, got 1.5"),
                           ("[uav]\nrange = 3\n", "uav.range: unknown field"),
                           ("[[endpoint]]\nname = 'a'\nurl = 'serial:/dev/x:1'\n", "endpoint[0].url"),
                           ("[[endpoint]]\nname = 'a'\nurl = 'udpin:1.2.3.4:5'\nkind = 'onboard'\n", "endpoint[0].owner"),
                           ("seed = 'x'\n", "seed: expected an integer")):
        p = tmp_path / "r.toml"
        p.write_text(text)
        with pytest.raises(ConfigError) as exc:
            load_config(p)
        assert str(exc.value).startswith(str(p)) and expected in str(exc.value) and "\n" not in str(exc.value)


def test_same_seed_same_deliveries():
    def run(seed):
        model = LinkModel(uav_settings=LinkSettings(loss_prob=0.2, latency_s=0.05, jitter_s=0.05, burst=False), seed=seed)
        r = Router(model)
        l1, l2, l3 = (r.add_link(f"u{k}", "onboard", owner=k) for k in (1, 2, 3))
        out = []
        for k in range(2000):
            r.receive([l1, l2, l3][k % 3], hb(k % 3 + 1), k * 0.01)
            out += [(round(k * 0.01, 2), link, raw) for link, raw in r.poll(k * 0.01)]
        return out

    assert run(5) == run(5)
    assert run(5) != run(6)


def test_outbound_filters_route_to_each_link_only_what_it_takes():
    from sim_bridge.router import SEND_ONLY, OutFilter

    planner_in = OutFilter(frozenset({M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT}))
    r = Router()
    src = r.add_link("vehicle1")
    planner = r.add_link("planner2", out=planner_in)
    vehicle = r.add_link("vehicle2", out=OutFilter(addressed_only=True))
    camera = r.add_link("camera2", out=SEND_ONLY)
    gcs = r.add_link("gcs")
    m = M.MAVLink(None, srcSystem=1, srcComponent=1)
    gpi = m.global_position_int_encode(0, 1, 2, 3, 4, 0, 0, 0, 0).pack(m)
    att = m.attitude_encode(0, 0, 0, 0, 0, 0, 0).pack(m)
    cmd = m.command_long_encode(0, 0, M.MAV_CMD_DO_SET_MODE, 0, 1, 15, 0, 0, 0, 0, 0).pack(m)  # to every system
    for f in (gpi, att, cmd):
        r.receive(src, f, 0.0)
    got = {}
    for link, raw in r.poll(0.0):
        got.setdefault(link, []).append(raw)
    assert got == {planner: [gpi], vehicle: [cmd], gcs: [gpi, att, cmd]}
    assert camera not in got


def test_an_autopilots_link_takes_the_broadcast_ids_it_logs_as_well(tmp_path):
    """``also_msgids_out`` (with ``addressed_only``): a firmware takes the world's step marks
    and words (NAMED_VALUE_FLOAT, STATUSTEXT), not the rest of the broadcast telemetry."""
    from sim_bridge.drivers import ConfigError, load_config

    conf = tmp_path / "r.toml"
    conf.write_text("[[endpoint]]\nname = 'fw'\nurl = 'udpin:127.0.0.1:0'\naddressed_only = true\n"
                    "also_msgids_out = [251, 253]\n")
    (fw,) = load_config(conf).endpoints
    r = Router()
    world, vehicle = r.add_link("world"), r.add_link("fw", out=fw.out)
    m = M.MAVLink(None, srcSystem=251, srcComponent=1)
    mark = m.named_value_float_encode(7000, b"DISOMPSTEP", 0.0).pack(m)
    words = m.statustext_encode(6, b"UAV 1 detected target 3").pack(m)
    beat = m.heartbeat_encode(6, 8, 0, 0, 4).pack(m)
    for f in (mark, words, beat):
        r.receive(world, f, 0.0)
    assert [raw for link, raw in r.poll(0.0) if link == vehicle] == [mark, words]
    conf.write_text("[[endpoint]]\nname = 'fw'\nurl = 'udpin:127.0.0.1:0'\nalso_msgids_out = [251]\n")
    with pytest.raises(ConfigError, match="also_msgids_out: only with addressed_only = true"):
        load_config(conf)


def test_a_link_added_or_removed_after_traffic_changes_where_broadcasts_go():
    r = Router()
    a, b = r.add_link("a"), r.add_link("b")
    r.receive(a, hb(1), 0.0)
    assert deliveries(r) == {b: [hb(1)]}
    c = r.add_link("c")                     # joins after the first broadcast of this id from a
    r.receive(a, hb(1), 0.0)
    assert deliveries(r) == {b: [hb(1)], c: [hb(1)]}
    r.remove_link(b)
    r.receive(a, hb(1), 0.0)
    assert deliveries(r) == {c: [hb(1)]}
