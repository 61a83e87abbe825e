"""An observer of every servo's winding temperature, and the time left before its limit.

A Dynamixel reports the temperature of its board (the case), not of its winding, which
runs hotter and leads it; its alarm (register 11, on that sensor) switches torque off,
and on a pole that is a fall. As in Trujillo & Cutkosky's climbing robot, the winding is
estimated from the measured case and the current: model/thermal.py's two-node model,
driven by each servo's Present Load (its output duty; a share of stall at the present
supply) and corrected by each Present Temperature reading. The sensor reads whole °C, so
a reading moves the model's case only when the model leaves the reading's ±0.5 °C; the
winding moves with it (the correction is heat the model did not know of).

The time left is the model run forward at the present loads until a case reaches the
limit. Only Present Load, Present Temperature and Present Voltage are used, so this runs
on hardware as it does on the twin.

Ambient: the plan's, or the coolest servo's first reading when that is warmer (servos
that have stood powered sit above the air by their standby heat: so the estimate errs
towards less time, never more).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from helisnake.model import thermal
from helisnake.model.robot import Robot

QUANTUM = 0.5  # °C, half the sensor's resolution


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
        self.supply = np.full(n, thermal.FULL_PACK_V)
        self._t = np.full(n, math.nan)
        self._plan_ambient = ambient
        self._coolest = math.inf  # °C, the coolest first reading

    def update(self, index: int, t: float, case_reading: float, duty: float, supply_v: float) -> None:
        """A reading of servo `index` at time t (s): Present Temperature (°C), Present Load as
        a share of stall (−1..1) and Present Voltage (V)."""
        if not math.isfinite(case_reading):
            return
        if math.isnan(self._t[index]):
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
        self._t[index] = t
        self.supply[index] = supply_v if math.isfinite(supply_v) and supply_v > 0 else self.supply[index]
        self.load[index] = abs(duty) * thermal.supply_scale(self.supply[index])

    def predict_to(self, index: int, t: float) -> None:
        """The servo's estimates carried forward to t at its last load."""
        dt = t - self._t[index]
        if dt > 0:
            w, c = self.model.advance(self.winding[index], self.case[index],
                                      thermal.winding_power(self.load[index]),
                                      thermal.case_power(self.supply[index]), self.ambient, dt)
            self.winding[index], self.case[index] = float(np.ravel(w)[0]), float(np.ravel(c)[0])
            self._t[index] = t

    def estimates(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(winding, case) °C of every servo carried forward to t (NaN before its first reading)."""
        known = ~np.isnan(self._t)
        dt = np.where(known, np.maximum(t - np.nan_to_num(self._t), 0.0), 0.0)
        w, c = self.model.advance(np.nan_to_num(self.winding), np.nan_to_num(self.case),
                                  thermal.winding_power(self.load), thermal.case_power(self.supply),
                                  self.ambient, dt)
        return np.where(known, w, math.nan), np.where(known, c, math.nan)

    def forecast(self, t: float, load_scale: np.ndarray | float = 1.0) -> Forecast:
        """Which servo reaches the limit first from t at its present load (× `load_scale`)."""
        w, c = self.estimates(t)
        known = ~np.isnan(w)
        if not known.any():
            return Forecast(-1, math.inf, math.nan, math.nan)
        load = self.load * load_scale
        left = self.model.time_to(np.where(known, w, self.ambient), np.where(known, c, self.ambient),
                                  thermal.winding_power(load), thermal.case_power(self.supply),
                                  self.ambient, self.limit)
        left = np.where(known, left, math.inf)
        i = int(np.argmin(left))
        return Forecast(i, float(left[i]), float(w[i]), float(c[i]))

