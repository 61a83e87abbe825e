"""The supply's trend, and the time left before it falls to the health limit.

A pack that sags (drained, aged, or cold: its internal resistance up) lowers every servo's
stall torque with it (model/thermal.py supply_scale), and below the health check's lowest
supply (controller/health.py HealthLimits.min_voltage) the climb stops and holds where it is:
on a pole, that is a robot that cannot come down any more. The lowest supply the climb can stand is the higher of two: the health check's, and the one
at which the squeeze loop's grip (model/regulated_grip.py) puts its most loaded joint at the
health check's overload threshold (`--max-load`) of the stall left, where the check would hold
the robot too (supply_floor). On the paper's pole that is 13.7 V, above the 12 V; where it would be above a full pack the
model is not believed, and the health check's stands alone. So, as the
thermal observer does
for the heat, the climb's guard forecasts the supply and brings the robot down while the
forecast still leaves the time to.

Every servo reports the one bus voltage (Present Voltage, 0.1 V steps), so every reading is a
sample of it. Their trend is a least-squares line over the last WINDOW_S (exponentially
forgetting, so an old step of the load fades), and the forecast is that line run forward to the
limit. A step of the bus current moves the voltage by I·R at once (the drive starting, the
squeeze loop pressing), which a short window would read as a fall: the window is long against
those steps, and no forecast is made before it has filled.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from helisnake.model import grip, regulated_grip, thermal
from helisnake.model.robot import Robot

WINDOW_S = 30.0  # s, the trend's time constant (and the least history a forecast needs)


@dataclass(frozen=True)
class SupplyForecast:
    """The bus voltage's trend now, and when it reaches a limit."""

    volts: float  # V, the trend's level now
    slope: float  # V/s (negative: falling)
    seconds: float  # s until it reaches the limit (inf: not falling, or not known yet)
    limit: float  # V

    def text(self) -> str:
        return (f"the supply would fall to its {self.limit:.1f} V limit in {thermal.format_duration(self.seconds)} "
                f"(now {self.volts:.1f} V, falling {-self.slope * 60:.2f} V/min)")


def supply_floor(robot: Robot, radius: float, analysis: grip.GripAnalysis, min_voltage: float,
                 max_load: float) -> float:
    """V: the lowest supply the grip `analysis` (coil radius `radius`, m) stands, regulated by
    the squeeze loop (see the module docstring)."""
    held = regulated_grip.regulated(robot, radius, analysis)
    worst = float(np.max(held.joint_torque)) / held.stall_torque  # a share of the rated stall
    floor = thermal.RATED_SUPPLY_V * worst / max_load
    # above a full pack the model overrates the grip's torques (a climb stands what it has:
    # the 0.2 m pole's coil, put at its joints' stall, climbs on the twin)
    return max(min_voltage, floor if floor < thermal.FULL_PACK_V else min_voltage)


class SupplyTrend:
    """The bus voltage's least-squares line over the last WINDOW_S (see the module docstring)."""

    def __init__(self, window: float = WINDOW_S) -> None:
        self.window = window
        self._first = math.nan  # s, the first reading's time (and the sums' origin)
        self._last = math.nan
        self._sums = [0.0] * 5  # Σw, Σw t, Σw t², Σw v, Σw t v (t from _first)

    def update(self, t: float, volts: float) -> None:
        """A reading: Present Voltage `volts` (V) at time t (s)."""
        if not (math.isfinite(volts) and volts > 0 and math.isfinite(t)):
            return
        if math.isnan(self._first):
            self._first = self._last = t
        decay = math.exp(-max(t - self._last, 0.0) / self.window)
        self._last = max(self._last, t)
        x = t - self._first
        s = self._sums
        for k in range(5):
            s[k] *= decay
        s[0] += 1.0
        s[1] += x
        s[2] += x * x
        s[3] += volts
        s[4] += x * volts

    def forecast(self, t: float, limit: float) -> SupplyForecast:
        """The trend at time t and when it reaches `limit` V (inf while it is not falling, or
        before WINDOW_S of readings)."""
        s0, s1, s2, sv, stv = self._sums
        det = s0 * s2 - s1 * s1
        if s0 <= 0 or det <= 1e-12 * max(s0 * s2, 1.0):
            return SupplyForecast(math.nan, 0.0, math.inf, limit)
        slope = (s0 * stv - s1 * sv) / det
        volts = (sv - slope * s1) / s0 + slope * (t - self._first)
        if t - self._first < self.window:
            return SupplyForecast(volts, slope, math.inf, limit)
        if volts <= limit:
            return SupplyForecast(volts, slope, 0.0, limit)
        return SupplyForecast(volts, slope, (volts - limit) / -slope if slope < 0 else math.inf, limit)
