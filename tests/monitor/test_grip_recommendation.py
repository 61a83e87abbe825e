"""plan_grip's recommendation against a brute-force search written from its docstring, the
taper path worked by hand, and the refusals each check makes (docs/mutation.md: the gate's
survivors). The search walks grip.analyse itself, so it follows the grip model as it changes;
what it pins is the planner's rule: a grip margin of at least 1.5 with every holding torque at
most 0.7 of stall, at the stiffest slope of 4, 8, 16, 32 then the smallest squeeze on the
0.5 mm grid up to 10 mm; failing that the same within stall; failing that the best grip."""

import math

import numpy as np
import pytest

from helisnake.errors import GeometryError
from helisnake.model.grip import GripRefused, Surface, analyse, squeeze_profile
from helisnake.model.helix import make_helix
from helisnake.model.robot import default_robot
from helisnake.planner import plan_grip
from helisnake.servo.dxl import slope_stiffness

ROBOT = default_robot()
SLOPES = (4, 8, 16, 32)  # stiffest first
SQUEEZES = tuple(0.5e-3 * i for i in range(1, 21))  # m


def helix(pitch_deg, pole):
    return make_helix(math.radians(pitch_deg), 7, 0.19, pole_diameter=pole, wheel_offset=0.055)


def torque_share(a):
    return float(np.max(a.joint_torque)) / a.stall_torque


def search(h, mass, mu=0.9):
    """(slope, squeeze, analysis) in the recommendation's order."""
    prof = squeeze_profile(ROBOT.links - 1)
    return [(sl, s, analyse(ROBOT, h.pitch, h.radius, Surface(mu), s, slope_stiffness(sl), mass, prof))
            for sl in SLOPES for s in SQUEEZES]


# (pitch °, pole m, mass kg): which branch of the rule picks, by the search's own count below
CASES = [(15, 0.145, 2.0),   # the paper's pole, light: within 0.7 of stall at the stiffest slope
         (10, 0.12, 3.01),   # within 0.7 only at a softer slope; within stall already at slope 4
         (15, 0.145, 3.01),  # nothing within 0.7; within stall at slope 4
         (15, 0.2, 3.01),    # nothing reaches 1.5 within stall: the best grip within stall
         (10, 0.145, 5.0)]   # nothing holds at all: refused


@pytest.mark.parametrize("pitch, pole, mass", CASES)
def test_the_recommendation_is_the_first_setting_the_rule_allows(pitch, pole, mass):
    h = helix(pitch, pole)
    rows = search(h, mass)
    within = [r for r in rows if torque_share(r[2]) <= 1.0]
    cool = [r for r in within if r[2].grip_margin >= 1.5 and torque_share(r[2]) <= 0.7]
    warm = [r for r in within if r[2].grip_margin >= 1.5]
    want = (cool or warm or [max(within, key=lambda r: r[2].grip_margin)])[0]
    g = plan_grip(ROBOT, h, Surface(), mass=mass)
    assert g.recommended
    assert (g.slope, g.squeeze) == (want[0], pytest.approx(want[1]))
    assert g.analysis.grip_margin == pytest.approx(want[2].grip_margin)
    assert g.normal_max == pytest.approx(max(r[2].normal_available for r in within))
    if cool:
        assert torque_share(g.strained) <= 0.7
    if not warm and want[2].grip_margin < 1.0:
        with pytest.raises(GripRefused, match=f"friction 0.9 cannot hold {mass:.1f} kg"):
            g.check()
    else:
        g.check()


def test_the_cases_reach_every_branch():
    """The cases above are chosen to reach each branch of the rule; if the grip model moves
    so far that one no longer does, this says so (pick new cases, the rule stays)."""
    branches = set()
    for pitch, pole, mass in CASES:
        rows = search(helix(pitch, pole), mass)
        within = [r for r in rows if torque_share(r[2]) <= 1.0]
        cool = [r for r in within if r[2].grip_margin >= 1.5 and torque_share(r[2]) <= 0.7]
        warm = [r for r in within if r[2].grip_margin >= 1.5]
        if cool:
            branches.add("cool, stiffest" if cool[0][0] == 4 else "cool, softer")
            if warm[0] != cool[0]:
                branches.add("cool differs from warm")
        elif warm:
            branches.add("warm")
        else:
            best = max(within, key=lambda r: r[2].grip_margin)[2].grip_margin
            branches.add("best, holds" if best >= 1.0 else "best, refused")
    assert branches >= {"cool, stiffest", "cool differs from warm", "warm", "best, holds", "best, refused"}


