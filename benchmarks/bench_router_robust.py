"""The router under hostile and broken input: what it loses, what it survives.

Parts (``--part`` to run one):

- ``fuzz``: 10^6 frames through the router core in memory, half valid (heartbeats,
  positions, commands) and half mutated (bytes flipped, cut, inserted, the length changed),
  in datagrams of 1-8 frames. Printed: exceptions (must be 0), valid frames lost (must be
  0), and the memory the core holds after it (tracemalloc).
- ``udp``: the same mix sent over loopback UDP to a ``disomp router`` process at 20,000
  frames/s for 5 s; printed: the share of valid frames that did not come out the other side.
- ``disk``: a tlog on ``/dev/full``; the router says so once and routes on (frames routed).
- ``tcp``: 10,000 TCP connects and disconnects to a router process whose file limit is 256;
  printed: whether it still routes afterwards, and its open descriptors.
- ``spoof``: targeted frames per second to one vehicle, normally and after 100,000 spoofed
  systems were heard on a ground link, the best of five alternating rounds each; printed: the
  ratio (goal: within 2x).

Run: python benchmarks/bench_router_robust.py [--part fuzz|udp|disk|tcp|spoof]
"""

from __future__ import annotations

import argparse
import json
import os
import random
import resource
import socket
import subprocess
import sys
import tempfile
import threading
import time
import tracemalloc
from collections import Counter
from pathlib import Path

from pymavlink.dialects.v20 import ardupilotmega as M

from disomp_mav.mavlink.tlog import TlogWriter
from sim_bridge.router import Router

LAT0, LON0 = -35.363261, 149.165230


def _mav(sysid, compid):
    return M.MAVLink(None, srcSystem=sysid, srcComponent=compid)


