"""The airframe checker: what every airframe must fly, with the autopilot, in JSBSim.

``check_airframe(name)`` runs five checks, each flown from an air start, and returns a
report whose ``ok`` is True only when every one passes:

1. trim: level flight at cruise settles (climb rate, pitch rate and airspeed steady) with
   the throttle and elevator inside their range, not saturated;
2. hold: 120 s of level flight within 5 m of the altitude and 2 m/s of the airspeed;
3. turn: a loiter tight enough to need the bank limit holds a coordinated turn at it
   (bank within the limit plus 2 deg, near the limit on average, sideslip under 3 deg,
   altitude within 10 m);
4. polyline: a five-waypoint course is flown in order with ArduPlane's acceptance, with a
   bounded cross-track error on each leg;
5. bank: every manoeuvre of :data:`MANOEUVRES` (track changes of 90 deg either way, a
   reversal, loiter entries from outside and on the circle, tighter and looser than the
   limit allows, a planner polyline), each from straight and level flight at cruise, at the
   airframe's own bank limit and at the one the SITL runs set
   (:func:`planner_roll_limit_deg`), never rolls past the limit by more than
   ``BANK_MARGIN_DEG`` and holds the altitude within 10 m.

:func:`fly_manoeuvre` flies one of them and reports its largest roll, for tests and tuning.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import partial

from .autopilot import CONTROL_HZ, NAV_EVERY, Autopilot, NavCommand, bank_limit_for_turn, turn_radius_m, waypoint_reached
from .fdm import AIRFRAMES, AircraftState, Fdm

__all__ = ["BANK_MARGIN_DEG", "CheckResult", "CheckReport", "MANOEUVRES", "ManoeuvreResult", "check_airframe",
           "fly_manoeuvre", "planner_roll_limit_deg"]

HOME = (-35.363261, 149.165230, 584.0)
ALT_AGL_M = 100.0
BANK_MARGIN_DEG = 2.0  # how far past the bank limit any manoeuvre may roll
PLANNER_STEP_M = 200.0  # the SITL planner's step and its largest turn per step
PLANNER_MAX_TURN_DEG = 45.0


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


def _every(fdm: Fdm) -> int:
    """Flight-model steps per autopilot step: the autopilot flies at CONTROL_HZ (navigation
    every NAV_EVERY of its steps), as on the vehicle."""
    return max(1, round(1.0 / (CONTROL_HZ * fdm.dt_s)))


def _fly(fdm: Fdm, ap: Autopilot, cmd: NavCommand, seconds: float, every=None):
    n = _every(fdm)
    for k in range(int(round(seconds / (fdm.dt_s * n)))):
        s = fdm.state()
        if k % NAV_EVERY == 0:  # as on the vehicle: navigation every NAV_EVERY control steps
            ap.navigate(s, cmd, fdm.dt_s * n * NAV_EVERY)
        controls = ap.stabilize(s, fdm.dt_s * n)
        if every is not None:
            every(s, controls)
        fdm.set_controls(controls)
        for _ in range(n):
            fdm.run()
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
    ok = max_bank <= lim + BANK_MARGIN_DEG and mean_bank >= lim - 5.0 and beta < 3.0 and dalt <= 10.0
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


def planner_roll_limit_deg(name: str) -> float:
    """The bank limit (deg) the SITL runs set as ROLL_LIMIT_DEG for airframe ``name``: a
    planner step of 200 m turning by at most 45 deg, flown at cruise
    (:func:`disomp_mav.turn.bank_limit_for_turn`)."""
    return bank_limit_for_turn(PLANNER_STEP_M, PLANNER_MAX_TURN_DEG, AIRFRAMES[name].cruise_airspeed_mps)


@dataclass(frozen=True)
class ManoeuvreResult:
    """One manoeuvre flown from straight and level flight at cruise: the largest |roll| (deg,
    JSBSim's attitude at every flight-model step) and altitude error (m) over it."""

    airframe: str
    manoeuvre: str
    roll_limit_deg: float
    max_roll_deg: float
    max_alt_error_m: float

    @property
    def roll_excess_deg(self) -> float:
        """How far the roll went past the limit (negative: it stayed under it)."""
        return self.max_roll_deg - self.roll_limit_deg


_FAR_M = 100000.0  # a go-to point far enough never to be reached


def _ahead(pos_ne: tuple[float, float], course_deg: float, dist_m: float) -> tuple[float, float]:
    """The point ``dist_m`` from ``pos_ne`` (metres north, east) along compass ``course_deg``."""
    c = math.radians(course_deg)
    return pos_ne[0] + dist_m * math.cos(c), pos_ne[1] + dist_m * math.sin(c)


def _here(s: AircraftState) -> tuple[float, float]:
    return s.north_m, s.east_m


def _turn_r(fdm: Fdm, ap: Autopilot) -> float:
    return turn_radius_m(fdm.airframe.cruise_airspeed_mps, ap.roll_limit_deg)


def _track_change(turn_deg: float, fdm: Fdm, ap: Autopilot, alt_m: float, every) -> None:
    """A guided go-to as ``Vehicle.goto`` makes it: the track from here to a point
    ``turn_deg`` off the current track; flown through the turn and onto the new track."""
    s, v = fdm.state(), fdm.airframe.cruise_airspeed_mps
    cmd = NavCommand(_here(s), _ahead(_here(s), s.course_deg + turn_deg, _FAR_M), alt_m, v)
    _fly(fdm, ap, cmd, math.radians(abs(turn_deg)) * _turn_r(fdm, ap) / v + 10.0, every)


def _loiter_from_outside(radius_ratio: float, fdm: Fdm, ap: Autopilot, alt_m: float, every) -> None:
    """Heading for the centre of a clockwise loiter of ``radius_ratio`` times the limit's
    turning radius, from 8 s of flight outside it; flown onto the circle."""
    s, v = fdm.state(), fdm.airframe.cruise_airspeed_mps
    radius = radius_ratio * _turn_r(fdm, ap)
    flown_r = max(radius, _turn_r(fdm, ap))  # the guidance widens a circle the limit cannot fly
    centre = _ahead(_here(s), s.course_deg, flown_r + 8.0 * v)
    cmd = NavCommand(centre, centre, alt_m, v, loiter_radius_m=radius)
    _fly(fdm, ap, cmd, 8.0 + 0.5 * math.pi * flown_r / v + 10.0, every)


def _loiter_on_circle(radius_ratio: float, fdm: Fdm, ap: Autopilot, alt_m: float, every) -> None:
    """Already on a clockwise loiter of ``radius_ratio`` times the limit's turning radius,
    flying along it: the roll into the circle."""
    s, v = fdm.state(), fdm.airframe.cruise_airspeed_mps
    radius = radius_ratio * _turn_r(fdm, ap)
    centre = _ahead(_here(s), s.course_deg + 90.0, radius)
    cmd = NavCommand(centre, centre, alt_m, v, loiter_radius_m=radius)
    _fly(fdm, ap, cmd, 0.5 * math.pi * max(radius, _turn_r(fdm, ap)) / v + 10.0, every)


_POLYLINE_TURNS_DEG = (45.0, 45.0, -45.0, -45.0, -45.0, 45.0)  # the bank reverses twice


def _polyline(fdm: Fdm, ap: Autopilot, alt_m: float, every) -> None:
    """A planner polyline: 200 m steps, each turning by 45 deg from the last, flown waypoint
    to waypoint with ArduPlane's acceptance (within a tenth of a step, or past it)."""
    s, v = fdm.state(), fdm.airframe.cruise_airspeed_mps
    course, pos, wps = s.course_deg, _here(s), []
    for turn in _POLYLINE_TURNS_DEG:
        course += turn
        pos = _ahead(pos, course, PLANNER_STEP_M)
        wps.append(pos)
    prev = _here(s)
    t_end = s.t_s + 3.0 * PLANNER_STEP_M * len(wps) / v
    n = _every(fdm)
    k = 0
    for wp in wps:
        cmd = NavCommand(prev, wp, alt_m, v)
        while fdm.state().t_s < t_end:
            s = fdm.state()
            if k % NAV_EVERY == 0:  # as on the vehicle: the waypoint checked, and navigation, at NAV_HZ
                if waypoint_reached(prev, wp, _here(s), 0.1 * PLANNER_STEP_M):
                    break
                ap.navigate(s, cmd, fdm.dt_s * n * NAV_EVERY)
            k += 1
            controls = ap.stabilize(s, fdm.dt_s * n)
            every(s, controls)
            fdm.set_controls(controls)
            for _ in range(n):
                fdm.run()
        prev = wp


_MANOEUVRES = {
    "track_right_90": partial(_track_change, 90.0),
    "track_left_90": partial(_track_change, -90.0),
    "reversal_180": partial(_track_change, 180.0),
    "loiter_outside_tight": partial(_loiter_from_outside, 0.8),
    # a little looser than the limit: the circle's own bank (atan(tan(limit) / 1.1)) is near
    # the limit, where overshooting it would pass the limit
    "loiter_outside_loose": partial(_loiter_from_outside, 1.1),
    "loiter_on_circle_tight": partial(_loiter_on_circle, 0.8),
    "loiter_on_circle_loose": partial(_loiter_on_circle, 1.1),
    "polyline": _polyline,
}
MANOEUVRES: tuple[str, ...] = tuple(_MANOEUVRES)


def fly_manoeuvre(name: str, manoeuvre: str, roll_limit_deg: float) -> ManoeuvreResult:
    """Fly ``manoeuvre`` (one of :data:`MANOEUVRES`) with airframe ``name`` at bank limit
    ``roll_limit_deg``, from 5 s of straight and level flight at cruise after an air start."""
    if manoeuvre not in _MANOEUVRES:
        raise ValueError(f"unknown manoeuvre {manoeuvre!r} (known: {', '.join(MANOEUVRES)})")
    fdm = Fdm(name, *HOME, heading_deg=0.0, alt_agl_m=ALT_AGL_M)
    ap = Autopilot(fdm.airframe, roll_limit_deg=roll_limit_deg)
    alt = HOME[2] + ALT_AGL_M
    _fly(fdm, ap, NavCommand((0.0, 0.0), (_FAR_M, 0.0), alt, fdm.airframe.cruise_airspeed_mps), 5.0)
    worst = [0.0, 0.0]

    def watch(s, _):
        worst[0] = max(worst[0], abs(s.roll_deg))
        worst[1] = max(worst[1], abs(s.alt_m - alt))

    _MANOEUVRES[manoeuvre](fdm, ap, alt, watch)
    return ManoeuvreResult(name, manoeuvre, roll_limit_deg, worst[0], worst[1])


def _check_bank(name: str) -> CheckResult:
    limits = (AIRFRAMES[name].roll_limit_deg, planner_roll_limit_deg(name))
    results = [fly_manoeuvre(name, m, lim) for lim in limits for m in MANOEUVRES]
    worst = max(results, key=lambda r: r.roll_excess_deg)
    dalt = max(r.max_alt_error_m for r in results)
    ok = worst.roll_excess_deg <= BANK_MARGIN_DEG and dalt <= 10.0
    return CheckResult("bank", ok, f"{len(MANOEUVRES)} manoeuvres at limits {limits[0]:.1f} and {limits[1]:.1f} deg: "
                                   f"roll at most {worst.roll_excess_deg:+.1f} deg past the limit (limit +{BANK_MARGIN_DEG:g}; "
                                   f"{worst.manoeuvre} at {worst.roll_limit_deg:.1f}), altitude within {dalt:.1f} m (limit 10)")


def check_airframe(name: str) -> CheckReport:
    """Run every check for one airframe (see the module docstring)."""
    if name not in AIRFRAMES:
        raise ValueError(f"unknown airframe {name!r} (known: {', '.join(AIRFRAMES)})")
    report = CheckReport(name)
    for check in (_check_trim, _check_hold, _check_turn, _check_polyline, _check_bank):
        report.results.append(check(name))
    return report
