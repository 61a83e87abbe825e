"""The grip estimator's pieces against hand-derived numbers (no twin): the compliance law read
backwards, the normal force by virtual work, the pole from the pressed coil."""
import math

import numpy as np
import pytest

from helisnake.controller.grip_sense import GripSense
from helisnake.link import ServoState
from helisnake.model import grip_feel
from helisnake.model.helix import link_frames, make_helix
from helisnake.model.kinematics import inverse_kinematics
from helisnake.model.robot import default_robot
from helisnake.servo.mapping import UNITS_PER_RAD

ROBOT = default_robot()
PHI = math.radians(15.0)
R = 0.1275  # m, the paper's coil on its 0.145 m pole
UNIT = 1.0 / UNITS_PER_RAD  # rad, one position unit


def joint(index, position, torque, volts=18.5):
    """Telemetry of joint `index`: torque is Present Load × 3.7 N·m, as the link reports it."""
    return ServoState(index, index + 1, "joint", True, False, 0, position, 0.0, torque, volts, 32.0, 1.0)


def test_joint_torque_is_present_load_within_the_bounds_its_error_sets():
    """Slope 4, margin 1, punch 32 (e-manual law): 2 units off the goal the duty is
    32/1023 + (2 − 1)(1 − 32/1023)/(4 − 1) = 0.354, 1.311 N·m; one unit either side
    bounds it to 0 (at the margin) .. 0.677 (2.506 N·m). At the maker's 18.5 V."""
    sense = GripSense(ROBOT, R, PHI, slope=4)
    goal = np.zeros((6, 3))
    servos = {0: joint(0, -2 * UNIT, 2.0), 1: joint(1, -2 * UNIT, 3.0), 2: joint(2, -2 * UNIT, math.nan),
              3: joint(3, -2 * UNIT, -1.0)}
    tau = sense.joint_torques(servos, goal).ravel()
    assert tau[0] == pytest.approx(2.0)  # the load, inside the bounds
    assert tau[1] == pytest.approx(3.7 * (32 / 1023 + 2 * (1 - 32 / 1023) / 3))  # clipped to 2.506
    assert tau[2] == pytest.approx(3.7 * (32 / 1023 + (1 - 32 / 1023) / 3))  # no load: the law
    assert tau[3] == pytest.approx(0.0)  # a load pushing away from the goal: at most the margin's 0
    assert np.all(tau[4:] == 0.0)  # not read yet


def test_a_sagging_supply_scales_every_torque_by_its_voltage():
    """The maker's 3.7 N·m stall is at 18.5 V; at 16.0 V a DC motor's stall is 16/18.5 of it, and
    Present Load (a duty) is a share of that: the same registers, 0.865 of the torques above."""
    sense = GripSense(ROBOT, R, PHI, slope=4)
    goal = np.zeros((6, 3))
    servos = {0: joint(0, -2 * UNIT, 2.0, 16.0), 1: joint(1, -2 * UNIT, 3.0, 16.0),
              2: joint(2, -2 * UNIT, math.nan, 16.0)}
    tau = sense.joint_torques(servos, goal).ravel()
    k = 16.0 / 18.5
    assert tau[0] == pytest.approx(2.0 * k)
    assert tau[1] == pytest.approx(3.7 * k * (32 / 1023 + 2 * (1 - 32 / 1023) / 3))
    assert tau[2] == pytest.approx(3.7 * k * (32 / 1023 + (1 - 32 / 1023) / 3))
    # the share of stall is the duty, whatever the supply: 3.0 N·m of load clipped to 0.677
    feel = sense.feel(0.0, servos, goal, math.sin(PHI))
    assert feel.torque_share == pytest.approx(32 / 1023 + 2 * (1 - 32 / 1023) / 3)


def test_normal_force_by_virtual_work_matches_the_grip_analysis_stiffness():
    """model/grip.py: the paper's coil squeezed at every joint, the pitch held, gives
    C = 1770 m⁻² (ΣN = k C s). The joints' torques −k a s at each joint must give the same."""
    a = grip_feel.radial_mode(ROBOT, R, PHI)
    k, s = 100.0, 1e-3
    tau = np.tile(-k * a * s, (6, 1))
    assert grip_feel.normal_force(tau, a) == pytest.approx(k * 1770 * s, rel=0.01)


@pytest.mark.parametrize("pole, pitch_deg", [(0.145, 15.0), (0.12, 20.0), (0.2, 12.0)])
def test_the_pressed_coil_gives_the_pole(pole, pitch_deg):
    h = make_helix(math.radians(pitch_deg), 7, 0.19, pole_diameter=pole, wheel_offset=ROBOT.wheel_offset)
    q = inverse_kinematics(link_frames(h))
    q = q + np.random.default_rng(1).uniform(-0.5, 0.5, q.shape) * UNIT  # whole position units
    radius, pitch = grip_feel.held_coil(ROBOT, q, R, PHI)
    assert grip_feel.pole_diameter(ROBOT, radius) == pytest.approx(pole, abs=0.5e-3)
    assert math.degrees(pitch) == pytest.approx(pitch_deg, abs=0.1)


def test_a_straight_chain_is_no_coil():
    from helisnake.errors import GeometryError
    with pytest.raises(GeometryError, match="do not hold a coil"):
        grip_feel.held_coil(ROBOT, np.zeros((6, 3)), R, PHI)
