"""A twin on a bare virtual bus, driven by register writes as the bridge would make them."""
import math

import numpy as np

from helisnake.model.helix import link_frames, make_helix
from helisnake.model.kinematics import inverse_kinematics
from helisnake.model.robot import default_robot
from helisnake.servo.dxl import CW_SLOPE, GOAL_POSITION, MOVING_SPEED, WRITE
from helisnake.servo.mapping import goal_positions, wheel_commands
from helisnake.sim.bus import default_bus
from helisnake.sim.physics.pole import Pole
from helisnake.sim.physics.twin import install

PHI = math.radians(15.0)
STEP = 0.005  # s between bus events, as sim:// steps its servos


class Rig:
    """The paper's robot coiled for the pole, with compliance slope `slope`, squeezed by `squeeze` m."""

    def __init__(self, mu=0.9, slope=4, squeeze=0.002, pole_diameter=0.145, robot=None, tuning=None):
        self.robot = robot or default_robot()
        self.bus = default_bus()
        self.twin = install(self.bus, self.robot, Pole(pole_diameter, mu), tuning=tuning)
        self.t = 0.0
        h = make_helix(PHI, self.robot.links, self.robot.link_length, pole_diameter=pole_diameter,
                       wheel_offset=self.robot.wheel_offset)
        self.helix = h
        self.q = inverse_kinematics(link_frames(h))
        self.q_grip = inverse_kinematics(link_frames(make_helix(
            PHI, self.robot.links, self.robot.link_length, radius=h.radius - squeeze,
            wheel_offset=self.robot.wheel_offset)))
        for sid in self.robot.joint_ids.ravel():
            self.bus.servo(int(sid)).handle(WRITE, bytes([CW_SLOPE, slope, slope]))
        self.wheels(0.0)
        self.goals(self.q)

    def write(self, sid, addr, value):
        self.bus.servo(int(sid)).handle(WRITE, bytes([addr]) + int(value).to_bytes(2, "little"))

    def goals(self, q):
        for sid, g in zip(self.robot.joint_ids.ravel(), goal_positions(self.robot, q).ravel()):
            self.write(sid, GOAL_POSITION, g)

    def wheels(self, speed):
        cmd = np.broadcast_to(wheel_commands(self.robot, speed), (self.robot.links,))
        for sid, c in zip(self.robot.wheel_ids, cmd):
            self.write(sid, MOVING_SPEED, c)

    def run(self, seconds):
        for _ in range(int(round(seconds / STEP))):
            self.t += STEP
            self.bus.advance_to(self.t)
        return self.twin.state

    def grip(self, settle=1.5):
        """Wrap and squeeze (the servos move kinematically until the person lets go), settle."""
        self.run(0.2)
        self.goals(self.q_grip)
        self.run(0.05)
        assert self.twin.released_at is not None, "the coil should be let go once it presses on the pole"
        return self.run(settle)
