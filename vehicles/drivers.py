"""Drivers for a vehicle: the lockstep and realtime loops around its MAVLink face.

The vehicle and its MAVLink face know no sockets and no clock (DESIGN.md section 3); these
loops feed them. ``run_lockstep`` advances virtual time as fast as the CPU allows;
``run_realtime`` paces virtual time to the wall clock times ``speedup`` with the shared
:class:`disomp_mav.mavlink.clock.Pacer`, which says so when it falls behind. Links come from
:func:`disomp_mav.mavlink.links.open_link` (UDP, TCP or serial).
"""

from __future__ import annotations

from disomp_mav.mavlink.clock import Pacer

from .mavlink_face import VehicleMavlink
from .vehicle import Vehicle

__all__ = ["run_lockstep", "run_realtime"]


def _step(vehicle: Vehicle, face: VehicleMavlink, link, now_s: float) -> None:
    if link is not None:
        for data in link.recv_all():
            face.receive(data, now_s, datagram=link.datagram)
    vehicle.step()
    frames = face.poll(now_s)
    if link is not None:
        link.send(frames)


def run_lockstep(vehicle: Vehicle, face: VehicleMavlink, seconds: float, link=None) -> float:
    """Fly ``seconds`` of virtual time as fast as the CPU allows; returns the virtual time."""
    steps = int(round(seconds / vehicle.fdm.dt_s))
    for _ in range(steps):
        _step(vehicle, face, link, vehicle.state.t_s)
    return vehicle.state.t_s


def run_realtime(vehicle: Vehicle, face: VehicleMavlink, link, speedup: float = 1.0,
                 seconds: float | None = None, stop=None, report=None, report_every_s: float = 10.0,
                 pacer: Pacer | None = None, t_offset_s: float = 0.0) -> float:
    """Fly paced to the wall clock times ``speedup`` until ``seconds`` of flight pass or
    ``stop()`` is true; returns the flight time. ``report(vehicle)`` is called every
    ``report_every_s`` of flight.

    With a ``pacer`` shared with other processes, the vehicle's clock is that pacer's
    virtual time: its face sees ``t_offset_s`` plus its own flight time (a vehicle that
    starts at virtual time 100 s passes ``t_offset_s=100``), and it flies to keep up with it.
    """
    pacer = pacer or Pacer(speedup, name=f"vehicle {vehicle.sysid}")
    dt = vehicle.fdm.dt_s
    t0 = vehicle.state.t_s
    pacer.sleep_until(t_offset_s + t0)  # a vehicle started ahead of its time waits for it
    next_report = t0
    while (seconds is None or vehicle.state.t_s - t0 < seconds) and not (stop and stop()):
        flown = vehicle.state.t_s
        now = t_offset_s + flown
        _step(vehicle, face, link, now)
        if report is not None and flown >= next_report:
            report(vehicle)
            next_report = flown + report_every_s
        pacer.sleep_until(now + dt)
    return vehicle.state.t_s