def _valid(rng: random.Random) -> bytes:
    k = rng.randrange(3)
    if k == 0:
        m = _mav(rng.randint(1, 250), 1)
        return m.heartbeat_encode(1, 3, 0, 0, 0).pack(m)
    if k == 1:
        m = _mav(rng.randint(1, 250), 1)
        return m.global_position_int_encode(rng.randrange(2**32), int(LAT0 * 1e7) + rng.randint(-10**5, 10**5),
                                            int(LON0 * 1e7), 0, 0, 0, 0, 0, 0).pack(m)
    m = _mav(255, 190)
    return m.command_long_encode(0, 0, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(m)


def _mutant(rng: random.Random) -> bytes:
    f = bytearray(_valid(rng))
    for _ in range(rng.randint(1, 4)):
        kind = rng.randrange(4)
        i = rng.randrange(len(f)) if f else 0
        if kind == 0 and f:
            f[i] = rng.randrange(256)
        elif kind == 1:
            del f[i:]
        elif kind == 2:
            f[i:i] = rng.randbytes(rng.randint(1, 8))
        elif len(f) > 1:
            f[1] = rng.randrange(256)
    return bytes(f)


def _datagrams(rng: random.Random, n_frames: int):
    """(datagram, its valid frames, its frame count) with about half the frames valid."""
    made = 0
    while made < n_frames:
        parts, valid = [], []
        for _ in range(rng.randint(1, 8)):
            if rng.random() < 0.5:
                f = _valid(rng)
                valid.append(f)
            else:
                f = _mutant(rng)
            parts.append(f)
        made += len(parts)
        yield b"".join(parts), valid, len(parts)


def part_fuzz(n: int = 1_000_000) -> bool:
    rng = random.Random(1)
    r = Router()
    a, b = r.add_link("in"), r.add_link("out")
    tracemalloc.start()
    before = tracemalloc.get_traced_memory()[0]
    errors = lost = valid_n = 0
    t0 = time.perf_counter()
    for data, valid, _ in _datagrams(rng, n):
        try:
            r.receive(a, data, 0.0, datagram=True)
            got = Counter(raw for link, raw in r.poll(1.0) if link == b)
        except Exception:  # noqa: BLE001 - counted: must be none
            errors += 1
            continue
        for v in valid:
            valid_n += 1
            if got[v]:
                got[v] -= 1
            else:
                lost += 1
    wall = time.perf_counter() - t0
    held = tracemalloc.get_traced_memory()[0] - before
    tracemalloc.stop()
    st = r.stats()["in"]
    print(f"fuzz: {n:,} frames ({valid_n:,} valid) in {wall:.1f} s; exceptions {errors}; valid frames lost {lost}; "
          f"corrupt {st.corrupt:,}, seen systems {r.seen_count(a)}; memory held {held / 2**20:.1f} MiB")
    return errors == 0 and lost == 0


def _free_port(kind=socket.SOCK_DGRAM) -> int:
    s = socket.socket(socket.AF_INET, kind)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def _start_router(args: list[str], limit_fds: int | None = None):
    ports_file = Path(tempfile.mkdtemp()) / "ports.json"

    def pre():
        if limit_fds:
            resource.setrlimit(resource.RLIMIT_NOFILE, (limit_fds, limit_fds))

    proc = subprocess.Popen([sys.executable, "-m", "sim_bridge.cli", "router", "--no-gcs", "--ports-file", str(ports_file), *args],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, preexec_fn=pre)
    t_end = time.monotonic() + 20
    while time.monotonic() < t_end and not ports_file.exists():
        time.sleep(0.05)
    return proc, json.loads(ports_file.read_text())


def _stop(proc) -> str:
    proc.terminate()
    try:
        _, err = proc.communicate(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()
        _, err = proc.communicate()
    return err


def part_udp(rate: float = 20_000.0, seconds: float = 5.0) -> bool:
    """The datagrams are built first, so the sender does nothing but paced ``sendto``; a thread
    only collects what comes out, and the frames are counted after the run."""
    rng = random.Random(2)
    plan = list(_datagrams(rng, int(rate * seconds)))
    proc, ports = _start_router(["--udpin", "src=127.0.0.1:0", "--udpin", "dst=127.0.0.1:0"])
    try:
        tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        rx.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 << 20)
        rx.bind(("127.0.0.1", 0))
        rx.settimeout(0.2)
        rx.sendto(_valid(random.Random(0)), ("127.0.0.1", ports["dst"]))  # the router learns where dst is
        time.sleep(0.3)
        received: list[bytes] = []
        done = threading.Event()

        def collect():
            quiet_since = None
            while True:
                try:
                    received.append(rx.recv(65535))
                    quiet_since = None
                except socket.timeout:
                    if done.is_set():
                        quiet_since = quiet_since or time.monotonic()
                        if time.monotonic() - quiet_since > 1.0:
                            return

        reader = threading.Thread(target=collect, daemon=True)
        reader.start()
        frames = 0
        t0 = time.perf_counter()
        dst = ("127.0.0.1", ports["src"])
        for data, _, count in plan:
            tx.sendto(data, dst)
            frames += count
            ahead = frames / rate - (time.perf_counter() - t0)
            if ahead > 0.001:
                time.sleep(ahead)
        wall = time.perf_counter() - t0
        done.set()
        reader.join(timeout=10)
        sent = Counter(f for _, valid, _ in plan for f in valid)
        got = Counter(f for data in received for f in _split(data))
        lost = sum(max(0, n - got[f]) for f, n in sent.items())
        total = sum(sent.values())
        print(f"udp: {total:,} valid frames (of {frames:,}) sent at {frames / wall:,.0f} frames/s "
              f"in {len(plan):,} datagrams; lost {lost:,} ({100 * lost / total:.2f}%)")
        return lost == 0
    finally:
        _stop(proc)


def _split(data: bytes) -> list[bytes]:
    from disomp_mav.mavlink.framing import Framer

    return [fr.raw for fr in Framer().feed(data, datagram=True)]


def part_disk() -> bool:
    r = Router()
    a = r.add_link("a", tlog=TlogWriter("/dev/full", flush_every_s=0.0))
    b = r.add_link("b")
    rng = random.Random(3)
    routed = 0
    for k in range(10_000):
        r.receive(a, _valid(rng), k * 0.01)
        routed += sum(1 for link, _ in r.poll(k * 0.01) if link == b)
    print(f"disk: tlog on /dev/full; routed {routed:,} of 10,000; warnings: {r.warnings}")
    return routed == 10_000 and len(r.warnings) == 1


def part_tcp(n: int = 10_000, limit: int = 256) -> bool:
    proc, ports = _start_router(["--tcp", f"t=127.0.0.1:{_free_port(socket.SOCK_STREAM)}", "--udpin", "u=127.0.0.1:0"],
                                limit_fds=limit)
    try:
        t0 = time.perf_counter()
        failures = 0
        for k in range(n):
            try:
                c = socket.create_connection(("127.0.0.1", ports["t"]), timeout=5)
                c.close()
            except OSError:
                failures += 1
        wall = time.perf_counter() - t0
        time.sleep(0.5)
        fds = len(os.listdir(f"/proc/{proc.pid}/fd"))
        # does it still route? a client connects and hears a heartbeat sent to the udp endpoint
        c = socket.create_connection(("127.0.0.1", ports["t"]), timeout=5)
        time.sleep(0.3)
        u = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        m = _mav(1, 1)
        hb = m.heartbeat_encode(1, 3, 0, 0, 0).pack(m)
        c.settimeout(3.0)
        heard = b""
        for _ in range(10):
            u.sendto(hb, ("127.0.0.1", ports["u"]))
            try:
                heard += c.recv(4096)
            except socket.timeout:
                pass
            if hb in heard:
                break
        alive = proc.poll() is None
        print(f"tcp: {n:,} connects and disconnects in {wall:.1f} s under a file limit of {limit} ({failures} refused); "
              f"router alive {alive}, open descriptors {fds}, still routes {hb in heard}")
        return alive and hb in heard
    finally:
        _stop(proc)


def part_spoof(n_systems: int = 100_000, n_frames: int = 100_000) -> bool:
    def targeted_rate(r, src, target_frames):
        t0 = time.perf_counter()
        for f in target_frames:
            r.receive(src, f, 0.0)
            r.poll(1.0)
        return len(target_frames) / (time.perf_counter() - t0)

    g = _mav(255, 190)
    cmds = [g.command_long_encode(2, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(g) for _ in range(n_frames)]

    def fresh():
        r = Router()
        gcs, flood = r.add_link("gcs"), r.add_link("flood")
        v1, v2 = r.add_link("v1", "onboard", owner=1), r.add_link("v2", "onboard", owner=2)
        for link, sysid in ((v1, 1), (v2, 2)):
            m = _mav(sysid, 1)
            r.receive(link, m.heartbeat_encode(1, 3, 0, 0, 0).pack(m), 0.0)
        r.poll(1.0)
        return r, gcs, flood

    r0, gcs0, _ = fresh()
    r, gcs, flood = fresh()
    for k in range(n_systems):
        m = _mav(3 + k % 240, (k // 240) % 256)
        r.receive(flood, m.heartbeat_encode(1, 3, 0, 0, 0).pack(m), 0.0)
        if k % 1000 == 0:
            r.poll(1.0)
    r.poll(1.0)
    # alternate the two, five rounds each, and keep each one's best: a warm-up or a busy
    # moment of the machine then weighs on neither
    normal = spoofed = 0.0
    for part in range(5):
        chunk = cmds[part::5]
        normal = max(normal, targeted_rate(r0, gcs0, chunk))
        spoofed = max(spoofed, targeted_rate(r, gcs, chunk))
    print(f"spoof: targeted frames {normal:,.0f}/s normally, {spoofed:,.0f}/s after {n_systems:,} spoofed systems "
          f"(ratio {normal / spoofed:.2f}; seen on the flooding link {r.seen_count(flood)}, not learnt "
          f"{r.stats()['flood'].unlearnt:,})")
    return normal / spoofed <= 2.0


PARTS = {"fuzz": part_fuzz, "udp": part_udp, "disk": part_disk, "tcp": part_tcp, "spoof": part_spoof}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--part", choices=sorted(PARTS), action="append")
    args = ap.parse_args(argv)
    print(f"machine: {os.uname().machine}, {os.cpu_count()} cores, Python {sys.version.split()[0]}")
    ok = True
    for name in args.part or list(PARTS):
        ok = PARTS[name]() and ok
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
