"""check_coil's two bounds from both sides, with the geometry worked by hand: a coil of n links
of length L at pitch φ on a helix of radius R makes about n L cos φ / (2π R) turns."""

import math

import pytest

from helisnake.errors import GeometryError
from helisnake.model.robot import default_robot
from helisnake.planner import plan

ROBOT = default_robot()
PHI = math.radians(15.0)


def pole_for_turns(turns: float) -> float:
    """m: the pole diameter on which the paper robot's 7 links of 0.19 m at 15°, its wheels
    0.055 m below the centre line, make `turns` turns."""
    radius = 7 * 0.19 * math.cos(PHI) / (2 * math.pi * turns)
    return 2 * (radius - 0.055)


@pytest.mark.parametrize("turns", [0.75, 0.85, 0.95])
def test_less_than_one_turn_is_refused(turns):
    with pytest.raises(GeometryError, match="turns of the pole; it must make at least 1 to grip it"):
        plan(ROBOT, PHI, pole_diameter=pole_for_turns(turns))


@pytest.mark.parametrize("turns", [1.15, 1.3])
def test_more_than_one_turn_is_planned(turns):
    p = plan(ROBOT, PHI, pole_diameter=pole_for_turns(turns))
    assert p.helix.turns == pytest.approx(turns, rel=0.1)  # the links are chords, not arcs


@pytest.mark.parametrize("above, refused", [(0.0, False), (0.0015, False), (0.0025, True), (0.004, True)])
def test_wheels_that_would_not_reach_the_pole(above, refused):
    """The centre-line may sit up to 2 mm above the robot's wheel offset (0.055 m): a wheel's
    tyre gives that much. 2.5 mm above, the wheels hang off the pole."""
    if refused:
        with pytest.raises(GeometryError, match="the wheels would not reach the pole"):
            plan(ROBOT, PHI, pole_diameter=0.145, wheel_offset=0.055 + above)
    else:
        assert plan(ROBOT, PHI, pole_diameter=0.145, wheel_offset=0.055 + above).helix.wheel_offset == \
            pytest.approx(0.055 + above)
