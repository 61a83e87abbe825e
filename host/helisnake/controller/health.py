"""Servo health: which telemetry means the controller must hold, and why.

A fault is a one-line reason naming the servo. Every error bit is surfaced,
never swallowed; a servo that did not answer is a timeout; a load above the
threshold, a voltage or temperature outside the limits are faults too.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from typing import Any

from helisnake.controller.options import check_fields, option
from helisnake.servo.dxl import STALL_TORQUE_NM, error_names


class FaultKind(StrEnum):
    """Why a run ended in hold: the one list of kinds. A StrEnum, so the summary's
    `faults[].kind` and a test's `fault.kind == "stall"` see the plain name.
    Each member says where it is raised (`source`: the module) and what it means (`doc`,
    the README's fault table is made of these)."""

    source: str
    doc: str
    __repr__ = str.__repr__  # prints as the plain name, as when kinds were strings

    def __new__(cls, value: str, source: str, doc: str) -> FaultKind:
        member = str.__new__(cls, value)
        member._value_ = value
        member.source, member.doc = source, doc
        return member

    SERVO_ERROR = ("servo_error", "health", "a servo reports an error bit, or the joints did not "
                   "reach a shape's goal in time")
    SERVO_TIMEOUT = ("servo_timeout", "health", "a servo did not answer")
    OVERLOAD = ("overload", "health", "a servo's overload bit, or its load above `--max-load` on "
                "two readings")
    VOLTAGE = ("voltage", "health", "a servo's supply voltage outside the limits")
    TEMPERATURE = ("temperature", "health", "a servo hotter than the limit")
    LINK_LOST = ("link_lost", "climber", "the bridge stopped answering (or did not acknowledge HOLD)")
    FAILSAFE = ("failsafe", "climber", "the bridge's watchdog heard nothing from the host and "
                "stopped the wheels")
    INTERRUPTED = ("interrupted", "climber", "Ctrl-C, SIGTERM, SIGHUP or another stop signal")
    OUTPUT = ("output", "climber", "an output (log, capture, summary, recording, stdout) can no "
              "longer be written")
    ERROR = ("error", "climber", "any other error during the run")
    GRIP = ("grip", "climber", "the grip phase did not feel the force that holds the robot: whoever "
            "holds it is not told to let go")
    POLE = ("pole", "pole_feel", "the pole the wrap felt is refused before the wheels turn: no contact "
            "(too thin), too thick, or further off `--pole-diameter` than the squeeze loop follows")
    NO_PROGRESS = ("no_progress", "monitor", "odometry below half the commanded speed over 2 s, or "
                   "a drive past its deadline")
    WHEEL_SIGN = ("wheel_sign", "monitor", "a wheel whose load points down its link: a wrong sign "
                  "in the robot file")
    SLIPPING = ("slipping", "monitor", "the wheels carry far less than the coil's weight: the pole "
                "is not holding it")
    OVERWEIGHT = ("overweight", "monitor", "standing on the pole the wheels carry far more than "
                  "the planned weight")
    DEFORMING = ("deforming", "monitor", "a joint off its goal beyond the grip analysis' threshold")
    STALL = ("stall", "monitor", "a loaded wheel that does not turn")
    SLIDING = ("sliding", "height", "the height sensor measured the coil going down the pole against "
               "odometry beyond the slide limit (1 cm), driving or holding")
    SENSOR_LOST = ("sensor_lost", "height", "the height sensor fitted stopped giving valid ranges (or "
                   "gave none at the start); with `--on-sensor-loss odometry` the climb goes on, "
                   "saying so")


@dataclass(frozen=True)
class HealthLimits:
    """Thresholds the controller holds at. Loads are fractions of stall torque."""

    max_load: float = option("max_load").si_default  # --max-load, the options table's
    min_voltage: float = 12.0  # V, the servos' supply range is 12-18.5 V
    max_voltage: float = 18.9
    max_temperature: float = 70.0  # °C, below the servos' own 80 °C shutdown

    def __post_init__(self) -> None:
        check_fields(self)


@dataclass(frozen=True)
class Fault:
    kind: FaultKind
    message: str
    servo_id: int | None = None

    def __str__(self) -> str:
        return self.message


def servo_fault(t: Any, limits: HealthLimits, name: str, sid: int) -> Fault | None:
    """The first problem in one servo's telemetry sample, or None.

    `t` is a link ServoState: answered, error bits, torque (N·m), voltage (V),
    temperature (°C). `name` is how messages name the servo (Robot.servo_name:
    "wheel 3 (id 23)"), `sid` its bus id.
    """
    if not t.answered:
        return Fault(FaultKind.SERVO_TIMEOUT, f"{name} did not answer", sid)
    bits = int(t.error)
    if bits:
        kind = FaultKind.OVERLOAD if bits & 0x20 else FaultKind.SERVO_ERROR
        return Fault(kind, f"{name} error 0x{bits:02X}: {error_names(bits)}", sid)
    load = abs(t.torque) / STALL_TORQUE_NM
    if load > limits.max_load:
        return Fault(FaultKind.OVERLOAD, f"{name} load {load:.0%} of stall, "
                                         f"above the {limits.max_load:.0%} threshold", sid)
    if not limits.min_voltage <= t.voltage <= limits.max_voltage:
        return Fault(FaultKind.VOLTAGE, f"{name} supply {t.voltage:.1f} V outside "
                                        f"{limits.min_voltage:g}-{limits.max_voltage:g} V", sid)
    if t.temperature > limits.max_temperature:
        return Fault(FaultKind.TEMPERATURE, f"{name} at {t.temperature:.0f} °C, above "
                                            f"{limits.max_temperature:g} °C", sid)
    return None
