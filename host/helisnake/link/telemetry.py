"""The bridge's TELEMETRY, STATUS and RANGE frames as SI values.

A joint servo's position, speed and load are given in the joint's frame (the robot's
sign and offset applied, the inverse of servo.mapping); a wheel's speed rolls its link
along +x. Load is Present Load × stall torque: an estimate, the servo has no torque sensor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from helisnake.model.robot import RAD_S_PER_RPM, Robot
from helisnake.protocol.codec import Message
from helisnake.protocol.spec import RangeStatus, StatusFlags, TelemetryFlags
from helisnake.servo.dxl import STALL_TORQUE_NM
from helisnake.servo.mapping import (POSITION_CENTRE, UNITS_PER_RAD, from_signbit10,
                                     joint_angle_from_position, joint_speed_from_units,
                                     wheel_speed_from_units)

LOAD_FULL_SCALE = 1023


@dataclass(frozen=True)
class ServoState:
    """One servo's telemetry in SI units. For joint servos position/speed/torque are
    in the joint's frame (the robot's sign and offset applied); for wheel servos they
    are the wheel's (position is the servo shaft angle, speed rolls the link along +x).
    """

    index: int               # servo table index
    id: int
    kind: str                # "joint" or "wheel"
    answered: bool
    bad_checksum: bool
    error: int               # Dynamixel error bits (0x20 overload, ...)
    position: float          # rad
    speed: float             # rad/s
    torque: float            # N·m, Present Load × stall torque (an estimate)
    voltage: float           # V
    temperature: float       # °C
    time: float              # s, client clock when it arrived


@dataclass(frozen=True)
class BridgeStatus:
    """The bridge's STATUS counters."""

    session: bool
    failsafe: bool
    config_defaulted: bool
    frames_ok: int
    crc_errors: int
    framing_errors: int
    overruns: int
    frames_lost: int
    servo_timeouts: int
    servo_errors: int
    failsafes: int
    nacks: int
    time: float
    config_unsaved: bool  # the active config is not (yet) the stored one (no default: every
    # STATUS carries it, and a default nobody used was a mutant no test could see)


def servo_state(robot: Robot, m: Message, n_joints: int, now: float) -> ServoState:
    """A TELEMETRY message as SI values; table indices below `n_joints` are joint servos."""
    i = m.index
    units = from_signbit10(m.speed)
    load = from_signbit10(m.load) / LOAD_FULL_SCALE * STALL_TORQUE_NM
    if i < n_joints and i < robot.joint_ids.size:
        kind = "joint"
        j, k = divmod(i, 3)
        sign = robot.joint_signs[j, k]
        pos = joint_angle_from_position(robot, j, k, m.position)
        speed = joint_speed_from_units(robot, j, k, units)
    else:
        kind = "wheel"
        w = i - n_joints
        known = 0 <= w < robot.links
        sign = robot.wheel_signs[w] if known else 1.0
        pos = (m.position - POSITION_CENTRE) / UNITS_PER_RAD
        speed = (wheel_speed_from_units(robot, w, units) if known else
                 units / robot.wheel_units_per_rpm * RAD_S_PER_RPM)
    flags = m.flags
    return ServoState(i, m["id"], kind, bool(flags & TelemetryFlags.ANSWERED),
                      bool(flags & TelemetryFlags.BAD_CHECKSUM), m.error, float(pos), float(speed),
                      float(sign * load), m.voltage / 10.0, float(m.temperature), now)


def bridge_status(m: Message, now: float) -> BridgeStatus:
    """A STATUS message's flags and counters."""
    f = m.flags
    return BridgeStatus(bool(f & StatusFlags.SESSION), bool(f & StatusFlags.FAILSAFE),
                        bool(f & StatusFlags.CONFIG_DEFAULTED), m.frames_ok, m.crc_errors,
                        m.framing_errors, m.overruns, m.frames_lost, m.servo_timeouts,
                        m.servo_errors, m.failsafes, m.nacks, now, bool(f & StatusFlags.CONFIG_UNSAVED))


@dataclass(frozen=True)
class RangeReading:
    """One RANGE message: the height sensor's measurement, or why there is none.
    `distance` is in m and meaningful only when `ok`; a failed reading carries NaN, so it
    can never be mistaken for a height."""

    count: int               # the sensor's measurement number (wraps at 256)
    status: RangeStatus
    device_status: int       # the VL53L1X's own range status code, as read
    distance: float          # m along the sensor's axis; NaN unless ok
    time: float              # s, client clock when it arrived

    @property
    def ok(self) -> bool:
        return self.status == RangeStatus.OK

    @property
    def why(self) -> str:
        """The failure in words (empty when ok)."""
        return "" if self.ok else RANGE_FAILURES.get(self.status, f"status {int(self.status)}")


# What each failing RangeStatus means, for fault messages (spec.toml's enum comments, in words).
RANGE_FAILURES = {
    RangeStatus.NO_ANSWER: "does not answer on the TWI (unplugged or unpowered)",
    RangeStatus.BAD_ID: "answers, but not as a VL53L1X (garbage on the TWI, or a sensor that never booted)",
    RangeStatus.SIGNAL_FAIL: "return signal too weak (a dark or shiny target)",
    RangeStatus.OUT_OF_RANGE: "sees no target within its reach",
    RangeStatus.SIGMA_FAIL: "measurement too noisy to trust",
    RangeStatus.OTHER: "reports a device error",
}


def range_reading(m: Message, now: float) -> RangeReading:
    """A RANGE message as SI values; an unknown status is OTHER, never OK."""
    try:
        status = RangeStatus(m.status)
    except ValueError:
        status = RangeStatus.OTHER
    ok = status == RangeStatus.OK
    return RangeReading(m.count, status, m.device_status, m.range_mm / 1000.0 if ok else math.nan, now)
