"""The twin's heat and charge: every servo's winding and case, and the battery on the bus.

The laws and figures are model/thermal.py's (the planner and the controller's observer
use the same); this holds the twin's state and steps it with what the physics delivers.
Each step the servos' loads (shares of stall) and mechanical power set the winding and
board powers for the step; the bus current of all the servos drains the pack and sags its
terminal voltage, which every servo then reports (Present Voltage) and which scales
their stall torque and no-load speed.
"""

from __future__ import annotations

import numpy as np

from helisnake.model import thermal


class Heat:
    """Winding and case temperatures (°C) of `n` servos, and the pack's charge."""

    def __init__(self, n: int, ambient: float = thermal.DEFAULT_AMBIENT_C,
                 battery: thermal.BatterySpec = thermal.BatterySpec(),
                 params: thermal.ThermalParams = thermal.SERVO_THERMAL) -> None:
        self.ambient = ambient
        self.battery = battery
        self.model = thermal.TwoNode(params)
        self.winding = np.full(n, float(ambient))
        self.case = np.full(n, float(ambient))
        self.soc = battery.soc
        self.current = n * thermal.STANDBY_CURRENT_A  # A on the bus
        self.voltage = battery.terminal_voltage(self.soc, self.current)
        self.charge_used = 0.0  # A·s drawn since the start
        self.extra_power = np.zeros(n)  # W a fault adds to a winding (a worn gearbox, a short)

    def step(self, dt: float, load: np.ndarray, power_out: np.ndarray) -> None:
        """Advance dt s with each servo at `load` (share of stall) giving `power_out` W."""
        if dt <= 0:
            return
        p_w = thermal.winding_power(load) + self.extra_power
        p_c = thermal.case_power(self.voltage)
        self.winding, self.case = self.model.advance(self.winding, self.case, p_w, p_c, self.ambient, dt)
        self.current = float(np.sum(thermal.bus_current(load, power_out, self.voltage)))
        self.charge_used += self.current * dt
        self.soc = max(0.0, self.soc - self.current * dt / (3600.0 * self.battery.capacity_ah))
        self.voltage = max(0.0, self.battery.terminal_voltage(self.soc, self.current))

    @property
    def torque_scale(self) -> float:
        """Stall torque and no-load speed at the present supply, against the maker's figures
        (the robot file's, at the rated 18.5 V)."""
        return thermal.supply_scale(self.voltage)
