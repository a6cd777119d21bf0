"""Simulated vehicle speed in lockstep: flight model, autopilot and MAVLink encoding.

Prints: one vehicle's speed as a multiple of real time (target >= 200x); 16 vehicles in
one process on one core, each one's multiple (target >= 10x); memory per vehicle.
The MAVLink face runs as in flight (telemetry encoded at its default rates every step);
no sockets. Run: python benchmarks/bench_vehicle.py
"""

from __future__ import annotations

import platform
import resource
import time

from vehicles.mavlink_face import VehicleMavlink
from vehicles.vehicle import Vehicle

HOME = (-35.363261, 149.165230, 584.0)


def _fleet(n: int):
    out = []
    for i in range(n):
        v = Vehicle.air_start(i + 1, "disomp_uav", HOME[0] + 0.01 * i, HOME[1], HOME[2], heading_deg=10.0 * i)
        out.append((v, VehicleMavlink(v)))
    return out


def _run(fleet, sim_s: float) -> tuple[float, int]:
    steps = int(sim_s / fleet[0][0].fdm.dt_s)
    frames = 0
    t0 = time.perf_counter()
    for _ in range(steps):
        for v, face in fleet:
            v.step()
            frames += len(face.poll(v.state.t_s))
    return time.perf_counter() - t0, frames


def main() -> None:
    print(f"machine: {platform.processor() or platform.machine()}, Python {platform.python_version()}; flight model at 100 Hz")
    one = _fleet(1)
    wall, frames = _run(one, 300.0)
    print(f"1 vehicle: 300 s of flight in {wall:.2f} s = {300.0 / wall:.0f}x real time, {frames / 300.0:.0f} MAVLink frames per flight second (target >= 200x)")
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    fleet = _fleet(16)
    rss1 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    wall, _ = _run(fleet, 60.0)
    print(f"16 vehicles in one process: 60 s of flight each in {wall:.2f} s = {60.0 / wall:.1f}x real time each (target >= 10x)")
    print(f"memory: {(rss1 - rss0) / 1024 / 16:.1f} MiB per vehicle (peak RSS growth over 16 vehicles)")


if __name__ == "__main__":
    main()
