"""An observer of every servo's winding temperature, and the time left before its limit.

A Dynamixel reports the temperature of its board (the case), not of its winding, which
runs hotter and leads it; its alarm (register 11, on that sensor) switches torque off,
and on a pole that is a fall. As in Trujillo & Cutkosky's climbing robot, the winding is
estimated from the measured case and the current: model/thermal.py's two-node model,
driven by each servo's Present Load (its output duty; a share of stall at the present
supply) and corrected by each Present Temperature reading. The sensor reads whole °C, so
a reading moves the model's case only when the model leaves the reading's ±0.5 °C; the
winding moves with it (the correction is heat the model did not know of). The corrections
also teach the observer that heat: a servo whose case keeps rising faster than its load
explains (a worn gearbox, a shorted turn, a blocked vent) gets an extra winding power,
integrated from its corrections (each °C of correction adds the heat capacity's worth over
BIAS_TIME_S), never below 0: so its forecasts see the fault coming.

The time left is the model run forward at the present loads until a case reaches the
limit. The present load, for a forecast, is each servo's measured load as a running root
mean square over LOAD_WINDOW_S (the copper loss goes with its square): one reading of a
round of the servos swings by a tenth of stall as the coil settles and the wheels wind it. Only Present Load, Present Temperature and Present Voltage are used, so this runs
on hardware as it does on the twin.

Ambient: the plan's, or the coolest servo's first reading when that is warmer (servos
that have stood powered sit above the air by their standby heat: so the estimate errs
towards less time, never more).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from helisnake.model import climb_speed, thermal
from helisnake.model.robot import Robot

QUANTUM = 0.5  # °C, half the sensor's resolution
BIAS_TIME_S = 20.0  # s over which the corrections teach the observer a heat it does not model
LOAD_WINDOW_S = 10.0  # s, the time constant of the forecast's mean square load (40 readings a servo)


@dataclass(frozen=True)
class Forecast:
    """The servo that reaches its limit first, and when."""

    index: int  # table index
    seconds: float  # s from now at the present loads (inf: none does)
    winding: float  # °C, its winding's estimate now
    case: float  # °C, its case's


class ThermalObserver:
    """Winding and case estimates of every servo in the robot's table (see the module docstring)."""

    def __init__(self, robot: Robot, ambient: float = thermal.DEFAULT_AMBIENT_C,
                 limit: float = thermal.DEFAULT_TEMP_LIMIT_C) -> None:
        n = robot.n_servos
        self.robot = robot
        self.model = thermal.TwoNode()
        self.ambient = ambient
        self.limit = np.full(n, float(limit))  # °C, each servo's Temperature Limit (register 11)
        self.winding = np.full(n, math.nan)
        self.case = np.full(n, math.nan)
        self.load = np.zeros(n)  # share of the maker's (rated) stall, as of the last reading
        self.load_ms = np.zeros(n)  # its running mean square (LOAD_WINDOW_S), for forecasts
        self.extra_power = np.zeros(n)  # W the case readings show beyond the loads' heat
        self.supply = np.full(n, thermal.FULL_PACK_V)
        self._t = np.full(n, math.nan)
        self._plan_ambient = ambient
        self._coolest = math.inf  # °C, the coolest first reading

    def update(self, index: int, t: float, case_reading: float, duty: float, supply_v: float) -> None:
        """A reading of servo `index` at time t (s): Present Temperature (°C), Present Load as
        a share of stall (−1..1) and Present Voltage (V)."""
        if not math.isfinite(case_reading):
            return
        first = math.isnan(self._t[index])
        keep = 0.0 if first else math.exp(-max(t - self._t[index], 0.0) / LOAD_WINDOW_S)
        if first:
            self.winding[index] = self.case[index] = case_reading
            self._coolest = min(self._coolest, case_reading)
            self.ambient = max(self._plan_ambient, self._coolest)
        else:
            # the load between two readings: their mean (a step at either end is as likely)
            last = self.load[index]
            self.load[index] = 0.5 * (last + abs(duty) * thermal.supply_scale(supply_v))
            self.predict_to(index, t)
            low, high = case_reading - QUANTUM, case_reading + QUANTUM
            shift = min(max(self.case[index], low), high) - self.case[index]
            self.case[index] += shift
            self.winding[index] += shift
            heat = self.model.params.c_w + self.model.params.c_c  # J/K the shift moved
            self.extra_power[index] = max(0.0, self.extra_power[index] + shift * heat / BIAS_TIME_S)
        self._t[index] = t
        self.supply[index] = supply_v if math.isfinite(supply_v) and supply_v > 0 else self.supply[index]
        self.load[index] = abs(duty) * thermal.supply_scale(self.supply[index])
        self.load_ms[index] = keep * self.load_ms[index] + (1.0 - keep) * self.load[index] ** 2

    def predict_to(self, index: int, t: float) -> None:
        """The servo's estimates carried forward to t at its last load."""
        dt = t - self._t[index]
        if dt > 0:
            w, c = self.model.advance(self.winding[index], self.case[index],
                                      thermal.winding_power(self.load[index]) + self.extra_power[index],
                                      thermal.case_power(self.supply[index]), self.ambient, dt)
            self.winding[index], self.case[index] = float(np.ravel(w)[0]), float(np.ravel(c)[0])
            self._t[index] = t

    def estimates(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(winding, case) °C of every servo carried forward to t (NaN before its first reading)."""
        known = ~np.isnan(self._t)
        dt = np.where(known, np.maximum(t - np.nan_to_num(self._t), 0.0), 0.0)
        w, c = self.model.advance(np.nan_to_num(self.winding), np.nan_to_num(self.case),
                                  thermal.winding_power(self.load) + self.extra_power, thermal.case_power(self.supply),
                                  self.ambient, dt)
        return np.where(known, w, math.nan), np.where(known, c, math.nan)

    def present_load(self) -> np.ndarray:
        """(n,) each servo's load (share of stall) as a forecast takes it: the running RMS."""
        return np.sqrt(self.load_ms)

    def forecast(self, t: float, load_scale: np.ndarray | float = 1.0, node: int = thermal.CASE,
                 margin: float = 0.0) -> Forecast:
        """Which servo reaches its limit (less `margin` °C) first from t at its present load
        (× `load_scale`): its case, where the alarm looks, or with `node` WINDING its winding."""
        w, c = self.estimates(t)
        known = ~np.isnan(w)
        if not known.any():
            return Forecast(-1, math.inf, math.nan, math.nan)
        load = self.present_load() * load_scale
        left = self.model.time_to(np.where(known, w, self.ambient), np.where(known, c, self.ambient),
                                  thermal.winding_power(load) + self.extra_power, thermal.case_power(self.supply),
                                  self.ambient, self.limit - margin, node=node)
        left = np.where(known, left, math.inf)
        i = int(np.argmin(left))
        return Forecast(i, float(left[i]), float(w[i]), float(c[i]))



@dataclass(frozen=True)
class SpeedChoice:
    """What `--speed auto` chose, and from what (model/climb_speed.py). m/s, V, °C, s."""

    speed: float  # the climb speed chosen: the least of the wheels' ceiling, the grip's and the cap
    ceiling: float  # the fastest the wheels' speed-torque line allows at `supply`
    cap: float  # the options table's most
    grip: float  # the fastest the squeeze loop's grip holds, ramped from the running speed
    slowest: float  # the slowest whose trip ends before the hottest servo's limit less the margin
    supply: float
    wheel_load: float  # share of stall the most loaded wheel needs
    forecast: Forecast  # the hottest servo, to its limit less the margin

    @property
    def keeps_cool(self) -> bool:
        return self.speed >= self.slowest

    def text(self, robot: Robot, limit: float) -> str:
        by = ("the grip, ramped from the running speed" if self.grip < min(self.cap, self.ceiling) else
              "the options' cap" if self.cap < self.ceiling else "the wheels' speed-torque line")
        f = self.forecast
        heat = ("no servo heads for its limit at its present load" if not math.isfinite(f.seconds) else
                f"{robot.servo_name(f.index)} reaches {limit - climb_speed.TEMPERATURE_MARGIN_C:g} °C (its limit less "
                f"{climb_speed.TEMPERATURE_MARGIN_C:g}) in {thermal.format_duration(f.seconds)}, so the trip needs "
                f"at least {self.slowest * 60:.2f} m/min")
        verdict = "" if self.keeps_cool else ": no speed keeps it below; the guard turns back in time"
        return (f"speed auto: {self.speed * 60:.2f} m/min ({by}: the wheels allow {self.ceiling * 60:.2f} m/min "
                f"at {self.supply:.1f} V with {climb_speed.WHEEL_TORQUE_MARGIN:g}× the most loaded wheel's "
                f"{self.wheel_load:.0%} of stall, the grip {self.grip * 60:.2f}, the cap {self.cap * 60:g}); "
                f"{heat}{verdict}")


CRAWL = 0.05  # of the cap: the slowest auto ever commands


class AutoSpeed:
    """The climb speed regulated on the servos' state (`climb --speed auto`): re-chosen from
    the present supply and loads and the observer's temperatures every time it is asked."""

    def __init__(self, robot: Robot, observer: ThermalObserver, pitch: float, height: float,
                 descent_speed: float, cap: float, wheel_load: float = 0.0) -> None:
        """`wheel_load`: the grip analysis' share of stall the most loaded wheel carries, the
        least the choice counts on before the wheels have reported. `descent_speed`, the
        plan's fixed speed, is also the grip's step (climb_speed.grip_ceiling)."""
        self.robot, self.observer, self.pitch = robot, observer, pitch
        self.height, self.descent_speed, self.cap = height, descent_speed, cap
        self.wheel_load = wheel_load

    def choose(self, t: float, climbed: float, running: float = 0.0) -> SpeedChoice:
        """The speed for the rest of the climb, at time t (link clock) with `climbed` m done,
        the wheels running at `running` m/s up the pole (0: from rest)."""
        o = self.observer
        wheels = slice(self.robot.n_joint_servos, self.robot.n_servos)
        supply = float(np.min(o.supply[wheels]))
        load = max(float(np.max(o.present_load()[wheels])), self.wheel_load)
        ceiling = climb_speed.climb_speed(self.robot, self.pitch,
                                          climb_speed.wheel_speed_ceiling(self.robot, supply, load))
        f = o.forecast(t, margin=climb_speed.TEMPERATURE_MARGIN_C)
        slowest = climb_speed.slowest_speed(f.seconds, max(self.height - climbed, 0.0), self.height,
                                            self.descent_speed)
        held = climb_speed.grip_ceiling(running, self.descent_speed)
        # a wheel that cannot carry its load at any speed still gets a crawl: the monitor judges it
        return SpeedChoice(max(min(ceiling, self.cap, held), CRAWL * self.cap), ceiling, self.cap, held, slowest,
                           supply, load, f)
