"""Feel the grip: the joints' torques and the coil's normal force from what the servos report.

Every DX-117 says what it pushes with twice over: its position error under its
compliance law (servo/compliance.py, the law the twin drives its joints by) and its
Present Load (the duty it drives, a fraction of stall). Positions come in whole units
(0.29°; at slope 4 one unit is ~1.2 N·m), so the error only bounds the torque, to the
law's torques one unit either side; Present Load (1/1023 of stall) picks the value
inside that bound. Both are shares of the stall torque at the servo's present supply, which
sags with the pack: the maker's 3.7 N·m is at 18.5 V (model/thermal.py), and the torque is
that times Present Voltage over it. A joint whose load is not known yet counts at the law's value. While the
goals move, the servo's own profile lags them and the law acts on that lagging setpoint:
then Present Load alone counts.

From the torques, the wheels' total normal force ΣN by virtual work along the coil's
radial mode (model/grip_feel.py); from the joints' present angles, the coil the pole
really holds and so its diameter; standing still, the wheels' summed load says what
mass they carry, Σ τ_w / (g r_w sin φ) (less what the gearboxes' static friction takes).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from helisnake.errors import HelisnakeError
from helisnake.link import ServoState
from helisnake.model import grip_feel, thermal
from helisnake.model.dynamics import G
from helisnake.model.robot import Robot
from helisnake.servo.compliance import ComplianceLaw
from helisnake.servo.dxl import DEFAULT_SLOPE, TORQUE_FULL_SCALE
from helisnake.servo.mapping import UNITS_PER_RAD

MARGIN_UNITS = 1  # the DX-117's power-up compliance margin (registers 26, 27)
PUNCH_UNITS = 32  # its power-up punch (48)
DIAMETER_EVERY_S = 0.1  # s between fits of the held coil (a fit costs ~30 kinematics solves)


@dataclass(frozen=True)
class GripFeel:
    """The grip as the servos report it. SI; NaN where not known yet."""

    joint_torque: np.ndarray  # (n-1, 3) N·m, each joint's torque in its frame (estimate)
    normal_force: float  # N, the wheels' total normal force on the pole (estimate)
    pole_diameter: float  # m, the pole the pressed coil holds (estimate)
    carried_mass: float  # kg, what the wheels' loads carry (meaningful standing still)
    torque_share: float  # the most loaded joint's torque as a share of its stall at its present supply


class GripSense:
    """The estimator for one climb: robot, planned coil (centre-line radius m, pitch rad) and
    the compliance slope written to the joints (None: the servos' own, 32)."""

    def __init__(self, robot: Robot, radius: float, pitch: float, slope: int | None) -> None:
        self.robot = robot
        self.radius, self.pitch = radius, pitch
        n = robot.n_joint_servos
        reg = np.full(n, float(DEFAULT_SLOPE if slope is None else slope))
        self.law = ComplianceLaw(np.full(n, float(MARGIN_UNITS)), np.full(n, float(MARGIN_UNITS)), reg, reg,
                                 np.full(n, float(PUNCH_UNITS)), np.full(n, float(TORQUE_FULL_SCALE)))
        self.stall = robot.joint_stall_torque
        self.mode = grip_feel.radial_mode(robot, radius, pitch)
        self._held = (radius, pitch)
        self._fit_at = -math.inf
        self.diameter = math.nan

    def joint_torques(self, servos: Mapping[int, ServoState], goal: np.ndarray,
                      moving: bool = False) -> np.ndarray:
        """(n-1, 3) N·m: each joint's torque, Present Load within the bounds its error sets.
        `moving`: the goals are moving, so the servos' own profile lags them and the law acts on
        that lagging setpoint, not the goal: Present Load alone."""
        return self._torques(servos, goal, moving)[0]

    def _torques(self, servos: Mapping[int, ServoState], goal: np.ndarray,
                 moving: bool) -> tuple[np.ndarray, np.ndarray]:
        """(joint torques (n-1, 3) N·m, each joint's stall at its present supply (n,) N·m)."""
        n = self.robot.n_joint_servos
        present = np.full(n, np.nan)
        load = np.full(n, np.nan)
        volts = np.full(n, thermal.RATED_SUPPLY_V)  # a servo not read yet: the maker's figure
        for i, s in servos.items():
            if i < n and s.answered:
                present[i], load[i] = s.position, s.torque
                if math.isfinite(s.voltage) and s.voltage > 0:
                    volts[i] = s.voltage
        # Present Load and the law are duties, shares of the stall at the present supply
        stall = self.stall * thermal.supply_scale(volts)
        load = load * stall / self.stall
        # the torque the servo applies on the link: its duty towards the goal
        err = (np.asarray(goal, dtype=float).ravel() - present) * UNITS_PER_RAD
        lo = stall * self.law.duty(err - 1.0)
        hi = stall * self.law.duty(err + 1.0)
        mid = stall * self.law.duty(err)
        tau = np.where(np.isfinite(load), load if moving else np.clip(load, lo, hi), 0.0 if moving else mid)
        return np.where(np.isfinite(present), tau, 0.0).reshape(-1, 3), stall

    def feel(self, t: float, servos: Mapping[int, ServoState], goal: np.ndarray,
             rise_sine: float, moving: bool = False) -> GripFeel:
        r = self.robot
        tau, stall = self._torques(servos, goal, moving)
        if not moving and t - self._fit_at >= DIAMETER_EVERY_S:  # a moving coil is no pole's
            self._fit_at = t
            q = np.full(r.n_joint_servos, np.nan)
            for i, s in servos.items():
                if i < r.n_joint_servos and s.answered:
                    q[i] = s.position
            if np.all(np.isfinite(q)):
                try:
                    self._held = grip_feel.held_coil(r, q.reshape(-1, 3), *self._held)
                    self.diameter = grip_feel.pole_diameter(r, self._held[0])
                except HelisnakeError:
                    self._held, self.diameter = (self.radius, self.pitch), math.nan
        wheels = [servos[i].torque * _supply_scale(servos[i]) for i in r.wheel_indices
                  if i in servos and servos[i].answered]
        carried = (sum(wheels) / (G * r.wheel_radius * rise_sine) if len(wheels) == r.links
                   else math.nan)
        return GripFeel(joint_torque=tau, normal_force=grip_feel.normal_force(tau, self.mode),
                        pole_diameter=self.diameter, carried_mass=carried,
                        torque_share=float(np.max(np.abs(tau).ravel() / stall)))


def _supply_scale(s: ServoState) -> float:
    """The servo's stall at its reported supply against the maker's (1 when it reports none)."""
    return thermal.supply_scale(s.voltage) if math.isfinite(s.voltage) and s.voltage > 0 else 1.0
