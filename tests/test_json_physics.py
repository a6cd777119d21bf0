"""Our JSBSim airframe as ArduPilot's JSON physics, without the firmware: the servo packets
it takes, the answers it gives, and what it refuses."""

import json
import math
import struct

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from vehicles.fdm import Controls, Fdm
from vehicles.json_physics import MAGIC_16, MAGIC_32, JsonPhysics, PhysicsError, ServoMap, parse_servo_packet

HOME = (-35.27, 149.25, 584.0)


def _packet(count, pwm=(1500, 1500, 1200, 1500), magic=MAGIC_16, rate=100):
    n = 16 if magic == MAGIC_16 else 32
    pwm = tuple(pwm) + (0,) * (n - len(pwm))
    return struct.pack(f"<HHI{n}H", magic, rate, count, *pwm)


@pytest.fixture
def phys():
    fdm = Fdm("disomp_uav", *HOME, 90.0, 100.0, airspeed_mps=25.0, rate_hz=100.0)
    return JsonPhysics(fdm)


def test_each_new_frame_steps_the_model_once_and_answers_one_json_line(phys):
    t0 = phys.state.t_s
    phys.receive("physics", _packet(1), 0.0)
    out = phys.poll(0.0)
    assert len(out) == 1 and out[0].link == "physics"
    line = out[0].data.decode()
    assert line.startswith("\n{") and line.endswith("}\n") and " " not in line  # SIM_JSON reads "key":value
    d = json.loads(line)
    assert d["timestamp"] == pytest.approx(phys.fdm.dt_s, abs=1e-6)
    assert phys.state.t_s - t0 == pytest.approx(phys.fdm.dt_s)
    assert d["latitude"] == pytest.approx(HOME[0], abs=1e-3) and d["altitude"] == pytest.approx(684.0, abs=2.0)
    assert d["airspeed"] == pytest.approx(25.0, abs=1.0)
    assert -14.0 < d["imu"]["accel_body"][2] < -6.0  # specific force: about -g in flight (z down), not +g
    assert d["attitude"][2] == pytest.approx(math.radians(90.0), abs=0.02)
    assert phys.poll(0.0) == []  # nothing more until the next packet
    assert phys.stats.frames == 1


def test_servo_outputs_become_jsbsim_controls_as_the_map_says():
    m = ServoMap()
    c = m.controls((2000, 1000, 1500, 1750) + (0,) * 12)
    assert (c.aileron, c.elevator, c.throttle, c.rudder) == (1.0, -1.0, 0.5, 0.5)
    assert m.controls((0,) * 16) == Controls(0.0, 0.0, 0.0, 0.0)  # no output: neutral, no throttle
    c = m.controls((2500, 500, 2600, 1500) + (0,) * 12)
    assert (c.aileron, c.elevator, c.throttle) == (1.0, -1.0, 1.0)  # clamped


def test_a_packet_sent_again_is_counted_and_not_answered_and_a_restart_is(phys):
    phys.receive("physics", _packet(5), 0.0)
    assert len(phys.poll(0.0)) == 1
    phys.receive("physics", _packet(5), 0.0)
    assert phys.poll(0.0) == [] and phys.stats.resent == 1
    phys.receive("physics", _packet(2), 0.0)  # the firmware started again
    assert len(phys.poll(0.0)) == 1 and phys.stats.restarts == 1
    assert phys.stats.frames == 2


def test_32_channel_packets_are_read():
    f = parse_servo_packet(_packet(9, (1100,) * 32, magic=MAGIC_32))
    assert f.frame_count == 9 and len(f.pwm) == 32 and f.pwm[31] == 1100


@pytest.mark.parametrize("data, words", [
    (b"", "shorter than its header"),
    (b"\x1a\x48\x64\x00", "shorter than its header"),
    (struct.pack("<HHI16H", 1234, 100, 1, *([1500] * 16)), "magic 1234"),
    (_packet(1)[:-2], "of 38 bytes, not 40"),
    (_packet(1) + b"\0", "of 41 bytes, not 40"),
])
def test_what_is_no_servo_packet_is_refused_in_one_line_and_counted(phys, data, words):
    with pytest.raises(PhysicsError, match=words) as exc:
        phys.receive("physics", data, 0.0)
    assert "\n" not in str(exc.value)
    assert phys.stats.bad == 1 and phys.poll(0.0) == []


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.binary(max_size=200))
def test_hostile_bytes_give_a_physics_error_or_a_frame_and_nothing_else(phys, data):
    try:
        phys.receive("physics", data, 0.0)
    except PhysicsError:
        return
    assert len(data) in (40, 72)
    assert len(phys.poll(0.0)) == 1 and all(math.isfinite(v) for v in (phys.state.lat_deg, phys.state.alt_m))


def test_a_state_that_is_not_finite_is_refused_not_sent(phys):
    bad = phys.state._replace(alt_m=math.nan)
    with pytest.raises(PhysicsError, match=r"no longer finite \(alt\)"):
        phys.encode(bad)


def test_held_the_airframe_flies_our_controller_and_released_the_servos():
    fdm = Fdm("disomp_uav", *HOME, 90.0, 100.0, airspeed_mps=25.0, rate_hz=100.0)
    held = []
    phys = JsonPhysics(fdm, hold=lambda s, dt: held.append(dt) or Controls(0.0, 0.0, 0.0, 0.2))
    phys.receive("physics", _packet(1, (2000, 1500, 1000, 1500)), 0.0)
    phys.poll(0.0)
    assert held and phys.controls.aileron == 0.0
    phys.release()
    phys.receive("physics", _packet(2, (2000, 1500, 1000, 1500)), 0.0)
    phys.poll(0.0)
    assert len(held) == 1 and phys.controls.aileron == 1.0 and not phys.held


def test_a_frame_of_several_steps_holds_the_servos_over_it():
    fdm = Fdm("disomp_uav", *HOME, 90.0, 100.0, airspeed_mps=25.0, rate_hz=100.0)
    phys = JsonPhysics(fdm, substeps=2)
    t0 = phys.state.t_s
    phys.receive("physics", _packet(1), 0.0)
    d = json.loads(phys.poll(0.0)[0].data)
    assert phys.state.t_s - t0 == pytest.approx(2 * fdm.dt_s) and d["timestamp"] == pytest.approx(2 * fdm.dt_s, abs=1e-6)
    with pytest.raises(ValueError, match="substeps"):
        JsonPhysics(fdm, substeps=0)


def test_rc_input_goes_with_the_answer_when_set(phys):
    phys.receive("physics", _packet(1), 0.0)
    assert "rc" not in json.loads(phys.poll(0.0)[0].data)
    phys.rc = (1000, 2000, 1250, 1500)
    phys.receive("physics", _packet(2), 0.0)
    line = phys.poll(0.0)[0].data.decode()
    assert line.endswith("}}\n") and json.loads(line)["rc"] == {"rc_1": 1000, "rc_2": 2000, "rc_3": 1250, "rc_4": 1500}
