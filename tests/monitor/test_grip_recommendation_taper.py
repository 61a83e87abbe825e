"""plan_grip's recommendation on a tapered pole against a brute-force search written from its
docstring (docs/mutation.md: the gate's survivors). The squeeze changes by taper · height / 2
over the climb, so every setting is judged at both ends: its grip where the grip is weaker,
its joints where they work harder. A setting is within stall only when the harder end is."""

import pytest

from helisnake.model.grip import Surface, analyse, squeeze_profile
from helisnake.planner import plan_grip
from helisnake.servo.dxl import slope_stiffness
from tests.monitor.test_grip_recommendation import ROBOT, SLOPES, SQUEEZES, helix
from tests.monitor.test_grip_recommendation import torque_share as share


def settings(h, mass, taper, height):
    """(slope, squeeze, weaker grip, harder joints) in the recommendation's order."""
    prof = squeeze_profile(ROBOT.links - 1)
    out = []
    for sl in SLOPES:
        for s in SQUEEZES:
            ends = [analyse(ROBOT, h.pitch, h.radius, Surface(), x, slope_stiffness(sl), mass, prof)
                    for x in (s, max(0.0, s + taper * height / 2))]
            out.append((sl, s, min(ends, key=lambda a: a.grip_margin), max(ends, key=share)))
    return out


def recommend(h, mass, taper, height):
    found = settings(h, mass, taper, height)
    within = [f for f in found if share(f[3]) <= 1.0]
    for limit in (0.7, 1.0):
        good = [f for f in within if f[2].grip_margin >= 1.5 and share(f[3]) <= limit]
        if good:
            return good[0], within
    return max(within or found, key=lambda f: f[2].grip_margin), within


# a pole that widens by 0.02 m of diameter per m over 0.5 m: 5 mm more squeeze at the top
@pytest.mark.parametrize("pitch, pole, mass", [(15, 0.145, 3.01), (15, 0.2, 3.01), (10, 0.145, 5.0)])
def test_the_recommendation_on_a_widening_pole_keeps_its_top_within_stall(pitch, pole, mass):
    h = helix(pitch, pole)
    (slope, squeeze, weak, hard), within = recommend(h, mass, 0.02, 0.5)
    g = plan_grip(ROBOT, h, Surface(), mass=mass, taper=0.02, height=0.5)
    assert (g.slope, g.squeeze) == (slope, pytest.approx(squeeze))
    assert share(g.strained) == pytest.approx(share(hard))
    assert share(g.strained) <= 1.0 or not within
    assert g.analysis.grip_margin == pytest.approx(weak.grip_margin)
    # the most the coil can press within stall, over the settings whose harder end is within it
    assert g.normal_max == pytest.approx(max((f[2].normal_available for f in within), default=0.0))


def test_the_widening_cases_reach_the_fallback_and_a_top_beyond_stall():
    # the cases above matter only if some settings pass stall at the top alone and the best-grip
    # branch is taken: the search's own count
    found = settings(helix(15, 0.2), 3.01, 0.02, 0.5)
    assert any(share(f[2]) <= 1.0 < share(f[3]) for f in found)
    assert not any(f[2].grip_margin >= 1.5 and share(f[3]) <= 1.0 for f in found)
