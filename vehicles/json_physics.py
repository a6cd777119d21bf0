"""Our JSBSim airframe as the physics of a real ArduPilot SITL: its JSON interface, sans-IO.

ArduPilot SITL started with ``--model JSON:127.0.0.1`` sends one servo packet per physics
frame (``uint16 magic, uint16 frame_rate, uint32 frame_count, uint16 pwm[16]``, little
endian; magic 18458, or 29569 with 32 channels) and waits until the physics answers with one
line of JSON: the time, the IMU (body rates, specific force), the position, velocity and
attitude (ArduPilot's ``libraries/SITL/SIM_JSON.cpp``; ``reference/JSON-readme.md`` beside
the firmware in ``../shared/ardupilot`` describes it). The firmware's clock advances only by
the time the answers give, so the physics owns the clock: that is the lockstep.

    phys = JsonPhysics(fdm)                    # an air-started :class:`vehicles.fdm.Fdm`
    phys.receive("physics", packet, now_s)     # one servo packet (a UDP datagram)
    phys.poll(now_s) -> [Outgoing]             # the answer: the state one frame later

One frame per call: each new ``frame_count`` steps the flight model by ``substeps`` of its ``dt_s`` with the
controls the servo outputs ask for (:class:`ServoMap`: which SERVOn carries aileron,
elevator, throttle and rudder, as the firmware's SERVOn_FUNCTION says), and answers with the
state after it. A packet the firmware sent again (the same ``frame_count``: it resends after
a second without an answer) is counted and not answered: on loopback our answer is not lost
but late, and a second answer to one frame would be taken for the next one, putting the
firmware a frame behind for good. A ``frame_count`` that goes back is a restarted firmware;
it is counted and answered.

While ``hold`` is set, a controller of ours flies the airframe instead and the servo outputs
are read but not used: the firmware boots, finds GPS and aligns its EKF on an aircraft that is
already flying straight and level, and the driver hands the controls over
(:meth:`JsonPhysics.release`) once the firmware is armed and in its flying mode.

Frames and units, as ArduPilot reads them: body axes forward-right-down; gyro in rad/s;
``accel_body`` the specific force in m/s^2 (about (0, 0, -9.8) in level flight: JSBSim's
acceleration at the pilot's eyepoint); latitude and longitude in degrees and altitude AMSL in
metres (ArduPilot then places the vehicle itself, exactly); velocity NED in m/s; attitude
(roll, pitch, yaw) in radians; airspeed in m/s; ``rc`` (when :attr:`JsonPhysics.rc` is set) the
sticks of a radio, in PWM. Errors: :class:`PhysicsError`, one line,
for a packet that is no servo packet and for a flight model that is no longer finite.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from typing import Callable

from disomp_mav.mavlink.core import Outgoing

from .fdm import AircraftState, Controls, Fdm

__all__ = ["JsonPhysics", "PhysicsError", "ServoFrame", "ServoMap", "parse_servo_packet", "LINK",
           "MAGIC_16", "MAGIC_32"]

LINK = "physics"
MAGIC_16, MAGIC_32 = 18458, 29569
_HEAD = struct.Struct("<HHI")
_PWM16 = struct.Struct("<16H")
_PWM32 = struct.Struct("<32H")
_SIZE = {MAGIC_16: _HEAD.size + _PWM16.size, MAGIC_32: _HEAD.size + _PWM32.size}
_FT = 0.3048

# One line, compact, as SIM_JSON.cpp's parser wants it: it finds each key by name and reads
# the number right after ``"key":`` (no spaces), and a line ends at a newline.
_STATE = ("\n{{\"timestamp\":{t:.6f},\"imu\":{{\"gyro\":[{p:.7f},{q:.7f},{r:.7f}],"
          "\"accel_body\":[{ax:.6f},{ay:.6f},{az:.6f}]}},"
          "\"latitude\":{lat:.10f},\"longitude\":{lon:.10f},\"altitude\":{alt:.4f},"
          "\"attitude\":[{roll:.7f},{pitch:.7f},{yaw:.7f}],"
          "\"velocity\":[{vn:.5f},{ve:.5f},{vd:.5f}],\"airspeed\":{vt:.4f}}}\n")


class PhysicsError(ValueError):
    """A packet that is no servo packet, or a flight model gone non-finite (one line)."""


@dataclass(frozen=True)
class ServoFrame:
    frame_rate_hz: int
    frame_count: int
    pwm: tuple[int, ...]   # microseconds, SERVO1 first; 0: no output on that channel


def parse_servo_packet(data: bytes) -> ServoFrame:
    """One servo packet, or :class:`PhysicsError` saying what it is not."""
    if len(data) < _HEAD.size:
        raise PhysicsError(f"servo packet of {len(data)} bytes: shorter than its header")
    magic, rate, count = _HEAD.unpack_from(data)
    size = _SIZE.get(magic)
    if size is None:
        raise PhysicsError(f"servo packet with magic {magic}: not ArduPilot's ({MAGIC_16} or {MAGIC_32})")
    if len(data) != size:
        raise PhysicsError(f"servo packet (magic {magic}) of {len(data)} bytes, not {size}")
    pwm = (_PWM16 if magic == MAGIC_16 else _PWM32).unpack_from(data, _HEAD.size)
    return ServoFrame(rate, count, pwm)


@dataclass(frozen=True)
class ServoMap:
    """Which servo output (1-based, as SERVOn) drives which control, and the PWM ranges.

    ArduPlane's defaults: SERVO1 aileron (function 4), SERVO2 elevator (19), SERVO3 throttle
    (70), SERVO4 rudder (21). Surfaces map ``trim +- half_range`` to [-1, 1] in JSBSim's
    sense (positive elevator nose down, positive rudder nose left: the parameter file
    reverses SERVO2 and SERVO4, as ArduPilot's own JSBSim defaults do); throttle maps
    ``min..max`` to [0, 1]. A channel at 0 gives no output: neutral, no throttle."""

    aileron: int = 1
    elevator: int = 2
    throttle: int = 3
    rudder: int = 4
    trim_us: int = 1500
    half_range_us: int = 500
    throttle_min_us: int = 1000
    throttle_max_us: int = 2000

    def controls(self, pwm: tuple[int, ...]) -> Controls:
        def surface(ch: int) -> float:
            us = pwm[ch - 1] if ch <= len(pwm) else 0
            return 0.0 if us == 0 else max(-1.0, min(1.0, (us - self.trim_us) / self.half_range_us))

        us = pwm[self.throttle - 1] if self.throttle <= len(pwm) else 0
        thr = 0.0 if us == 0 else (us - self.throttle_min_us) / (self.throttle_max_us - self.throttle_min_us)
        return Controls(surface(self.aileron), surface(self.elevator), surface(self.rudder), max(0.0, min(1.0, thr)))


@dataclass
class PhysicsStats:
    frames: int = 0       # flight-model steps taken
    resent: int = 0       # packets the firmware sent again (not answered)
    restarts: int = 0     # frame counts that went back: the firmware started again
    bad: int = 0          # packets that were no servo packet


class JsonPhysics:
    """One aircraft answering one ArduPilot SITL's physics frames (see the module docstring)."""

    def __init__(self, fdm: Fdm, servos: ServoMap = ServoMap(),
                 hold: Callable[[AircraftState, float], Controls] | None = None, boot_t_s: float | None = None,
                 substeps: int = 1):
        """``hold(state, dt_s)``: the controller that flies until :meth:`release`.
        ``boot_t_s``: the flight-model time that is the firmware's time 0 (default: now).
        ``substeps``: flight-model steps per frame (a frame is ``substeps * fdm.dt_s``; the
        servo outputs hold over the frame, as the firmware's do between two of its loops)."""
        if not (isinstance(substeps, int) and substeps >= 1):
            raise ValueError(f"substeps: a whole number >= 1, not {substeps!r}")
        self.substeps = substeps
        self.fdm = fdm
        self.servos = servos
        self.hold = hold
        self.stats = PhysicsStats()
        self._state = fdm.state()
        self._t0 = self._state.t_s if boot_t_s is None else boot_t_s
        self._last_count: int | None = None
        self._pending: ServoFrame | None = None
        self.controls = Controls()   # what the airframe flew in the last step
        self.rc: tuple[int, ...] | None = None  # RC input sent with each answer (PWM, channel 1 first; up to 12)
        self.servo_frame: ServoFrame | None = None  # the firmware's last servo outputs

    @property
    def state(self) -> AircraftState:
        return self._state

    @property
    def firmware_time_s(self) -> float:
        """The firmware's clock: the time the last answer gave it."""
        return self._state.t_s - self._t0

    @property
    def waiting(self) -> bool:
        """A new servo packet is in and not answered yet."""
        return self._pending is not None

    @property
    def held(self) -> bool:
        return self.hold is not None

    def release(self) -> None:
        """From the next frame on, the firmware's servo outputs fly the airframe."""
        self.hold = None

    def receive(self, link: str, data: bytes, now_s: float, datagram: bool = True) -> None:
        """One servo packet; :class:`PhysicsError` (counted) if it is none."""
        try:
            frame = parse_servo_packet(data)
        except PhysicsError:
            self.stats.bad += 1
            raise
        last = self._last_count if self._pending is None else self._pending.frame_count
        if last is not None and frame.frame_count == last:
            self.stats.resent += 1
            return
        if last is not None and frame.frame_count < last:
            self.stats.restarts += 1
        self._pending = frame
        self.servo_frame = frame

    def poll(self, now_s: float) -> list[Outgoing]:
        """The answer to the newest new packet: one frame of the flight model."""
        if self._pending is None:
            return []
        frame, self._pending = self._pending, None
        self._last_count = frame.frame_count
        dt = self.fdm.dt_s
        controls = None if self.hold is not None else self.servos.controls(frame.pwm)
        for k in range(self.substeps):
            c = self.hold(self._state, dt) if controls is None else controls
            self.fdm.step(c)
            self.controls = c
            if controls is None and k < self.substeps - 1:
                self._state = self.fdm.state()  # our controller reads the state at every step
        self._state = self.fdm.state()
        self.stats.frames += 1
        return [Outgoing(LINK, self.encode(self._state))]

    def encode(self, s: AircraftState) -> bytes:
        """The JSON line ArduPilot reads, for state ``s``; :class:`PhysicsError` if it is not finite."""
        f = self.fdm.raw
        ax, ay, az = (f[k] * _FT for k in ("accelerations/a-pilot-x-ft_sec2", "accelerations/a-pilot-y-ft_sec2",
                                            "accelerations/a-pilot-z-ft_sec2"))
        values = {"t": s.t_s - self._t0, "p": s.p_rad_s, "q": s.q_rad_s, "r": s.r_rad_s, "ax": ax, "ay": ay, "az": az,
                  "lat": s.lat_deg, "lon": s.lon_deg, "alt": s.alt_m, "roll": math.radians(s.roll_deg),
                  "pitch": math.radians(s.pitch_deg), "yaw": math.radians(s.yaw_deg), "vn": s.vn_mps, "ve": s.ve_mps,
                  "vd": s.vd_mps, "vt": s.airspeed_mps}
        bad = [k for k, v in values.items() if not math.isfinite(v)]
        if bad:
            raise PhysicsError(f"the flight model is no longer finite ({', '.join(bad)}) at t {s.t_s:.2f} s")
        line = _STATE.format(**values)
        if self.rc:
            rc = ",".join(f'"rc_{i + 1}":{int(v)}' for i, v in enumerate(self.rc[:12]))
            line = line[:-2] + f',"rc":{{{rc}}}}}\n'
        return line.encode("ascii")