@pytest.mark.parametrize("taper, weak_top", [(0.02, False), (-0.01, True)])
def test_a_tapered_pole_is_judged_at_both_ends(taper, weak_top):
    """Over a climb of 0.2 m a taper of `taper` m of diameter per m changes the radius by
    taper · 0.2 / 2, and the squeeze with it: 2 mm at the bottom is 4 mm at the top of a pole
    that widens by 0.02 m/m, 1 mm where it narrows by 0.01. The analysis is the weaker end's
    grip, `strained` the end where the joints work hardest."""
    h = helix(15, 0.145)
    top_squeeze = 2e-3 + taper * 0.2 / 2
    assert top_squeeze == pytest.approx(4e-3 if taper > 0 else 1e-3)
    g = plan_grip(ROBOT, h, Surface(), squeeze=2e-3, slope=8, taper=taper, height=0.2)
    prof = squeeze_profile(ROBOT.links - 1)
    bottom, top = (analyse(ROBOT, h.pitch, h.radius, Surface(), s, slope_stiffness(8), None, prof)
                   for s in (2e-3, top_squeeze))
    weak, hard = (top, bottom) if weak_top else (bottom, top)
    assert g.analysis.squeeze == pytest.approx(weak.squeeze)
    assert g.analysis.grip_margin == pytest.approx(weak.grip_margin)
    assert g.strained.squeeze == pytest.approx(hard.squeeze)
    assert torque_share(g.strained) == pytest.approx(torque_share(hard))
    assert g.squeeze == 2e-3 and g.slope == 8 and not g.recommended


def test_a_recommendation_on_a_narrowing_pole_holds_at_its_top():
    h = helix(15, 0.145)
    g = plan_grip(ROBOT, h, Surface(), taper=-0.01, height=0.3)
    # the top's squeeze is 1.5 mm less than the bottom's: the grip is judged there
    assert g.analysis.squeeze == pytest.approx(g.squeeze - 1.5e-3)
    assert g.analysis.grip_margin >= 1.5
    g.check()


def test_a_taper_that_leaves_no_pole_is_refused():
    with pytest.raises(GeometryError, match="no pole is left at the top"):
        plan_grip(ROBOT, helix(15, 0.145), Surface(), taper=-0.5, height=0.3)


def test_wheel_servos_too_weak_for_the_weight_refuse_the_grip():
    """Half of the 14 wheels carry W r_w sin φ, one servo drives both of its link's: on the
    paper's coil 2 · 3.01 kg · g · 0.05 m · sin 15° / 7 = 0.109 N·m per servo. Wheel servos of
    0.09 N·m stall cannot hold it, whatever the grip."""
    weak = default_robot(wheel_stall_torque=0.09)
    need = 2 * 7 * 0.43 * 9.80665 * 0.05 * math.sin(math.radians(15.0)) / 7
    g = plan_grip(weak, helix(15, 0.145), Surface())
    assert g.analysis.wheel_torque == pytest.approx(need)
    with pytest.raises(GripRefused, match=f"a wheel servo must hold {need:.2f} N·m to carry 3.0 kg"):
        g.check()
    # with 0.12 N·m servos the same grip holds
    plan_grip(default_robot(wheel_stall_torque=0.12), helix(15, 0.145), Surface()).check()


def test_joints_beyond_stall_refuse_a_given_grip():
    g = plan_grip(ROBOT, helix(15, 0.145), Surface(), squeeze=10e-3, slope=4)
    assert torque_share(g.strained) > 1.0
    with pytest.raises(GripRefused, match="joints must hold .* beyond the servos' 3.7 N·m stall"):
        g.check()


@pytest.mark.parametrize("mu, give", [(math.nan, 0.0), (0.0, 0.0), (-0.5, 0.0), (3.5, 0.0), (math.inf, 0.0),
                                      (0.9, -1e-3), (0.9, math.nan), (0.9, -0.5)])
def test_an_impossible_surface_is_refused(mu, give):
    with pytest.raises(GripRefused):
        Surface(mu, give)


@pytest.mark.parametrize("mu, give", [(0.05, 0.0), (2.9, 0.0), (3.0, 0.0), (0.9, 2e-3), (0.9, 0.0)])
def test_a_possible_surface_is_taken(mu, give):
    assert (Surface(mu, give).mu, Surface(mu, give).give) == (mu, give)


@pytest.mark.parametrize("squeeze, stiffness", [(-1e-3, 92.0), (-0.5, 92.0), (math.nan, 92.0), (2e-3, 0.0),
                                                (2e-3, -0.5), (2e-3, math.nan), (2e-3, math.inf)])
def test_an_impossible_squeeze_or_stiffness_is_refused(squeeze, stiffness):
    with pytest.raises(GripRefused):
        analyse(ROBOT, math.radians(15), 0.1275, Surface(), squeeze, stiffness)


def test_a_stiffness_below_one_is_still_a_stiffness():
    a = analyse(ROBOT, math.radians(15), 0.1275, Surface(), 2e-3, 0.5)
    assert a.stiffness == 0.5 and a.grip_margin < 1.0
