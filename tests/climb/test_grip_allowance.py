"""An open-loop grip whose squeeze the pole stops well short of its goals still settles: the
grip phase waits for the joints within the grip analysis' expected error of their goals, not
within the 1° of a free shape (docs/mutation.md: the gate's survivor in the climber)."""

import math

import numpy as np

from helisnake.controller.climber import Climber, ClimbPlan
from helisnake.link import BridgeClient
from helisnake.model.grip import Surface
from helisnake.model.robot import default_robot
from helisnake.planner import plan, plan_grip

PHI = math.radians(15.0)


def test_a_deep_open_loop_grip_settles_within_its_expected_error_and_climbs():
    robot = default_robot()
    g = plan_grip(robot, plan(robot, PHI, pole_diameter=0.145).helix, Surface(), squeeze=5e-3, slope=16,
                  height=0.02)
    grip_errors = []

    def watch(c):
        if c.phase == "grip":
            grip_errors.append(np.nanmax(np.abs(c.joint_present - c.joint_goal)))

    with BridgeClient.open("sim://?plant=physics&battery=20", robot, connect=False) as link:
        p = ClimbPlan(0.145, PHI, 1 / 60, 0.02, squeeze=5e-3, compliance_slope=16, grip_loop=False)
        result = Climber(link, robot, p, observer=watch, grip=g.analysis).run()
    assert result.reached and not result.faults, result.faults
    # the pole held the joints further from their goals than a free shape may end
    assert grip_errors[-1] > p.settle_tolerance
    grip = next(ph for ph in result.phases if ph.name == "grip")
    assert grip.end_s - grip.start_s < p.settle_timeout
