"""Couple the plant to a virtual servo bus: the simulated robot on its pole.

The bus calls its `steppers` with dt after the servos have moved; the hook reads
the joint servos' present angles and the wheel servos' present speeds there,
maps them into joint and wheel space with the robot's own offsets and signs (the
same calibration the host uses), and steps the plant. It also sets each
servo's `external_load` so that Present Load, and the controller's overload
check, see the coil's weight (see `_loads`), and the joints' so that a coil closed
past the pole's surface is felt (the wrap's feel, controller/pole_feel.py): each joint
pushes back along the coil's radial mode a, τ = −K a δ for a press δ, K the servos' own
compliance (stall over its slope's span), so ΣN = K |a|² δ as model/grip.py's C says.
The kinematic servos stand on their goals, not on the pole, so only Present Load shows it,
and only at the servos' power-up compliance slope (the wrap's feel runs at it): once a climb
writes its grip's slope, this plant keeps its old character (its servos report no load, the
squeeze loop finds nothing felt and the planned squeeze stands), which the tests built on it
rely on; the twin (sim/physics) is the plant whose grip is felt.

Works for any board that exposes a VirtualBus (`sim://` in-process and the
simavr board); the URL handlers install it for the world they describe
(sim.world), with the world's robot and pole.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
import numpy as np

from helisnake.model.grip_feel import radial_mode
from helisnake.servo.dxl import CW_SLOPE, DEFAULT_SLOPE, STALL_TORQUE_NM
from helisnake.sim.plant import G, Plant, PlantState
from helisnake.model.robot import Robot
from helisnake.servo.mapping import UNITS_PER_RAD, joint_angles_from_positions
from helisnake.sim.bus import VirtualBus


@dataclass
class PlantSample:
    """One row of the plant's history."""

    t: float  # s, bus time
    state: PlantState


@dataclass
class PlantHook:
    """The stepper installed on a bus. `history` holds one sample per `period` s."""

    plant: Plant
    bus: VirtualBus
    period: float = 0.01
    history: list[PlantSample] = field(default_factory=list)
    slide_at: float = math.inf  # s of bus time an injected slide starts (world option slide_at)
    slide_left: float = 0.0  # m of it still to slide
    slide_speed: float = 0.0  # m/s down the pole while it slides (sim.world.SLIDE_SPEED)
    _next_sample: float = 0.0

    def __post_init__(self) -> None:
        robot = self.plant.robot
        self._joints = [self.bus.servo(int(i)) for i in robot.joint_ids.ravel()]
        self._wheels = [self.bus.servo(int(i)) for i in robot.wheel_ids]
        self._positions: list[float] | None = None
        self._speeds: list[float] | None = None
        self._w = np.zeros(len(self._wheels))
        self._signs = [float(x) for x in robot.wheel_signs]
        self._wheel_load = _wheel_load_fraction(robot)
        self._drag = robot.wheel_holding_friction / STALL_TORQUE_NM  # fraction of stall
        self._pressing = False
        self._modes: dict[float, np.ndarray] = {}  # radial mode by pitch
        self._stiffness = robot.joint_stall_torque / (DEFAULT_SLOPE / UNITS_PER_RAD)  # N·m/rad

    def __call__(self, dt: float) -> None:
        robot = self.plant.robot
        positions = [s.position for s in self._joints]
        if positions != self._positions:  # the joints mostly hold still
            self._positions = positions
            self.plant.set_joint_angles(
                joint_angles_from_positions(robot, np.reshape(positions, (-1, 3))))
            self._press_joints()
        speeds = [s.speed for s in self._wheels]
        if speeds != self._speeds:        # and the wheels mostly keep their speed
            self._speeds = speeds
            self._w = robot.wheel_signs * np.array([s.speed_rad_s for s in self._wheels])
        if self.slide_left > 0.0 and self.bus.now + dt > self.slide_at and self._w.any():
            # the grip lost to the wheels' drive (a fresh pole): the coil goes down the pole while
            # they turn; once they stop, the pole holds it again
            drop = min(self.slide_left, self.slide_speed * min(dt, self.bus.now + dt - self.slide_at))
            self.plant.height -= drop
            self.slide_left -= drop
        state = self.plant.step(dt, self._w)
        if state.on_pole:
            # gravity pulls each link back down its rising x: the wheels hold the
            # weight's component along their rolling direction, shared equally.
            # Present Load is the servo's output (ROBOTIS: inferred from its drive),
            # so it points the way the motor pushes: up the link's +x. A turning motor
            # also drives its gearbox against the friction that holds it stopped (as
            # on the twin, sim/physics: the load the monitor's slipping check expects).
            load = self._wheel_load * self.plant.rise_sine
            for s, sign, w in zip(self._wheels, self._signs, self._w):
                s.external_load = sign * (load + np.sign(w) * self._drag)
        now = self.bus.now + dt
        if now >= self._next_sample:
            self.history.append(PlantSample(now, state))
            self._next_sample = now + self.period

    @property
    def state(self) -> PlantState:
        return self.plant.state()

    def _press_joints(self) -> None:
        """Each joint's Present Load from the coil's press on the pole (see the module)."""
        press = self.plant.press
        if any(s.get(CW_SLOPE) != DEFAULT_SLOPE for s in self._joints):
            press = 0.0  # a grip's slope written: see the module
        if press <= 0.0 and not self._pressing:
            return
        self._pressing = press > 0.0
        robot = self.plant.robot
        if press > 0.0:
            pitch = math.asin(min(max(self.plant.rise_sine, 1e-3), 0.999))
            key = round(pitch, 3)  # the mode hardly changes within 0.06° of pitch
            if key not in self._modes:
                self._modes[key] = radial_mode(robot, self.plant.pole_radius + robot.wheel_offset, key)
            mode = self._modes[key]
            tau = np.tile(-self._stiffness * mode * press, (robot.links - 1, 1))
            load = np.clip(robot.joint_signs * tau / robot.joint_stall_torque, -1.0, 1.0).ravel()
        else:
            load = np.zeros(len(self._joints))
        for s, f in zip(self._joints, load.tolist(), strict=True):
            s.external_load = f


def _wheel_load_fraction(robot: Robot) -> float:
    """Each wheel servo's torque per unit sin φ to hold the coil, as a fraction of
    stall torque: m g r_w / n. The rest of the weight is carried across the wheels
    by the non-holonomic (no side-slip) constraint."""
    weight = robot.links * robot.link_mass * G
    return min(1.0, weight * robot.wheel_radius / robot.links / STALL_TORQUE_NM)


def install(bus: VirtualBus, robot: Robot, pole_radius: float, period: float = 0.01) -> PlantHook:
    """Put a fresh plant on `bus` and return its hook."""
    hook = PlantHook(Plant(robot, pole_radius), bus, period)
    bus.steppers.append(hook)
    return hook
