"""The grip's squeeze ramped off at the coil's ends (model.grip.squeeze_profile) on the twin.

A squeeze at every joint presses the leading link (6) on the pole while the link behind it
(5) carries nothing: rolling without side slip then winds the leading end up, and the joints
behind hold what friction gives that lever, μ N₆ · 1.5 L (from the joint between links 4
and 5 to link 6's wheels), beyond what the monitor allows (0.8 of the 3.7 N·m stall). With
the ends ramped the leading link presses lightly and the paper's climb at the planner's
recommendation stays under it."""
import math

import mujoco
import numpy as np
import pytest

from helisnake.controller.climber import Climber, ClimbPlan
from helisnake.link import BridgeClient
from helisnake.model.grip import Surface, squeeze_profile
from helisnake.model.robot import default_robot
from helisnake.planner import plan, plan_grip
from helisnake.sim.physics.mjcf import Names
from helisnake.sim.port import simulated
from tests.physics.conftest import PHI, Rig

STALL = 3.7  # N·m, DX-117
THRESHOLD = 0.8 * STALL  # the monitor's default --max-load


def link_normal_forces(twin):
    """N pressing each link's wheels on the pole, from the twin's contacts."""
    m, d = twin.model, twin.data
    link_of = {m.geom(Names.wheel(i, j)).id: i for i in range(twin.robot.links)
               for j in range(twin.robot.wheels_per_link)}
    out, f6 = np.zeros(twin.robot.links), np.zeros(6)
    for i in range(d.ncon):
        c = d.contact[i]
        for pole, wheel in ((c.geom1, c.geom2), (c.geom2, c.geom1)):
            if pole == twin.at.pole_geom and wheel in twin.at.wheel_geoms:
                mujoco.mj_contactForce(m, d, i, f6)
                out[link_of[wheel]] += f6[0]
    return out


def leading_lever_torque(profile):
    """μ N₆ · 1.5 L after a 2 mm grip at slope 4 with `profile`, and the link forces."""
    rig = Rig(mu=0.9, slope=4, squeeze=0.002)
    rig.q_grip = rig.q + profile[:, None] * (rig.q_grip - rig.q)
    rig.grip(settle=1.0)
    n = link_normal_forces(rig.twin)
    return 0.9 * n[-1] * 1.5 * rig.robot.link_length, n


def test_squeeze_at_every_joint_lets_the_leading_link_out_lever_the_joints():
    torque, n = leading_lever_torque(np.ones(6))
    assert n[-2] < 1.0 < n[-1]  # link 5 off, link 6 pressed
    assert torque > THRESHOLD


def test_ramped_ends_keep_the_leading_link_light():
    torque, n = leading_lever_torque(squeeze_profile(6))
    assert torque < 0.5 * THRESHOLD
    assert 0.9 * n.sum() > 3.01 * 9.80665  # and the coil still holds its weight


_CLIMB: dict = {}


def papers_climb_at_slope_4_and_2_mm():
    """0.15 m of the paper's climb at 2 mm, slope 4, held open loop: (result, joint torque peaks
    once the wheels have started, (t, plant height) while climbing); run once."""
    if _CLIMB:
        return _CLIMB["run"]
    robot = default_robot()
    # the grip `make demo` climbed with before it took the recommendation (the analysis rates it at margin 1.46)
    g = plan_grip(robot, plan(robot, PHI, pole_diameter=0.145).helix, Surface(), squeeze=0.002, slope=4,
                  height=0.15)
    peaks, heights = [], []
    with BridgeClient.open("sim://?plant=physics", robot, connect=False) as link:
        twin = simulated(link.port).plant

        def watch(c):
            if c.phase == "climb":
                st = twin.state
                heights.append((c.t, st.height))
                if c.t - heights[0][0] > 0.1:  # the wheels' start is a 10 ms jolt
                    peaks.append(np.abs(st.joint_torque).max())

        # the profile at a squeeze held as commanded (the closed loop sets its own: tests/grip)
        p = ClimbPlan(0.145, PHI, 1 / 60, 0.15, squeeze=g.squeeze, compliance_slope=g.slope,
                      wrap_speed=math.radians(60), grip_loop=False)
        result = Climber(link, robot, p, observer=watch, grip=g.analysis).run()
    _CLIMB["run"] = (result, peaks, heights)
    return _CLIMB["run"]


def test_papers_climb_at_slope_4_and_2_mm_stays_under_the_load_threshold():
    """0.15 m of the paper's climb (a squeeze at every joint at slope 8 stopped at 0.083 m
    with joint 5's pitch at 82 % of stall): no fault, the plant's joint torques under the
    threshold once the wheels have started."""
    result, peaks, _ = papers_climb_at_slope_4_and_2_mm()
    assert result.ok, [f.message for f in result.faults]
    assert max(peaks) < THRESHOLD


@pytest.mark.xfail(strict=True, reason=(
    "no longer within 10 % at the maker's 18.5 V: held open loop, 2 mm at slope 4 presses 43.5 N (plant), just the "
    "43.7 N the climb needs (46.5 N rated at 16.8 V), and the coil wound up by driving skids sideways: 0.881 m/min "
    "(plant, -11.9 %) from 1 s in to the stop, -8.1 % at full speed before the 0.6 s ramp out (sim/physics/README.md)"))
def test_papers_climb_at_slope_4_and_2_mm_climbs_within_10_percent():
    _, _, heights = papers_climb_at_slope_4_and_2_mm()
    (t0, h0), (t1, h1) = next(x for x in heights if x[0] > heights[0][0] + 1.0), heights[-1]
    assert (h1 - h0) / (t1 - t0) * 60 == pytest.approx(1.0, rel=0.10)
