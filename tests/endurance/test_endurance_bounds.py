"""The planner's endurance where the mutation gate found no test looking (docs/mutation.md):
standing still, a limit met on the way up, the charge a climb draws, the lowered squeeze, the
loads of a short coil."""

import math

import numpy as np
import pytest

from helisnake.model import thermal
from helisnake.model.grip import Surface, analyse, squeeze_profile
from helisnake.model.helix import make_helix
from helisnake.model.robot import default_robot
from helisnake.planner import endurance, plan, plan_grip, servo_loads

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


def test_a_limit_that_comes_while_climbing_is_placed_on_the_climb(paper):
    """At 60 °C ambient a 3 m climb at 1 m/min (180 s up) meets the 80 °C limit on the way:
    the limit is the climbing time, and the summary says how far up, speed × that time. A
    0.1 m climb (6 s) at 25 °C reaches the top first: the limit is 6 s plus the hold there."""
    robot, g = paper
    hot = endurance(robot, g.strained, 1 / 60, 3.0, ambient=60.0)
    assert hot.climb_time < 180.0
    assert hot.limit_time == pytest.approx(hot.climb_time)
    assert f"the limit comes {hot.climb_time / 60:.2f} m up, climbing" in hot.summary()
    short = endurance(robot, g.strained, 1 / 60, 0.1)
    assert short.climb_time > 6.0
    assert short.limit_time == pytest.approx(6.0 + short.hold_time)
    assert "the limit comes" not in short.summary()


def test_the_charge_is_the_bus_current_over_the_way_up_and_down(paper):
    """A·h = I · 2 t_up / 3600 s: 1 m at 1 m/min is 120 s of climbing at the bus current
    the climbing loads draw (thermal.bus_current: copper loss and power out over the supply)."""
    robot, g = paper
    e = endurance(robot, g.strained, 1 / 60, 1.0)
    a = g.strained
    omega = np.concatenate([np.zeros(robot.n_joint_servos),
                            np.full(robot.links, (1 / 60) / (robot.wheel_radius * math.sin(a.pitch)))])
    stall = np.concatenate([np.full(robot.n_joint_servos, a.stall_torque), np.full(robot.links, a.wheel_stall_torque)])
    current = float(np.sum(thermal.bus_current(e.climb_load, e.climb_load * stall * omega, e.supply_v)))
    assert e.charge_ah == pytest.approx(current * 120.0 / 3600.0)
    assert 0.001 < e.charge_ah < 0.5  # a fraction of the 2.2 A·h pack


def test_an_open_loop_squeeze_above_the_need_is_also_judged_lowered(paper):
    """The thermal guard lowers a squeeze to what the grip needs (margin 1.5): a given
    4 mm at slope 4 is well above it, so the endurance carries the lowered case too, whose
    grip margin is the need's."""
    robot, _ = paper
    helix = plan(robot, PHI, pole_diameter=0.145).helix
    g = plan_grip(robot, helix, Surface(), squeeze=4e-3, slope=4)
    e = endurance(robot, g.strained, 1 / 60, 1.0, radius=helix.radius)
    assert e.lowered is not None and e.lowered.squeeze < 4e-3 - 0.25e-3
    low = analyse(robot, PHI, helix.radius, Surface(), e.lowered.squeeze, g.strained.stiffness, None,
                  squeeze_profile(robot.links - 1))
    assert low.grip_margin == pytest.approx(1.5, rel=1e-3)
    # a squeeze already at the need has nothing to lower
    at_need = plan_grip(robot, helix, Surface(), squeeze=e.lowered.squeeze, slope=4)
    assert endurance(robot, at_need.strained, 1 / 60, 1.0, radius=helix.radius).lowered is None


def test_on_a_short_coil_the_joint_with_the_whole_share_holds_the_analysis_torque():
    """Five links, four joints sharing the squeeze 0, ¼, ¼, 0: the joints at ¼ are the most
    squeezed, so they hold the analysis' (worst joint's) torque; the end joints only their weight."""
    five = default_robot(5)
    helix = make_helix(PHI, 5, 0.19, pole_diameter=0.145, wheel_offset=five.wheel_offset)
    a = analyse(five, PHI, helix.radius, Surface(), 3e-3, 92.0, None, squeeze_profile(4))
    loads = servo_loads(five, a)[:12].reshape(4, 3) * a.stall_torque
    np.testing.assert_allclose(loads[1], a.joint_torque)
    np.testing.assert_allclose(loads[2], a.joint_torque)
    np.testing.assert_allclose(loads[0], a.gravity_torque)


def test_standing_still_below_a_height_is_never_refused(paper):
    # no climb to make: the refusal has nothing to judge (and must not divide by the speed)
    robot, g = paper
    assert endurance(robot, g.strained, 0.0, 1.0).refusal() is None
    assert endurance(robot, g.strained, 1 / 60, 0.0).refusal() is None
