"""The planner's endurance standing still (docs/mutation.md: the gate's survivors): with no
climb the limit comes after the hold time alone, and the summary has no climb to place it in."""

import math

import pytest

from helisnake.model.grip import Surface
from helisnake.model.robot import default_robot
from helisnake.planner import endurance, plan, plan_grip

PHI = math.radians(15.0)


@pytest.fixture(scope="module")
def paper():
    robot = default_robot()
    g = plan_grip(robot, plan(robot, PHI, pole_diameter=0.145).helix, Surface())
    return robot, g


def test_standing_still_the_limit_comes_after_the_hold_time(paper):
    robot, g = paper
    e = endurance(robot, g.strained, 0.0, 0.0)
    # nothing climbs: the hold from ambient is the whole story, to the second
    assert math.isfinite(e.hold_time) and e.hold_time > 60.0
    assert e.limit_time == pytest.approx(e.hold_time, abs=1e-6)
    assert e.hold_time == pytest.approx(float(min(e.hold_s)))


def test_standing_still_the_summary_places_no_limit_on_a_climb(paper):
    robot, g = paper
    for height in (0.0, 1.0):
        text = endurance(robot, g.strained, 0.0, height).summary()
        assert text.startswith("can hold ") and "the limit comes" not in text
