"""The squeeze loop's law against its own stated rules, fed a made-up feel (no twin): inside the
estimate's band the squeeze stands; outside it the loop acts until the force is back within the
settle band; the joints' headroom gates tightening; a joint above its share loosens at once."""
import math

import numpy as np
import pytest

from helisnake.controller import squeeze
from helisnake.controller.grip_sense import GripFeel
from helisnake.controller.shape import helix_joint_angles
from helisnake.controller.squeeze import SqueezeLoop
from helisnake.model.grip import Surface, squeeze_profile
from helisnake.model.robot import default_robot
from helisnake.planner import plan, plan_grip

PHI = math.radians(15.0)
ROBOT = default_robot()


def loop():
    p = plan(ROBOT, PHI, pole_diameter=0.145)
    g = plan_grip(ROBOT, p.helix, Surface())
    coil = helix_joint_angles(ROBOT, PHI, 1.0 / p.helix.radius)
    return SqueezeLoop(ROBOT, p.helix.radius, PHI, coil, squeeze_profile(ROBOT.links - 1), g.analysis, g.squeeze)


def feel(normal, share=0.3):
    return GripFeel(np.zeros((ROBOT.links - 1, 3)), normal, math.nan, math.nan, share)


def run(lp, normal, share=0.3, seconds=1.0):
    """Step the loop on at 100 Hz for `seconds` with a steady feel; the squeeze at the end."""
    t0 = 0.0 if lp._last_t is None else lp._last_t  # noqa: SLF001 - where the loop's clock stands
    for k in range(1, round(seconds * 100) + 1):
        lp.step(t0 + k / 100, feel(normal, share))
    return lp.squeeze


def test_a_force_inside_the_band_leaves_the_squeeze_alone():
    lp = loop()
    run(lp, lp.target)  # settled on the target: no longer acting
    s = lp.squeeze
    # the estimate wanders within 15 % of the target (its accuracy): nothing moves
    for k, n in enumerate((0.9, 1.12, 0.87, 1.1)):
        run(lp, n * lp.target, seconds=1.0)
        assert lp.squeeze == s


def test_outside_the_band_it_acts_until_within_the_settle_band():
    lp = loop()
    run(lp, lp.target)
    s = lp.squeeze
    run(lp, 0.8 * lp.target, seconds=0.3)  # 20 % short: tighten
    assert lp.squeeze > s
    # still acting at 10 % short (inside the band, outside the settle band)
    s = lp.squeeze
    run(lp, 0.9 * lp.target, seconds=0.5)
    assert lp.squeeze > s
    run(lp, 0.97 * lp.target, seconds=0.5)  # within 5 %: it stops ...
    s = lp.squeeze
    run(lp, 0.9 * lp.target, seconds=0.5)  # ... and 10 % off is left alone again
    assert lp.squeeze == s


def test_no_tightening_without_headroom_and_loosening_above_the_share():
    lp = loop()
    s = run(lp, 0.5 * lp.target, share=squeeze.TORQUE_SHARE - 0.05)  # short of force, joints at 0.65
    assert s == lp.state.squeeze and lp.state.limited
    assert s == pytest.approx(lp.squeeze) and s <= loop().squeeze  # it did not tighten
    before = lp.squeeze
    run(lp, 0.5 * lp.target, share=squeeze.TORQUE_SHARE + 0.01, seconds=0.5)
    assert lp.squeeze == pytest.approx(before - 0.5 * squeeze.MAX_RATE, abs=0.02e-3)  # loosens at MAX_RATE
    run(lp, 0.5 * lp.target, share=squeeze.TORQUE_SHARE - squeeze.SHARE_SPAN - 0.05, seconds=0.5)
    assert lp.squeeze > before - 0.5 * squeeze.MAX_RATE  # headroom again: it tightens


@pytest.mark.parametrize("held", [0.0015, 0.002, 0.0031])
def test_it_starts_from_the_squeeze_the_goals_hold(held):
    """A descent starts from the joints' goals as a climb left them (controller/descend.py): the
    loop finds the squeeze of that coil, from the goals alone, and goes on from there."""
    lp = loop()
    ref = loop()
    ref.squeeze = held
    goals = ref.goals()
    assert lp.squeeze != held
    assert lp.hold_from(goals) == pytest.approx(held, abs=1e-6)
    assert np.allclose(lp.goals(), goals, atol=1e-6)
    # whole position units (0.29°) still give it within a tenth of a millimetre
    units = np.round(goals / math.radians(300 / 1024)) * math.radians(300 / 1024)
    assert loop().hold_from(units) == pytest.approx(held, abs=1e-4)
