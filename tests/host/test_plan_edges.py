"""The plan at edges the mutation gate found no test looking at (docs/mutation.md): the
slowest climb a refusal names, and the realised pitch of a wide coil whose joints turn little."""

import math

import pytest

from helisnake.errors import ServoRangeError
from helisnake.model.helix import link_frames, make_helix
from helisnake.model.kinematics import inverse_kinematics
from helisnake.model.robot import default_robot
from helisnake.planner import plan, realised_rise_sine

ROBOT = default_robot()
PHI = math.radians(15.0)


@pytest.mark.parametrize("asked", [1e-5, 1e-4])
def test_a_climb_too_slow_to_turn_the_wheels_names_the_slowest_one_whatever_was_asked(asked):
    """Half a Moving Speed unit rounds to one: 0.5 / units_per_rpm rpm, × 2π/60 rad/s, rolls
    the coil up at ω r_w sin φ. The slowest climb is that, in m/min, however slow the ask."""
    rpm = 0.5 / ROBOT.wheel_units_per_rpm
    slowest = rpm * 2 * math.pi / 60 * ROBOT.wheel_radius * math.sin(PHI) * 60
    with pytest.raises(ServoRangeError, match="rounds to 0") as e:
        plan(ROBOT, PHI, pole_diameter=0.145, climb_speed=asked / 60)
    assert f"(the slowest climb is {slowest:.3g} m/min)" in str(e.value)


def test_a_wide_coil_whose_joints_turn_little_still_has_its_pitch():
    """On a 1 m coil each joint turns about 0.19 / 0.5 rad, so its rotation's axis vector
    (2 sin of the angle) is under 1: the realised pitch is still the planned 15° within the
    servos' 0.29° units."""
    h = make_helix(PHI, 7, 0.19, radius=0.5, wheel_offset=0.055)
    q = inverse_kinematics(link_frames(h))
    assert math.degrees(math.asin(realised_rise_sine(ROBOT, q))) == pytest.approx(15.0, abs=0.3)


def test_a_taper_that_leaves_no_pole_names_the_diameter_it_would_have_at_the_top():
    """0.145 m narrowing by 0.5 m/m over 0.3 m: 0.145 − 0.15 = −0.005 m at the top."""
    from helisnake.errors import GeometryError
    from helisnake.model.grip import Surface
    from helisnake.planner import plan_grip
    h = make_helix(PHI, 7, 0.19, pole_diameter=0.145, wheel_offset=0.055)
    with pytest.raises(GeometryError, match=r"narrows the pole from 0\.145 m to -0\.005 m"):
        plan_grip(ROBOT, h, Surface(), taper=-0.5, height=0.3)


def test_a_plan_starts_link_0_at_angle_0_and_height_0_unless_told():
    """theta0 and height0 default to the model's origin: link 0's midpoint at (0, 0, R) in the
    model's frame (y up the pole), R = 0.0725 + 0.055 m."""
    p = plan(ROBOT, PHI, pole_diameter=0.145)
    assert list(p.frames.midpoints[0]) == pytest.approx([0.0, 0.0, 0.1275], abs=1e-12)
    moved = plan(ROBOT, PHI, pole_diameter=0.145, theta0=0.3, height0=0.2)
    assert moved.frames.midpoints[0][1] == pytest.approx(0.2)
