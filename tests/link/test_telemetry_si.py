"""TELEMETRY, STATUS and RANGE frames decoded to SI by hand (docs/mutation.md: the gate's
survivors in link/telemetry.py). The robot is the paper's: its servo table, signs and offsets
are data; the unit conversions are the e-manual's: 0.111 rpm a speed unit, Present Load full
scale 1023 at stall (3.7 N·m), bit 10 CW, 300° over 1024 position units."""

import dataclasses
import math

import pytest

from helisnake.link.telemetry import bridge_status, range_reading, servo_state
from helisnake.model.robot import default_robot
from helisnake.protocol import codec
from helisnake.protocol.spec import RangeStatus, StatusFlags, TelemetryFlags

ROBOT = default_robot()
RAD_PER_UNIT = math.radians(300.0) / 1024
RPM = 2 * math.pi / 60  # rad/s per rpm


def message(name, **fields):
    spec = codec.message_spec(name)
    return codec.decode_payload(spec.id, codec.encode_payload(name, **fields))


def telemetry(index, flags=TelemetryFlags.ANSWERED, position=512, speed=0, load=0, voltage=165, temperature=40):
    return message("TELEMETRY", index=index, id=index + 1, flags=int(flags), error=0, position=position,
                   speed=speed, load=load, voltage=voltage, temperature=temperature)


def test_a_joint_servo_in_the_joints_frame():
    """Joint 2's pitch (table index 4): 612 units is 100 units off centre, 29.3°; Present Speed
    1024 + 100 is 100 units CW, 11.1 rpm; Present Load 1024 + 512 is half of stall CW."""
    j, k = 1, 1
    s = servo_state(ROBOT, telemetry(4, position=612, speed=1024 + 100, load=1024 + 512), 18, 2.5)
    sign, offset = ROBOT.joint_signs[j, k], ROBOT.joint_offsets[j, k]
    assert s.kind == "joint" and s.index == 4 and s.id == 5 and s.time == 2.5
    assert s.position == pytest.approx(sign * (100 * RAD_PER_UNIT - offset))
    assert s.speed == pytest.approx(sign * -100 * 0.111 * RPM)
    assert s.torque == pytest.approx(sign * -512 / 1023 * 3.7)
    assert s.voltage == pytest.approx(16.5) and s.temperature == 40.0


def test_full_scale_load_is_stall_torque():
    s = servo_state(ROBOT, telemetry(0, load=1023), 18, 0.0)
    assert abs(s.torque) == pytest.approx(3.7, rel=1e-12)


@pytest.mark.parametrize("w", [0, 2, 6])
def test_a_wheel_rolls_its_link_along_x_with_its_sign(w):
    s = servo_state(ROBOT, telemetry(18 + w, position=700, speed=100, load=200), 18, 0.0)
    sign = ROBOT.wheel_signs[w]
    assert s.kind == "wheel"
    assert s.position == pytest.approx((700 - 512) * RAD_PER_UNIT)
    assert s.speed == pytest.approx(sign * 100 * 0.111 * RPM)
    assert s.torque == pytest.approx(sign * 200 / 1023 * 3.7)


def flipped(wheel):
    paper = default_robot()
    w = paper.wheel_servos
    return dataclasses.replace(paper, wheel_servos=w[:wheel] + (dataclasses.replace(w[wheel], sign=-w[wheel].sign),)
                               + w[wheel + 1:])


@pytest.mark.parametrize("wheel", [0, 3, 6])
def test_a_wheel_of_a_flipped_mount_reports_with_its_sign(wheel):
    s = servo_state(flipped(wheel), telemetry(18 + wheel, speed=100, load=200), 18, 0.0)
    assert s.speed == pytest.approx(-ROBOT.wheel_signs[wheel] * 100 * 0.111 * RPM)
    assert s.torque == pytest.approx(-ROBOT.wheel_signs[wheel] * 200 / 1023 * 3.7)


