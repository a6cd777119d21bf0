"""ArduPlane's AUTOTUNE on our airframe: the documented procedure, flown through the JSON
physics, and the gains it gives. Needs the executable (``DISOMP_ARDUPLANE`` or
``--arduplane``).

    python benchmarks/autotune_arduplane.py [--airframe disomp_uav] [--minutes 6]

ArduPilot's procedure (Plane: "Automatic Tuning with AUTOTUNE"): fly in AUTOTUNE mode (8),
which flies like FBWA, and make sharp, full stick movements, roll left and right, then pitch
up and down, for several minutes; the new gains are kept once the mode is left. Here the
aircraft starts as in ``disomp sitl --autopilot arduplane`` (air start, LOITER, the
airframe's ``arduplane.parm``), then gets RC input in the JSON answers: throttle held at the
cruise trim, the roll stick reversed every ``--half-period-s`` for half the time, then the
pitch stick. ROLL_LIMIT_DEG is 45 while it tunes (the mission's 12.3 would cap the roll
rate the tune must see). It prints the gains before and after, and the STATUSTEXT of the tune.
"""

from __future__ import annotations

import argparse
import math
import tempfile
from pathlib import Path

from disomp_mav import dialect
from disomp_mav.mavlink.framing import Framer, pack
from disomp_mav.scenario import load_scenario
from sim_bridge.arduplane import find_arduplane
from sim_bridge.firmware import FirmwareConfig, FirmwareUav
from sim_bridge.sitl import TICK_S, plan_sitl

GAINS = ("RLL_RATE_P", "RLL_RATE_I", "RLL_RATE_D", "RLL_RATE_FF", "RLL2SRV_TCONST", "RLL2SRV_RMAX",
         "PTCH_RATE_P", "PTCH_RATE_I", "PTCH_RATE_D", "PTCH_RATE_FF", "PTCH2SRV_TCONST",
         "PTCH2SRV_RMAX_UP", "PTCH2SRV_RMAX_DN")
AUTOTUNE, LOITER = 8, 12


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--arduplane", default=None)
    ap.add_argument("--airframe", default="disomp_uav")
    ap.add_argument("--minutes", type=float, default=6.0, help="simulated minutes in AUTOTUNE")
    ap.add_argument("--half-period-s", type=float, default=1.5, help="seconds between two stick reversals")
    ap.add_argument("--out", default=None, help="keep the firmware's folder here (default: a temporary one)")
    args = ap.parse_args()
    binary = find_arduplane(args.arduplane)
    rc_params = {f"RC{n}_{k}": v for n in (1, 2, 3, 4)
                 for k, v in (("MIN", 1000), ("MAX", 2000), ("TRIM", 1000 if n == 3 else 1500))}
    plan = plan_sitl(load_scenario("paper"), steps=10, airframe=args.airframe, autopilot="arduplane",
                     vehicle_params={"ROLL_LIMIT_DEG": 45.0, **rc_params})
    life = plan.uavs[0]
    work = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="disomp-autotune-"))
    fw = FirmwareUav(plan, life, FirmwareConfig(binary, work, TICK_S), 0)
    D = dialect.load()
    mav = D.MAVLink(None, srcSystem=250, srcComponent=190)
    rx = D.MAVLink(None)
    framer = Framer()
    values: dict[str, float] = {}
    texts: list[str] = []
    trim_throttle = None
    before = None
    tune_s = 60.0 * args.minutes
    fw.start()
    try:
        tick = fw.boot_tick
        t_ready = None
        phase = "bring-up"
        next_ask = 0.0
        while True:
            now = tick * TICK_S
            tick += 1
            if tick % fw.frame_ticks:
                continue
            fw.wait_frame()
            if not fw.attached:
                fw.bring_up(now)
                if fw.bringup.ready:
                    fw.attached = True
                    t_ready = now
                    phase = "gains before"
            else:
                for data in fw.link.recv_all():
                    for fr in framer.feed(data, datagram=True):
                        if fr.msgid not in (22, 253):
                            continue
                        try:
                            msg = rx.decode(bytearray(fr.raw))
                        except D.MAVError:
                            continue
                        if msg.get_type() == "PARAM_VALUE":
                            values[msg.param_id] = msg.param_value
                        else:
                            texts.append(f"t {now - t_ready:6.1f} s  {msg.text}")
                out = []
                if phase in ("gains before", "gains after") and now >= next_ask:
                    next_ask = now + 1.0
                    want = [g for g in GAINS + ("TRIM_THROTTLE",) if g not in values]
                    out += [pack(mav.param_request_read_encode(fw.uav, 1, g.encode(), -1), mav) for g in want]
                    if not want:
                        if phase == "gains before":
                            before = {g: values[g] for g in GAINS}
                            trim_throttle = values["TRIM_THROTTLE"]
                            phase, t_tune = "tune", now
                            out.append(pack(mav.command_long_encode(fw.uav, 1, D.MAV_CMD_DO_SET_MODE, 0, 1, AUTOTUNE,
                                                                    0, 0, 0, 0, 0), mav))
                        else:
                            break
                elif phase == "tune":
                    t = now - t_tune
                    flip = 2000 if math.floor(t / args.half_period_s) % 2 else 1000
                    roll, pitch = (flip, 1500) if t < tune_s / 2 else (1500, flip)
                    fw.physics.rc = (roll, pitch, int(1000 + 10 * (trim_throttle + 5)), 1500)
                    if t >= tune_s:
                        fw.physics.rc = (1500, 1500, int(1000 + 10 * (trim_throttle + 5)), 1500)
                        out.append(pack(mav.command_long_encode(fw.uav, 1, D.MAV_CMD_DO_SET_MODE, 0, 1, LOITER,
                                                                0, 0, 0, 0, 0), mav))
                        phase, t_left = "leave", now
                elif phase == "leave" and now - t_left > 12.0:
                    values = {}
                    phase = "gains after"
                fw.link.send(out)
            fw.answer()
    finally:
        fw.stop()
    print(f"ArduPlane AUTOTUNE on {args.airframe}: {args.minutes:g} min, sticks reversed every {args.half_period_s:g} s "
          f"(roll, then pitch), AUTOTUNE_LEVEL default")
    for line in texts:
        print(f"  {line}")
    print(f"{'parameter':18s} {'before':>10s} {'after':>10s}")
    for g in GAINS:
        print(f"{g:18s} {before[g]:10.4f} {values[g]:10.4f}")


if __name__ == "__main__":
    main()
