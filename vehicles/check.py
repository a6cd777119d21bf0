"""The airframe checker: what every airframe must fly, with the autopilot, in JSBSim.

``check_airframe(name)`` runs four flights from an air start and returns a report whose
``ok`` is True only when every one passes:

1. trim: level flight at cruise settles (climb rate, pitch rate and airspeed steady) with
   the throttle and elevator inside their range, not saturated;
2. hold: 120 s of level flight within 5 m of the altitude and 2 m/s of the airspeed;
3. turn: a loiter tight enough to need the bank limit holds a coordinated turn at it
   (bank within the limit plus 3 deg, near the limit on average, sideslip under 3 deg,
   altitude within 10 m);
4. polyline: a five-waypoint course is flown in order with ArduPlane's acceptance, with a
   bounded cross-track error on each leg.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from .autopilot import Autopilot, NavCommand, turn_radius_m, waypoint_reached
from .fdm import AIRFRAMES, Fdm

__all__ = ["CheckResult", "CheckReport", "check_airframe"]

HOME = (-35.363261, 149.165230, 584.0)
ALT_AGL_M = 100.0


@dataclass(frozen=True)
class CheckResult:
    name: str
    ok: bool
    detail: str


@dataclass
class CheckReport:
    airframe: str
    results: list[CheckResult] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return bool(self.results) and all(r.ok for r in self.results)

    def __str__(self) -> str:
        lines = [f"airframe {self.airframe}: {'PASS' if self.ok else 'FAIL'}"]
        lines += [f"  {'ok  ' if r.ok else 'FAIL'} {r.name}: {r.detail}" for r in self.results]
        return "\n".join(lines)


def _new(name: str, heading_deg: float = 0.0):
    fdm = Fdm(name, *HOME, heading_deg=heading_deg, alt_agl_m=ALT_AGL_M)
    return fdm, Autopilot(fdm.airframe)


def _fly(fdm: Fdm, ap: Autopilot, cmd: NavCommand, seconds: float, every=None):
    steps = int(round(seconds / fdm.dt_s))
    for _ in range(steps):
        s = fdm.state()
        controls = ap.update(s, cmd, fdm.dt_s)
        if every is not None:
            every(s, controls)
        fdm.step(controls)
    return fdm.state()


def _check_trim(name: str) -> CheckResult:
    fdm, ap = _new(name)
    af = fdm.airframe
    alt = HOME[2] + ALT_AGL_M
    cmd = NavCommand((0.0, 0.0), (100000.0, 0.0), alt, af.cruise_airspeed_mps)
    _fly(fdm, ap, cmd, 40.0)
    samples = []
    _fly(fdm, ap, cmd, 10.0, lambda s, c: samples.append((s, c)))
    climb = max(abs(s.vd_mps) for s, _ in samples)
    q = max(abs(s.q_rad_s) for s, _ in samples)
    dv = max(abs(s.airspeed_mps - af.cruise_airspeed_mps) for s, _ in samples)
    thr = sum(c.throttle for _, c in samples) / len(samples)
    elev = sum(c.elevator for _, c in samples) / len(samples)
    ok = climb < 0.3 and q < 0.02 and dv < 0.5 and 0.02 < thr < 0.98 and abs(elev) < 0.9
    return CheckResult("trim", ok, f"at {af.cruise_airspeed_mps:g} m/s: throttle {thr:.2f}, elevator {elev:+.2f}, "
                                   f"max climb {climb:.2f} m/s, max pitch rate {q:.3f} rad/s, airspeed error {dv:.2f} m/s")


def _check_hold(name: str) -> CheckResult:
    fdm, ap = _new(name)
    af = fdm.airframe
    alt = HOME[2] + ALT_AGL_M
    cmd = NavCommand((0.0, 0.0), (0.0, 100000.0), alt, af.cruise_airspeed_mps)
    _fly(fdm, ap, cmd, 15.0)
    worst = [0.0, 0.0]

    def watch(s, _):
        worst[0] = max(worst[0], abs(s.alt_m - alt))
        worst[1] = max(worst[1], abs(s.airspeed_mps - af.cruise_airspeed_mps))

    _fly(fdm, ap, cmd, 120.0, watch)
    ok = worst[0] <= 5.0 and worst[1] <= 2.0
    return CheckResult("hold", ok, f"120 s: altitude within {worst[0]:.2f} m (limit 5), airspeed within {worst[1]:.2f} m/s (limit 2)")


def _check_turn(name: str) -> CheckResult:
    fdm, ap = _new(name)
    af = fdm.airframe
    alt = HOME[2] + ALT_AGL_M
    v = af.cruise_airspeed_mps
    lim = ap.roll_limit_deg
    radius = 0.8 * turn_radius_m(v, lim)  # tighter than the limit allows
    cmd = NavCommand((0.0, 0.0), (radius, 0.0), alt, v, loiter_radius_m=radius)
    _fly(fdm, ap, cmd, 40.0)
    banks, betas, alts = [], [], []
    _fly(fdm, ap, cmd, 30.0, lambda s, _: (banks.append(s.roll_deg), betas.append(s.beta_rad), alts.append(s.alt_m)))
    max_bank = max(abs(b) for b in banks)
    mean_bank = sum(abs(b) for b in banks) / len(banks)
    beta = math.degrees(max(abs(b) for b in betas))
    dalt = max(abs(a - alt) for a in alts)
    ok = max_bank <= lim + 3.0 and mean_bank >= lim - 5.0 and beta < 3.0 and dalt <= 10.0
    return CheckResult("turn", ok, f"limit {lim:g} deg: bank max {max_bank:.1f}, mean {mean_bank:.1f}, "
                                   f"sideslip max {beta:.2f} deg, altitude within {dalt:.1f} m")


def _check_polyline(name: str) -> CheckResult:
    fdm, ap = _new(name)
    af = fdm.airframe
    alt = HOME[2] + ALT_AGL_M
    v = af.cruise_airspeed_mps
    turn_r = turn_radius_m(v, ap.roll_limit_deg)
    leg = max(30.0 * v, 8.0 * turn_r)  # 30 s per leg, and room to settle after each turn
    wps = [(leg, 0.0), (leg, leg), (2 * leg, leg), (2 * leg, -0.5 * leg), (0.5 * leg, -leg)]
    radius = 2.0 * v
    prev = (0.0, 0.0)
    reached, worst_xtrack = [], 0.0
    path_m = sum(math.dist(a, b) for a, b in zip([prev] + wps, wps))
    t_end = fdm.state().t_s + 2.0 * path_m / v
    for i, wp in enumerate(wps):
        cmd = NavCommand(prev, wp, alt, v)
        while fdm.state().t_s < t_end:
            s = _fly(fdm, ap, cmd, 0.25)
            pos = (s.north_m, s.east_m)
            if i > 0 and len(reached) == i:  # measure after the turn onto the leg settles
                tx, ty = wp[0] - prev[0], wp[1] - prev[1]
                along = ((pos[0] - prev[0]) * tx + (pos[1] - prev[1]) * ty) / math.hypot(tx, ty)
                if along > 0.4 * math.hypot(tx, ty):
                    xt = abs((pos[0] - prev[0]) * ty - (pos[1] - prev[1]) * tx) / math.hypot(tx, ty)
                    worst_xtrack = max(worst_xtrack, xt)
            if waypoint_reached(prev, wp, pos, radius):
                reached.append(i)
                break
        prev = wp
    ok = reached == list(range(len(wps))) and worst_xtrack < 10.0
    return CheckResult("polyline", ok, f"reached {len(reached)}/{len(wps)} waypoints in order; "
                                       f"cross-track error on the second half of each leg <= {worst_xtrack:.1f} m (limit 10)")


def check_airframe(name: str) -> CheckReport:
    """Run every check for one airframe (see the module docstring)."""
    if name not in AIRFRAMES:
        raise ValueError(f"unknown airframe {name!r} (known: {', '.join(AIRFRAMES)})")
    report = CheckReport(name)
    for check in (_check_trim, _check_hold, _check_turn, _check_polyline):
        report.results.append(check(name))
    return report
