"""Autopilot: L1 lateral guidance, altitude and airspeed control, attitude loops.

Frames: local metres north/east of home (as :class:`vehicles.fdm.AircraftState`), compass
headings, altitude AMSL. The guidance laws are ArduPilot's (AP_L1_Control): a lateral
acceleration ``K_L1 V^2 / L1 sin(Nu)`` toward a point L1 ahead on the track, or onto a
loiter circle, turned into a bank angle ``atan(a / g)`` and clamped to ``roll_limit_deg``.

The bank limit is what makes the aircraft respect a planner's turn-angle limit. A planner
step of length d at speed V with at most phi_max of heading change per step needs a
turning radius of at least R = d / (2 sin(phi_max / 2)); a coordinated turn at bank b has
R = V^2 / (g tan b), so the bank limit is

    b_max = atan(V^2 / (g R)) = atan(2 V^2 sin(phi_max / 2) / (g d))

(:func:`disomp_mav.turn.bank_limit_for_turn`, the one place every command takes it from). The
closed loop needs a margin below it: the roll response
lags, and L1 guidance overshoots a corner slightly, so ``margin_ratio`` (default 0.1) of it
is taken off, and the tests check the heading change per step stays within phi_max plus a
stated tolerance.

The bank demand is flown by two loops, as ArduPilot's roll controller does: the bank error
asks for a roll rate (error / ``roll_tau_s``, at most ``roll_rate_max_deg_s``), and a rate
loop (feed-forward, proportional and integral on the Euler roll rate) turns it into
aileron. The roll then closes on the clamped demand exponentially, at a rate the airframe
can stop, so a turn banks to the limit without passing it (the airframe checker's bank
check measures by how much, in every manoeuvre). The pitch loop adds the elevator a level
turn needs at load factor n = 1 / cos(bank) and damps pitch rate about the turn's own.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from disomp_mav.turn import G_MPS2, bank_limit_for_turn

from .fdm import Airframe, AircraftState, Controls

__all__ = ["Autopilot", "NavCommand", "bank_limit_for_turn", "turn_radius_m", "waypoint_reached", "G_MPS2", "CONTROL_HZ", "NAV_HZ", "NAV_EVERY"]

CONTROL_HZ = 50.0  # the autopilot's loop, ArduPlane's main loop rate; the flight model steps faster and holds its commands
NAV_HZ = 10.0      # navigation (L1, altitude, airspeed) within it, as ArduPlane's navigate and update_alt
NAV_EVERY = max(1, round(CONTROL_HZ / NAV_HZ))  # control steps per navigation step


def turn_radius_m(airspeed_mps: float, bank_deg: float) -> float:
    """Radius of a coordinated level turn at ``bank_deg``: V^2 / (g tan b)."""
    return airspeed_mps**2 / (G_MPS2 * math.tan(math.radians(bank_deg)))


class NavCommand(NamedTuple):
    """What to fly: a track from ``prev`` to ``next`` (metres N/E from home), or a loiter.

    ``loiter_radius_m`` > 0 circles ``next`` clockwise, < 0 counter-clockwise; 0 follows
    the track prev -> next.
    """

    prev_ne: tuple[float, float]
    next_ne: tuple[float, float]
    alt_m: float
    airspeed_mps: float
    loiter_radius_m: float = 0.0


def _cross(ax: float, ay: float, bx: float, by: float) -> float:
    return ax * by - ay * bx


class Autopilot:
    """Turns a :class:`NavCommand` and the aircraft state into surface commands."""

    def __init__(self, airframe: Airframe, roll_limit_deg: float | None = None, l1_period_s: float = 15.0, l1_damping: float = 0.75):
        self.af = airframe
        self.roll_limit_deg = airframe.roll_limit_deg if roll_limit_deg is None else roll_limit_deg
        self.l1_period_s = l1_period_s
        self.l1_damping = l1_damping
        self._thr_i = 0.0
        self._pitch_i = 0.0
        self._roll_i = 0.0
        self.bank_cmd_deg = 0.0
        self.pitch_cmd_deg = 0.0
        self.pitch_limits_deg = (-15.0, 20.0)  # PTCH_LIM_MIN_DEG, PTCH_LIM_MAX_DEG
        self.roll_tau_s = airframe.roll_tau_s                # RLL2SRV_TCONST
        self.roll_rate_max_deg_s = airframe.roll_rate_max_deg_s  # RLL2SRV_RMAX (0: no limit)
        self.trim_throttle = airframe.trim_throttle          # TRIM_THROTTLE / 100
        self.throttle_limits = (0.0, 1.0)                    # THR_MIN, THR_MAX / 100
        self.throttle_cmd = airframe.trim_throttle           # the last navigation step's
        self._nav_dt_s = 0.1

    # ------------------------------------------------------------------ lateral

    def _l1_dist(self, speed: float) -> float:
        return max(1.0, self.l1_damping * self.l1_period_s * speed / math.pi)

    def lateral_accel(self, s: AircraftState, cmd: NavCommand) -> float:
        """Demanded lateral acceleration (m/s^2, positive to the right)."""
        vx, vy = s.vn_mps, s.ve_mps
        speed = max(math.hypot(vx, vy), 1.0)
        l1 = self._l1_dist(speed)
        k_l1 = 4.0 * self.l1_damping**2
        px, py = s.north_m, s.east_m
        if cmd.loiter_radius_m != 0.0:
            return self._loiter(px, py, vx, vy, speed, l1, k_l1, cmd)
        ax, ay = cmd.prev_ne
        bx, by = cmd.next_ne
        abx, aby = bx - ax, by - ay
        ab_len = math.hypot(abx, aby)
        if ab_len < 1e-3:  # no track: head straight for the point
            abx, aby, ab_len = bx - px, by - py, max(math.hypot(bx - px, by - py), 1e-3)
            ax, ay = px, py
        ux, uy = abx / ab_len, aby / ab_len
        awx, awy = px - ax, py - ay
        wp_a_dist = math.hypot(awx, awy)
        along = awx * ux + awy * uy
        if wp_a_dist > l1 and along / max(wp_a_dist, 1.0) < -0.7071:
            # far behind the segment's start: fly to the start
            nu = math.atan2(_cross(vx, vy, -awx, -awy), vx * -awx + vy * -awy)
        elif along > ab_len + speed * 3.0:
            # past the end: fly back to it
            bwx, bwy = px - bx, py - by
            nu = math.atan2(_cross(vx, vy, -bwx, -bwy), vx * -bwx + vy * -bwy)
        else:
            xtrack_err = _cross(awx, awy, ux, uy)
            nu2 = math.atan2(_cross(vx, vy, ux, uy), vx * ux + vy * uy)
            nu1 = math.asin(max(-0.7071, min(0.7071, xtrack_err / l1)))
            nu = nu1 + nu2
        nu = max(-math.pi / 2, min(math.pi / 2, nu))
        # In a north/east frame a positive cross product is a turn to the right.
        return k_l1 * speed * speed / l1 * math.sin(nu)

    def _loiter(self, px, py, vx, vy, speed, l1, k_l1, cmd: NavCommand) -> float:
        cx, cy = cmd.next_ne
        # As ArduPlane: never ask for a tighter circle than the bank limit can fly.
        radius = max(abs(cmd.loiter_radius_m), turn_radius_m(speed, self.roll_limit_deg))
        direction = 1.0 if cmd.loiter_radius_m > 0 else -1.0  # +1 clockwise (right turns)
        awx, awy = px - cx, py - cy
        dist = max(math.hypot(awx, awy), 0.1)
        ux, uy = awx / dist, awy / dist
        # capture: L1 toward the centre
        xtrack_cap = _cross(ux, uy, vx, vy)
        ltrack_cap = -(vx * ux + vy * uy)
        nu = max(-math.pi / 2, min(math.pi / 2, math.atan2(xtrack_cap, ltrack_cap)))
        acc_cap = k_l1 * speed * speed / l1 * math.sin(nu)
        # circle: PD on the radial error plus the centripetal term
        omega = 2.0 * math.pi / self.l1_period_s
        kx, kv = omega * omega, 2.0 * self.l1_damping * omega
        xtrack_vel_circ = -ltrack_cap
        xtrack_err_circ = dist - radius
        acc_pd = (xtrack_err_circ * kx + xtrack_vel_circ * kv) * direction
        vel_tangent = xtrack_cap * direction
        if ltrack_cap < 0.0 and vel_tangent < 0.0:
            acc_pd = max(acc_pd, 0.0)
        acc_ctr = vel_tangent * vel_tangent / max(0.5 * radius, radius + xtrack_err_circ)
        acc_circ = direction * (acc_pd + acc_ctr)
        if xtrack_err_circ > 0.0 and direction * acc_cap < direction * acc_circ:
            return acc_cap
        return acc_circ

    # ------------------------------------------------------------------ all loops

    def _aileron(self, s: AircraftState, phi: float, theta: float, dt_s: float) -> float:
        """Aileron that flies ``bank_cmd_deg``: bank error -> limited roll-rate demand -> rate loop."""
        af = self.af
        rate_max = math.radians(self.roll_rate_max_deg_s) if self.roll_rate_max_deg_s > 0 else math.inf
        rate_cmd = max(-rate_max, min(rate_max, (math.radians(self.bank_cmd_deg) - phi) / self.roll_tau_s))
        # Euler roll rate, not body p: in a steady turn p = -psi_dot sin(theta), not zero, and
        # the integrator would hold a bank error to cancel it.
        phi_dot = s.p_rad_s + (s.q_rad_s * math.sin(phi) + s.r_rad_s * math.cos(phi)) * math.tan(theta)
        rate_err = rate_cmd - phi_dot
        # The integrator holds the aileron trim (torque, the overbanking of a steep turn); it
        # sees a rate error the moment the roll creeps past the demand, where a bank-error
        # integrator would still be winding the other way from the roll-in. It pauses while
        # the demand is at the rate limit: that error is the roll-in's lag, not a trim.
        if abs(rate_cmd) < rate_max:
            self._roll_i = max(-0.3, min(0.3, self._roll_i + af.roll_rate_ki * rate_err * dt_s))
        return af.roll_rate_ff * rate_cmd + af.roll_rate_kp * rate_err + self._roll_i

    def _pitch_demand(self, s: AircraftState, cmd: NavCommand) -> float:
        """Climb rate demand (m/s) that holds ``cmd.alt_m``, flown by the pitch demand
        ``pitch_cmd_deg`` (ArduPlane's TECS pitch output)."""
        af = self.af
        v = max(s.airspeed_mps, 1.0)
        climb_cmd = max(-3.0, min(3.0, 0.25 * (cmd.alt_m - s.alt_m)))
        climb = -s.vd_mps
        gamma_cmd = math.degrees(math.asin(max(-0.5, min(0.5, climb_cmd / v))))
        self._pitch_i = max(-8.0, min(8.0, self._pitch_i + af.climb_ki * (climb_cmd - climb) * self._nav_dt_s))
        lo, hi = self.pitch_limits_deg
        self.pitch_cmd_deg = max(lo, min(hi, gamma_cmd + self._pitch_i + af.climb_kp * (climb_cmd - climb)))
        return climb_cmd

    def _elevator(self, s: AircraftState, phi: float, theta: float) -> float:
        """Elevator that flies ``pitch_cmd_deg`` in a turn."""
        af = self.af
        v = max(s.airspeed_mps, 1.0)
        # A level turn at bank phi needs load factor n = 1 / cos(phi): the extra lift is extra
        # angle of attack, held by elevator (per g, scaling as 1 / V^2), not by pitch attitude,
        # which hardly changes. The nose also pitches at g tan(phi) sin(phi) cos(theta) / V in
        # the turn; the damper must not fight that.
        cos_phi = max(math.cos(phi), 0.5)
        v_ratio = af.cruise_airspeed_mps / max(v, af.min_airspeed_mps)
        load_ff = af.elevator_per_g * (1.0 / cos_phi - 1.0) * v_ratio**2
        q_turn = G_MPS2 * math.tan(phi) * math.sin(phi) * math.cos(theta) / v
        # JSBSim's convention: positive elevator pitches the nose down.
        return -(af.pitch_kp * (math.radians(self.pitch_cmd_deg) - theta) - af.pitch_kd * (s.q_rad_s - q_turn) + load_ff)

    def navigate(self, s: AircraftState, cmd: NavCommand, dt_s: float) -> None:
        """The navigation step (ArduPlane's ``navigate`` and ``update_alt``, at 10 Hz there):
        the bank demand from L1, the pitch demand from the altitude, the throttle from the
        airspeed. ``dt_s``: the time since the last one."""
        af = self.af
        self._nav_dt_s = dt_s
        acc = self.lateral_accel(s, cmd)
        lim = self.roll_limit_deg
        self.bank_cmd_deg = max(-lim, min(lim, math.degrees(math.atan(acc / G_MPS2))))
        climb_cmd = self._pitch_demand(s, cmd)
        # Airspeed by throttle.
        v_cmd = max(af.min_airspeed_mps, min(af.max_airspeed_mps, cmd.airspeed_mps))
        err = v_cmd - s.airspeed_mps
        self._thr_i = max(-0.5, min(0.5, self._thr_i + af.throttle_ki * err * dt_s))
        throttle = self.trim_throttle + af.throttle_kp * err + self._thr_i + 0.05 * climb_cmd
        lo, hi = self.throttle_limits
        self.throttle_cmd = max(lo, min(hi, throttle))

    def stabilize(self, s: AircraftState, dt_s: float) -> Controls:
        """The attitude step (ArduPlane's ``stabilize``, every loop): surfaces that fly the
        demands of the last :meth:`navigate`, and its throttle."""
        af = self.af
        phi = math.radians(s.roll_deg)
        theta = math.radians(s.pitch_deg)
        aileron = self._aileron(s, phi, theta, dt_s)
        elevator = self._elevator(s, phi, theta)
        # Yaw damper, washed out against the turn rate a coordinated turn needs, and
        # sideslip feedback. JSBSim's convention: positive rudder yaws the nose left.
        v = max(s.airspeed_mps, 1.0)
        r_coord = G_MPS2 * math.tan(phi) / v * math.cos(phi)
        rudder = af.yaw_damper * (s.r_rad_s - r_coord) - af.sideslip_k * s.beta_rad
        return Controls(aileron, elevator, rudder, self.throttle_cmd)

    def update(self, s: AircraftState, cmd: NavCommand, dt_s: float) -> Controls:
        """Both steps at once, for one control step of ``dt_s``."""
        self.navigate(s, cmd, dt_s)
        return self.stabilize(s, dt_s)


def waypoint_reached(prev_ne: tuple[float, float], next_ne: tuple[float, float], pos_ne: tuple[float, float], radius_m: float,
                     max_radius_m: float = 0.0) -> bool:
    """ArduPlane's acceptance: within ``radius_m`` of the waypoint, or past the line through
    it perpendicular to the track from ``prev_ne`` (when ``max_radius_m`` > 0, WP_MAX_RADIUS,
    only within it)."""
    dx, dy = next_ne[0] - pos_ne[0], next_ne[1] - pos_ne[1]
    if math.hypot(dx, dy) <= radius_m:
        return True
    if max_radius_m > 0 and math.hypot(dx, dy) > max_radius_m:
        return False
    tx, ty = next_ne[0] - prev_ne[0], next_ne[1] - prev_ne[1]
    if math.hypot(tx, ty) < 1e-6:
        return False
    return (pos_ne[0] - next_ne[0]) * tx + (pos_ne[1] - next_ne[1]) * ty >= 0.0
