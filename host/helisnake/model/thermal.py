"""Heat and charge: a servo's two-node thermal model and the robot's battery, in one place.

The twin (sim/physics/heat.py) heats its servos with these laws, the planner predicts
with them how long a hold or a climb may last, and the controller's observer
(controller/thermal.py) estimates each winding from them: one home for every figure.

Servo (DX-117 and RX-28 alike; ROBOTIS e-manual): stall 3.7 N·m at 18.5 V and 1.9 A,
standby current 50 mA (RX-28). So the terminal resistance is 18.5 / 1.9 = 9.74 Ω, and a
servo delivering a share f of its stall torque draws I = 1.9 A · |f| through its winding
whatever the supply (the torque constant, 3.7 / 1.9 = 1.95 N·m/A at the output, derived;
the gearbox's losses are inside it). Loads here are shares of stall, as Present Load is.
The copper loss I²R heats the winding, the standby power V·I₀ the case (board).

Two nodes, as Trujillo & Cutkosky's climbing robot's motors (reference notes): the
winding (capacity C_w) couples through R_wc to the case (C_c), the case through R_ca
to the ambient air:

    C_w dT_w/dt = P_w − (T_w − T_c)/R_wc
    C_c dT_c/dt = P_c + (T_w − T_c)/R_wc − (T_c − T_a)/R_ca

The servo's temperature sensor is on its board: Present Temperature is the case node.
The constants are estimates (sim/physics/README.md): a Maxon 17 mm coreless motor's
winding (R_wc ≈ 9 K/W, τ_w ≈ 8 s) inside a 66 g plastic servo (R_ca 20 K/W, τ_c 700 s).
With them the continuous torque that holds the case at 80 °C from 25 °C is about a
quarter of stall, close to the maker's 1/5 (tests/endurance/test_thermal_model.py).

Battery: a 4S lithium-polymer pack (the servos' recommended 14.8 V is 4 × 3.7 V): open
circuit voltage against state of charge (a typical LiPo cell's curve, estimate), an
internal resistance inversely proportional to capacity, and a 25 C discharge rate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from helisnake.errors import ConfigError

# --- the servo's electrical figures (maker: ROBOTIS e-manual, DX-117 and RX-28) ---
STALL_CURRENT_A = 1.9  # at 18.5 V
RATED_SUPPLY_V = 18.5  # the voltage of the stall and no-load figures: their one home
STANDBY_CURRENT_A = 0.05  # RX-28 standby current
TERMINAL_OHM = RATED_SUPPLY_V / STALL_CURRENT_A  # derived: 9.74 Ω

DEFAULT_AMBIENT_C = 25.0
AMBIENT_RANGE_C = (-5.0, 80.0)  # the servos' operating temperature (maker)
DEFAULT_TEMP_LIMIT_C = 80  # register 11's default (maker)
TEMP_LIMIT_MAX = 150  # register 11's largest value (maker's data range table)


@dataclass(frozen=True)
class ThermalParams:
    """The two-node model's constants. Estimates, see the module docstring."""

    r_wc: float = 9.0  # K/W winding to case
    tau_w: float = 8.0  # s, the winding's own time constant (C_w · R_wc)
    r_ca: float = 20.0  # K/W case to ambient
    tau_c: float = 700.0  # s (C_c · R_ca)

    @property
    def c_w(self) -> float:
        return self.tau_w / self.r_wc

    @property
    def c_c(self) -> float:
        return self.tau_c / self.r_ca

    def matrix(self) -> np.ndarray:
        """A of dT/dt = A T + B P for T = (T_w, T_c) above ambient."""
        cw, cc, g_wc, g_ca = self.c_w, self.c_c, 1.0 / self.r_wc, 1.0 / self.r_ca
        return np.array([[-g_wc / cw, g_wc / cw], [g_wc / cc, -(g_wc + g_ca) / cc]])


SERVO_THERMAL = ThermalParams()


def motor_current(load: np.ndarray | float) -> np.ndarray:
    """A through the winding for a delivered torque, as a share of stall (Present Load)."""
    return np.abs(np.asarray(load, dtype=float)) * STALL_CURRENT_A


