"""climb and descend plan the same grip: `descend --squeeze` once defaulted to 0 (no grip,
no compliance slope written) where climb used the recommendation."""
import pytest

from helisnake.cli import Parser, climb_cmd


def job(*argv):
    p = Parser(prog="helisnake")
    climb_cmd.register(p.add_subparsers(dest="command", required=True))
    return climb_cmd._plan(p.parse_args(list(argv)))  # noqa: SLF001 - the planning step alone


@pytest.mark.parametrize("pole", ["0.145", "0.2"])
def test_descend_grips_as_the_climb_did(pole):
    up = job("climb", "--height", "0.3", "--pole-diameter", pole)
    down = job("descend", "--height", "0.3", "--pole-diameter", pole)
    assert up.plan.squeeze > 0 and up.plan.compliance_slope is not None
    assert (down.plan.squeeze, down.plan.compliance_slope) == (up.plan.squeeze, up.plan.compliance_slope)
    assert down.grip is not None and down.grip.analysis.normal_required == up.grip.analysis.normal_required


def test_a_descent_given_its_squeeze_keeps_it():
    down = job("descend", "--height", "0.3", "--pole-diameter", "0.145", "--squeeze", "0.002", "--compliance-slope", "4")
    assert (down.plan.squeeze, down.plan.compliance_slope) == (0.002, 4)
