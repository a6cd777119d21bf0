"""Router throughput and latency on loopback, side by side with MAVProxy.

Eight endpoints: one source sends MAVLink SYSTEM_TIME frames (stamped with the send time)
as fast as it can for a few seconds; the router forwards each to the seven others. The
same traffic goes through `disomp router` and through MAVProxy (`pip install mavproxy`),
each in its own process. Printed: frames in per second, frames out per second (x7), and
the p50/p99 latency seen by one receiver. Run: python benchmarks/bench_router.py
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import statistics
import subprocess
import sys
import threading
import time

from pymavlink.dialects.v20 import ardupilotmega as M

SECONDS = 4.0
N_OUT = 7


def _free_ports(n: int) -> list[int]:
    socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(n)]
    for s in socks:
        s.bind(("127.0.0.1", 0))
    ports = [s.getsockname()[1] for s in socks]
    for s in socks:
        s.close()
    return ports


def _measure(src_port: int, out_ports: list[int], warmup_s: float = 1.0, rate_per_s: float | None = None,
             per_datagram: int = 1) -> dict:
    receivers = []
    for p in out_ports:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
        s.bind(("127.0.0.1", p))
        s.settimeout(0.2)
        receivers.append(s)
    mav = M.MAVLink(None, srcSystem=1, srcComponent=1)
    src = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    latencies, counts = [], [0] * len(receivers)
    done = threading.Event()

    def receive(k):
        rx = M.MAVLink(None)
        s = receivers[k]
        while not done.is_set():
            try:
                data = s.recv(65535)
            except (socket.timeout, OSError):
                continue
            msgs = rx.parse_buffer(data) or []  # a router may pack several frames in a datagram
            counts[k] += len(msgs)
            if k == 0 and msgs:
                now = time.perf_counter()
                latencies.extend(now - m.time_unix_usec / 1e6 for m in msgs)

    threads = [threading.Thread(target=receive, args=(k,), daemon=True) for k in range(min(2, len(receivers)))]
    for t in threads:
        t.start()
    # warm up (lets MAVProxy learn its master, lets both settle)
    t_end = time.perf_counter() + warmup_s
    while time.perf_counter() < t_end:
        src.sendto(mav.system_time_encode(int(time.perf_counter() * 1e6), 0).pack(mav), ("127.0.0.1", src_port))
        time.sleep(0.001)
    time.sleep(0.3)
    latencies.clear()
    counts[:] = [0] * len(counts)
    sent = 0
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < SECONDS:
        for _ in range(20):
            stamp = int(time.perf_counter() * 1e6)
            src.sendto(b"".join(mav.system_time_encode(stamp, 0).pack(mav) for _ in range(per_datagram)), ("127.0.0.1", src_port))
            sent += per_datagram
        if rate_per_s is None:
            time.sleep(0)  # give the receivers their turn
        else:
            lag = t0 + sent / rate_per_s - time.perf_counter()
            if lag > 0:
                time.sleep(lag)
    elapsed = time.perf_counter() - t0
    time.sleep(0.5)
    done.set()
    for t in threads:
        t.join()
    for s in receivers:
        s.close()
    src.close()
    lat = sorted(latencies)
    return {
        "offered_per_s": sent / elapsed,
        "in_per_s": counts[0] / elapsed,
        "out_per_s": counts[0] / elapsed * N_OUT,
        "p50_ms": 1000 * statistics.median(lat) if lat else float("nan"),
        "p99_ms": 1000 * lat[int(0.99 * (len(lat) - 1))] if lat else float("nan"),
    }


def _run(cmd: list[str]) -> subprocess.Popen:
    return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, stdin=subprocess.DEVNULL,
                            start_new_session=True)


def _stop(proc: subprocess.Popen) -> None:
    try:
        os.killpg(proc.pid, signal.SIGINT)
        proc.wait(timeout=10)
    except (ProcessLookupError, subprocess.TimeoutExpired):
        os.killpg(proc.pid, signal.SIGKILL)


def main() -> None:
    results = {}
    ports = _free_ports(1 + N_OUT)
    src, outs = ports[0], ports[1:]
    disomp = shutil.which("disomp")
    cmd = ([disomp] if disomp else [sys.executable, "-m", "sim_bridge.cli"]) + ["router", "--no-gcs", "--udpin", f"src=127.0.0.1:{src}"]
    cmd += [a for k, p in enumerate(outs) for a in ("--udpout", f"out{k}=127.0.0.1:{p}")]
    proc = _run(cmd)
    time.sleep(2.0)
    try:
        results["disomp router"] = _measure(src, outs)
        results["disomp router, 10 frames per source datagram"] = _measure(src, outs, warmup_s=0.5, per_datagram=10)
        results["disomp router, 2000/s"] = _measure(src, outs, warmup_s=0.5, rate_per_s=2000.0)
    finally:
        _stop(proc)
    mavproxy = shutil.which("mavproxy.py")
    if mavproxy:
        ports = _free_ports(1 + N_OUT)
        src, outs = ports[0], ports[1:]
        cmd = [sys.executable, mavproxy, "--master", f"udpin:127.0.0.1:{src}", "--daemon", "--non-interactive", "--nowait",
               "--state-basedir", "/tmp", "--streamrate", "-1"] + [a for p in outs for a in ("--out", f"udpout:127.0.0.1:{p}")]
        proc = _run(cmd)
        time.sleep(4.0)
        try:
            results["MAVProxy"] = _measure(src, outs, warmup_s=2.0)
            results["MAVProxy, 10 frames per source datagram"] = _measure(src, outs, warmup_s=0.5, per_datagram=10)
            results["MAVProxy, 2000/s"] = _measure(src, outs, warmup_s=0.5, rate_per_s=2000.0)
        finally:
            _stop(proc)
    else:
        print("MAVProxy not installed (pip install mavproxy): only our router measured")
    print(f"8 endpoints on 127.0.0.1 (1 source, {N_OUT} receivers), {SECONDS:g} s of SYSTEM_TIME frames as fast as one "
          "Python sender can (or at 2000/s), on the same two cores as the router")
    print("| router | offered (frames/s) | routed in (frames/s) | delivered out (frames/s) | latency p50 (ms) | p99 (ms) |")
    print("|---|---:|---:|---:|---:|---:|")
    for name, r in results.items():
        print(f"| {name} | {r['offered_per_s']:.0f} | {r['in_per_s']:.0f} | {r['out_per_s']:.0f} | {r['p50_ms']:.2f} | {r['p99_ms']:.2f} |")
    if "MAVProxy" in results:
        a, b = results["disomp router"], results["MAVProxy"]
        print(f"ratio disomp / MAVProxy, frames routed: {a['in_per_s'] / max(b['in_per_s'], 1e-9):.1f}x")


if __name__ == "__main__":
    main()