def winding_power(load: np.ndarray | float) -> np.ndarray:
    """W of copper loss in the winding at that share of stall."""
    i = motor_current(load)
    return i * i * TERMINAL_OHM


def case_power(supply_v: np.ndarray | float) -> np.ndarray:
    """W the servo's electronics dissipate on its board at rest."""
    return np.asarray(supply_v, dtype=float) * STANDBY_CURRENT_A


def bus_current(load: np.ndarray, power_out: np.ndarray, supply_v: float) -> np.ndarray:
    """A each servo draws from the bus: its copper loss and its mechanical power out (W,
    |τ ω|) through the H-bridge, over the supply, plus its standby current. A holding
    servo draws far less from the bus than flows in its winding (the bridge's duty)."""
    p = winding_power(load) + np.abs(np.asarray(power_out, dtype=float))
    return p / supply_v + STANDBY_CURRENT_A


WINDING, CASE = 0, 1  # the model's nodes, in the order of its state (T_w, T_c)


class TwoNode:
    """Exact steps of the linear two-node model for powers held over each step, vectorised
    over servos. Temperatures in °C."""

    def __init__(self, params: ThermalParams = SERVO_THERMAL) -> None:
        self.params = params
        a = params.matrix()
        lam, vec = np.linalg.eig(a)
        self._lam, self._vec, self._inv = lam.real, vec.real, np.linalg.inv(vec.real)
        self._ainv = np.linalg.inv(a)
        self._b = np.array([[1.0 / params.c_w, 0.0], [0.0, 1.0 / params.c_c]])

    def steady(self, p_w: np.ndarray, p_c: np.ndarray, ambient: float) -> tuple[np.ndarray, np.ndarray]:
        """(T_w, T_c) the powers settle at."""
        r = self.params
        tc = ambient + (np.asarray(p_w) + np.asarray(p_c)) * r.r_ca
        return tc + np.asarray(p_w) * r.r_wc, tc

    def advance(self, t_w: np.ndarray, t_c: np.ndarray, p_w: np.ndarray, p_c: np.ndarray,
                ambient: float, dt: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(T_w, T_c) after dt s (scalar or per servo) at constant powers (W)."""
        ss_w, ss_c = self.steady(p_w, p_c, ambient)
        d = np.stack([np.asarray(t_w, dtype=float) - ss_w, np.asarray(t_c, dtype=float) - ss_c])
        modal = self._inv @ d.reshape(2, -1)
        decay = np.exp(np.multiply.outer(self._lam, np.ravel(np.broadcast_to(dt, np.shape(d[0])))))
        out = (self._vec @ (modal * decay)).reshape(d.shape)
        return ss_w + out[0], ss_c + out[1]

    def time_to(self, t_w: np.ndarray, t_c: np.ndarray, p_w: np.ndarray, p_c: np.ndarray,
                ambient: float, limit: np.ndarray | float, horizon: float = 24 * 3600.0,
                node: int = CASE) -> np.ndarray:
        """s until the case (`node` WINDING: the winding) reaches `limit` (°C) at constant
        powers: 0 when it is there, inf when it does not within `horizon` (it settles below).
        Vectorised over servos: a geometric grid finds the first crossing, bisection refines
        it to 1 ms."""
        shape = np.broadcast_shapes(np.shape(t_w), np.shape(t_c), np.shape(p_w), np.shape(p_c), np.shape(limit))
        t_w, t_c, p_w, p_c, limit = (np.broadcast_to(np.asarray(x, dtype=float), shape).ravel()
                                     for x in (t_w, t_c, p_w, p_c, limit))
        ss_w, ss_c = self.steady(p_w, p_c, ambient)
        modal = self._inv @ np.stack([t_w - ss_w, t_c - ss_c])  # (2, n)
        weight = self._vec[node][:, None] * modal  # the node's share of each mode
        settle = (ss_w, ss_c)[node]  # where that node settles

        def node_at(t: np.ndarray) -> np.ndarray:  # t (k, n) or (k, 1) -> (k, n)
            return settle + np.einsum("mn,kmn->kn", weight, np.exp(self._lam[None, :, None] * t[:, None, :]))

        grid = np.concatenate([[0.0], np.geomspace(0.01, horizon, 600)])[:, None]
        over = node_at(grid) >= limit
        first = np.where(over.any(axis=0), over.argmax(axis=0), -1)
        out = np.full(t_w.shape, math.inf)
        out[first == 0] = 0.0
        k = np.flatnonzero(first > 0)
        if k.size:
            lo, hi = grid[first[k] - 1, 0], grid[first[k], 0]
            for _ in range(30):
                mid = 0.5 * (lo + hi)
                hot = node_at(mid[None, :])[0] if k.size == t_w.size else \
                    (settle[k] + np.einsum("mn,mn->n", weight[:, k], np.exp(self._lam[:, None] * mid[None, :])))
                lo, hi = np.where(hot >= limit[k], lo, mid), np.where(hot >= limit[k], mid, hi)
            out[k] = hi
        return out.reshape(shape)


# --- battery (estimates: a typical 4S lithium-polymer pack) ---
CELLS = 4
# open-circuit volts per cell against state of charge 0, 0.05, 0.1, 0.2, ..., 1
_SOC = np.array([0.0, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0])
_CELL_OCV = np.array([3.27, 3.61, 3.69, 3.73, 3.77, 3.79, 3.82, 3.87, 3.92, 3.98, 4.06, 4.20])
OHM_AH = 0.18  # Ω·A·h: the pack's internal resistance times its capacity (0.08 Ω at 2.2 A·h)
C_RATE = 25.0  # the most current a pack gives, in multiples of its capacity (A per A·h)
DEFAULT_CAPACITY_AH = 2.2
CAPACITY_RANGE_AH = (0.1, 20.0)


def open_circuit_voltage(soc: float | np.ndarray) -> np.ndarray:
    """V of the pack at rest at a state of charge in 0..1."""
    return CELLS * np.interp(np.clip(soc, 0.0, 1.0), _SOC, _CELL_OCV)


FULL_PACK_V = float(open_circuit_voltage(1.0))  # 16.8 V, the charged pack at rest


def supply_scale(supply_v: float | np.ndarray) -> float | np.ndarray:
    """Stall torque and no-load speed at a supply (V) against the maker's figures, which are
    at RATED_SUPPLY_V: a DC motor's both scale with its voltage (reference notes). The twin's
    servos follow it, and the controller reads Present Load (a share of the stall at the
    present supply) through it."""
    return supply_v / RATED_SUPPLY_V


@dataclass(frozen=True)
class BatterySpec:
    """A pack of `capacity_ah`, charged to `soc` at the start."""

    capacity_ah: float = DEFAULT_CAPACITY_AH
    soc: float = 1.0

    @property
    def resistance(self) -> float:
        return OHM_AH / self.capacity_ah

    @property
    def max_current(self) -> float:
        return C_RATE * self.capacity_ah

    def terminal_voltage(self, soc: float, current: float) -> float:
        return float(open_circuit_voltage(soc)) - current * self.resistance

    def check(self, n_servos: int) -> None:
        """ConfigError, one line, for a pack that cannot give every servo's stall current."""
        lo, hi = CAPACITY_RANGE_AH
        if not lo <= self.capacity_ah <= hi:
            raise ConfigError(f"battery={self.capacity_ah:g} A·h out of range: must be a number in {lo:g}..{hi:g}")
        stall = n_servos * STALL_CURRENT_A
        if self.max_current < stall:
            raise ConfigError(
                f"battery={self.capacity_ah:g} A·h is too weak: at {C_RATE:g} C it gives {self.max_current:.1f} A, "
                f"below the {stall:.1f} A of {n_servos} servos at stall ({STALL_CURRENT_A:g} A each); "
                f"use at least {stall / C_RATE:.2f} A·h")


def format_duration(seconds: float) -> str:
    """'6 min 40 s', '45 s', '2 h 5 min', 'unlimited' for inf."""
    if not math.isfinite(seconds):
        return "unlimited"
    s = int(round(seconds))
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min {s % 60} s"
    return f"{s // 3600} h {s % 3600 // 60} min"
