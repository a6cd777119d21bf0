"""A million hostile frames into one flying vehicle's MAVLink face.

Valid frames of every message the face acts on, with random and extreme field values (NaN,
inf, +-1e30, any target), are mutated (bytes flipped, cut, inserted, the length byte
changed), half of them given a valid CRC again so that their hostile fields reach the
handlers, and fed to the face in datagrams of up to 8 frames, 100 frames per flight-model
step while the vehicle flies. Printed: frames fed, frames per second, what the face counted
(received, bad, unknown, ignored) and, what must be 0, the exceptions its last line caught;
and the longest gap between two heartbeats it sent (at 1 Hz: at most 1 s plus a step).

With ``--signed`` the vehicle has a signing key the fuzzer does not know: then no command
may be taken at all, and the count of COMMAND_ACK, PARAM_VALUE and MISSION_ACK answers the
vehicle sent is printed, which must be 0.

Run: python benchmarks/bench_vehicle_fuzz.py [--frames N] [--seed S] [--signed]
"""

from __future__ import annotations

import argparse
import math
import random
import struct
import sys
import time

from pymavlink.dialects.v20 import ardupilotmega as M
from pymavlink.generator.mavcrc import x25crc

from disomp_mav.mavlink.framing import MESSAGE_INFO
from vehicles.mavlink_face import VehicleMavlink
from vehicles.vehicle import Vehicle

HOME = (-35.363261, 149.165230, 584.0)
SYSID = 7
FLOATS = [math.nan, math.inf, -math.inf, 0.0, -1.0, 1.0, 1e30, -1e30, 3.4e38, HOME[0], HOME[1], 100.0, -10000.0]
INTS = {"int8_t": (-2**7, 2**7 - 1), "uint8_t": (0, 2**8 - 1), "int16_t": (-2**15, 2**15 - 1),
        "uint16_t": (0, 2**16 - 1), "int32_t": (-2**31, 2**31 - 1), "uint32_t": (0, 2**32 - 1),
        "int64_t": (-2**63, 2**63 - 1), "uint64_t": (0, 2**64 - 1)}


def _value(rng: random.Random, ftype: str, name: str):
    if ftype in ("float", "double"):
        return rng.choice(FLOATS) if rng.random() < 0.6 else struct.unpack("<f", rng.randbytes(4))[0]
    lo, hi = INTS[ftype]
    if name == "target_system":
        return rng.choice((0, SYSID, SYSID, 1, 255))
    if name == "target_component":
        return rng.choice((0, 1, 1, 190))
    if name == "command":
        return rng.choice((16, 20, 176, 178, 179, 192, 246, 400, 410, 511, 512, 31337, rng.randint(lo, hi)))
    return rng.choice((lo, hi, 0, 1, rng.randint(lo, hi)))


def _message(rng: random.Random, mav, handled: list[int]) -> bytearray:
    cls = M.mavlink_map[rng.choice(handled)]
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths))
    values = []
    for n, t in zip(cls.fieldnames, cls.fieldtypes):
        k = lengths[n]
        if t == "char":
            values.append(rng.randbytes(rng.randint(0, k or 1)))
        elif k:
            values.append([_value(rng, t, n) for _ in range(k)])
        else:
            values.append(_value(rng, t, n))
    return bytearray(cls(*values).pack(mav))


def _mutate(rng: random.Random, data: bytearray) -> bytes:
    for _ in range(rng.randint(1, 4)):
        kind = rng.randrange(4)
        i = rng.randrange(len(data)) if data else 0
        if kind == 0 and data:
            data[i] ^= rng.randint(1, 255)
        elif kind == 1:
            del data[i:]
        elif kind == 2:
            data[i:i] = rng.randbytes(rng.randint(1, 8))
        elif kind == 3 and len(data) > 1:
            data[1] = rng.randrange(256)
    if rng.random() < 0.5 and len(data) >= 12 and data[0] == 0xFD:
        n = min(data[1], len(data) - 12)
        data[1] = n
        del data[12 + n:]
        info = MESSAGE_INFO.get(data[7] | data[8] << 8 | data[9] << 16)
        if info is not None:
            crc = x25crc(bytes(data[1:10 + n]))
            crc.accumulate(bytes([info.crc_extra]))
            data[10 + n:12 + n] = struct.pack("<H", crc.crc)
    return bytes(data)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=1_000_000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--signed", action="store_true", help="the vehicle signs, with a key the fuzzer does not have")
    args = ap.parse_args(argv)
    rng = random.Random(args.seed)
    vehicle = Vehicle.air_start(SYSID, "disomp_uav", *HOME, heading_deg=0.0)
    face = VehicleMavlink(vehicle, signing_key=bytes(range(32)) if args.signed else None)
    mav = M.MAVLink(None, srcSystem=255, srcComponent=190)
    mavs = [mav]
    if args.signed:  # half the frames signed, with a key that is not the vehicle's
        wrong = M.MAVLink(None, srcSystem=255, srcComponent=190)
        wrong.signing.secret_key, wrong.signing.sign_outgoing, wrong.signing.timestamp = bytes(32 * [7]), True, 1 << 40
        mavs.append(wrong)
    rx = M.MAVLink(None)
    handled = sorted(face._handlers)
    per_step = 100
    fed, beats, last_beat, worst_gap, answers = 0, 0, None, 0.0, 0
    answer_ids = {M.MAVLINK_MSG_ID_COMMAND_ACK, M.MAVLINK_MSG_ID_PARAM_VALUE, M.MAVLINK_MSG_ID_MISSION_ACK}
    t0 = time.perf_counter()
    while fed < args.frames:
        now = vehicle.state.t_s
        k = 0
        while k < per_step and fed < args.frames:
            n = min(rng.randint(1, 8), args.frames - fed, per_step - k)
            face.receive(b"".join(_mutate(rng, _message(rng, rng.choice(mavs), handled)) for _ in range(n)), now)
            fed += n
            k += n
        vehicle.step()
        for frame in face.poll(vehicle.state.t_s):
            answers += (frame[7] | frame[8] << 8 | frame[9] << 16) in answer_ids
            if frame[7] == 0 and frame[8] == 0 and frame[9] == 0:  # HEARTBEAT, msgid 0
                msg = rx.parse_buffer(frame)
                if msg and msg[0].get_type() == "HEARTBEAT":
                    t = vehicle.state.t_s
                    if last_beat is not None:
                        worst_gap = max(worst_gap, t - last_beat)
                    last_beat = t
                    beats += 1
    wall = time.perf_counter() - t0
    st = face.stats
    print(f"frames fed {fed:,} in {wall:.1f} s ({fed / wall:,.0f}/s), {vehicle.state.t_s:.0f} s of flight")
    print(f"face: received {st.received:,}, bad {st.bad:,}, unknown {st.unknown:,}, ignored {st.ignored:,}, sent {st.sent:,}")
    print(f"exceptions caught by the last line: {st.errors}")
    print(f"heartbeats {beats}, longest gap {worst_gap:.2f} s; mode {vehicle.mode.name}, armed {vehicle.armed}")
    ok = st.errors == 0 and worst_gap <= 1.0 + 2 * vehicle.fdm.dt_s
    if args.signed:
        print(f"signing on: answers sent (COMMAND_ACK, PARAM_VALUE, MISSION_ACK) {answers}; dropped unsigned "
              f"{st.unsigned:,}, bad signature {st.bad_signature:,}, replays {st.replays:,}")
        ok = ok and answers == 0
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