def test_a_bridge_with_more_joints_than_the_robot_reads_the_extra_one_unsigned():
    """A bridge configured for 19 joints on the 18-joint robot: index 18 is neither a joint of
    the robot nor one of its wheels (not the last wheel's sign by a negative index)."""
    s = servo_state(flipped(6), telemetry(18, speed=100), 19, 0.0)
    assert s.kind == "wheel" and s.speed == pytest.approx(100 * 0.111 * RPM)


def test_a_servo_beyond_the_robots_table_is_a_wheel_of_sign_plus_one():
    """A bridge table longer than the robot's (before configure()): the extra servo is a wheel
    read as the robot's wheel model, unsigned."""
    s = servo_state(ROBOT, telemetry(25, speed=1024 + 100, load=300), 18, 0.0)
    assert s.kind == "wheel"
    assert s.speed == pytest.approx(-100 * 0.111 * RPM)
    assert s.torque == pytest.approx(300 / 1023 * 3.7)


def test_a_bridge_without_joints_reads_every_servo_as_a_wheel():
    s = servo_state(ROBOT, telemetry(0, speed=100), 0, 0.0)
    assert s.kind == "wheel"
    assert s.speed == pytest.approx(ROBOT.wheel_signs[0] * 100 * 0.111 * RPM)


@pytest.mark.parametrize("flags, answered, bad", [(TelemetryFlags.ANSWERED, True, False),
                                                   (TelemetryFlags.BAD_CHECKSUM, False, True),
                                                   (TelemetryFlags(0), False, False)])
def test_the_telemetry_flags_each_alone(flags, answered, bad):
    s = servo_state(ROBOT, telemetry(3, flags=flags), 18, 0.0)
    assert (s.answered, s.bad_checksum) == (answered, bad)


@pytest.mark.parametrize("flag", list(StatusFlags))
def test_each_status_flag_alone(flag):
    counters = {f.name: 0 for f in codec.message_spec("STATUS").fields if f.name != "flags"}
    counters.update(frames_ok=10, crc_errors=1, framing_errors=2, overruns=3, frames_lost=4, servo_timeouts=5,
                    servo_errors=6, failsafes=7, nacks=8)
    s = bridge_status(message("STATUS", flags=int(flag), **counters), 1.5)
    got = {StatusFlags.SESSION: s.session, StatusFlags.FAILSAFE: s.failsafe,
           StatusFlags.CONFIG_DEFAULTED: s.config_defaulted, StatusFlags.CONFIG_UNSAVED: s.config_unsaved}
    assert [f for f, v in got.items() if v] == [flag]
    assert (s.frames_ok, s.crc_errors, s.framing_errors, s.overruns, s.frames_lost, s.servo_timeouts,
            s.servo_errors, s.failsafes, s.nacks, s.time) == (10, 1, 2, 3, 4, 5, 6, 7, 8, 1.5)


def test_a_good_range_in_metres_and_a_failed_one_never_a_height():
    good = range_reading(message("RANGE", count=3, status=int(RangeStatus.OK), device_status=0, range_mm=1234), 0.5)
    assert good.ok and good.distance == pytest.approx(1.234) and good.why == "" and good.count == 3
    bad = range_reading(message("RANGE", count=4, status=int(RangeStatus.SIGNAL_FAIL), device_status=2,
                                range_mm=1234), 0.6)
    assert not bad.ok and math.isnan(bad.distance) and "too weak" in bad.why
    odd = range_reading(message("RANGE", count=5, status=200, device_status=9, range_mm=50), 0.7)
    assert odd.status == RangeStatus.OTHER and not odd.ok and math.isnan(odd.distance)
    assert odd.why == "reports a device error"


def test_samples_cannot_be_changed_after_the_fact():
    """The recorder and the monitor keep samples the link goes on replacing: they are frozen."""
    s = servo_state(ROBOT, telemetry(0), 18, 0.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.position = 1.0
    r = range_reading(message("RANGE", count=3, status=0, device_status=0, range_mm=1), 0.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.distance = 2.0
    counters = {f.name: 0 for f in codec.message_spec("STATUS").fields}
    b = bridge_status(message("STATUS", **counters), 0.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        b.failsafes = 3
