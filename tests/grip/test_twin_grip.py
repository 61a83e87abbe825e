"""The grip felt and regulated, the climb's stops and the way down, on the twin (ground truth
from sim/physics: its contact forces, heights and torques).

One short climb and descent per pole, at the planner's recommended grip: the paper's pole
and two it was not fitted on. Open loop (ClimbPlan.grip_loop False) the 0.2 m pole's
recommendation (7 mm at slope 8) overloads a joint while gripping; the loop stops the squeeze
at what the climb needs."""
import math
from dataclasses import replace

import numpy as np
import pytest

from helisnake.controller.climber import Climber, ClimbPlan
from helisnake.controller.descend import Descender
from helisnake.link import BridgeClient
from helisnake.model.grip import Surface
from helisnake.model.rangefinder import HeightSensor
from helisnake.model.robot import default_robot
from helisnake.planner import plan, plan_grip
from helisnake.sim.port import simulated

PHI = math.radians(15.0)
HEIGHT = 0.04  # m up, then down
STALL = 3.7  # N·m, DX-117 and RX-28
_RUNS: dict[float, dict] = {}


def climb_and_descend(pole, sensor=False):
    """Rows of (t, phase, plant height, plant ΣN, estimated ΣN, estimated diameter, |wheel τ| max,
    |joint τ| max) and the two results; cached per pole and sensor."""
    if (pole, sensor) in _RUNS:
        return _RUNS[pole, sensor]
    robot = replace(default_robot(), height_sensor=HeightSensor()) if sensor else default_robot()
    g = plan_grip(robot, plan(robot, PHI, pole_diameter=pole).helix, Surface(), height=HEIGHT)
    rows = []
    with BridgeClient.open(f"sim://?plant=physics&pole_diameter={pole}" + ("&sensor=tof" if sensor else ""), robot,
                           connect=False) as link:
        twin = simulated(link.port).plant

        def watch(c):
            st = twin.state
            if st.released and c.grip is not None:
                rows.append((c.t, str(c.phase), st.height, st.normal_force, c.grip.normal_force,
                             c.grip.pole_diameter, float(np.abs(st.wheel_torque).max()),
                             float(np.abs(st.joint_torque).max())))

        p = ClimbPlan(pole, PHI, 1 / 60, HEIGHT, squeeze=g.squeeze, compliance_slope=g.slope)
        up = Climber(link, robot, p, observer=watch, grip=g.analysis).run()
        down = Descender(link, robot, p, observer=watch, grip=g.analysis).run()
    _RUNS[pole, sensor] = {"rows": rows, "up": up, "down": down}
    return _RUNS[pole, sensor]


def phase_rows(run, name, which=0):
    """The rows of the `which`-th stretch of phase `name`."""
    stretches, last = [], None
    for r in run["rows"]:
        if r[1] == name and last != name:
            stretches.append([])
        if r[1] == name:
            stretches[-1].append(r)
        last = r[1]
    return stretches[which]


POLES = [0.145, 0.12, 0.2]


SKIDS = ("by odometry alone: driving winds the coil up and its wheels skid sideways under the weight, "
         "up and down alike (sim/physics/README.md); the descent ends {} cm below the start (plant)")


# The paper's pole ended 13.2 mm below the start while the grip was judged done with the loop
# still loosening; judged once the loop stands (climber._grip_closing) it ends 6.9 mm below (plant).
@pytest.mark.parametrize("pole", [0.145, 0.12,
                                  pytest.param(0.2, marks=pytest.mark.xfail(strict=True, reason=SKIDS.format(1.6)))])
def test_climbs_and_descends_to_the_start_without_a_fault(pole):
    run = climb_and_descend(pole)
    assert run["up"].ok, [f.message for f in run["up"].faults]
    assert run["down"].ok, [f.message for f in run["down"].faults]
    start = phase_rows(run, "climb")[0][2]
    end = run["rows"][-1][2]
    assert abs(end - start) <= 0.01  # back within 1 cm of where the climb began (plant)


@pytest.mark.parametrize("pole", POLES)
def test_the_wheels_ramp_so_the_stop_does_not_drop_the_robot(pole):
    """A step to 0 in Moving Speed braked every wheel at stall and dropped the coil 2–4 mm."""
    run = climb_and_descend(pole)
    climb, hold = phase_rows(run, "climb"), phase_rows(run, "hold")
    t_stop = climb[-1][0]
    after = [r[2] for r in hold if r[0] < t_stop + 0.5]
    assert climb[-1][2] - min(after) <= 0.5e-3  # plant, m
    for name in ("climb", "descend"):
        rows = phase_rows(run, name)
        ends = [r for r in rows if r[0] < rows[0][0] + 0.5 or r[0] > rows[-1][0] - 0.5]
        assert max(r[6] for r in ends) < 0.5 * STALL  # no wheel near stall at the start or the stop


@pytest.mark.parametrize("pole", POLES)
def test_the_felt_normal_force_is_within_15_percent_of_the_contacts(pole):
    run = climb_and_descend(pole)
    for name in ("settle", "climb", "hold"):
        rows = phase_rows(run, name)
        truth, est = np.mean([r[3] for r in rows]), np.mean([r[4] for r in rows])
        assert est == pytest.approx(truth, rel=0.15), name


@pytest.mark.parametrize("pole", POLES)
def test_the_pressed_coil_measures_the_pole(pole):
    rows = phase_rows(climb_and_descend(pole), "settle")
    assert np.nanmedian([r[5] for r in rows]) == pytest.approx(pole, abs=3e-3)


def test_the_loop_grips_where_the_planned_squeeze_alone_does_not():
    """The 0.17 m pole at its recommendation (5.5 mm at slope 8): open loop the squeeze settles
    the coil crooked (a wheel reads as pushing down: a false wrong-sign fault, or a joint over the
    threshold); the loop stops it where the felt force meets the need, and the coil climbs."""
    robot = default_robot()
    pole = 0.17
    g = plan_grip(robot, plan(robot, PHI, pole_diameter=pole).helix, Surface(), height=0.03)
    heights = []
    with BridgeClient.open(f"sim://?plant=physics&pole_diameter={pole}", robot, connect=False) as link:
        twin = simulated(link.port).plant

        def watch(c):
            if c.phase == "climb":
                heights.append(twin.state.height)

        p = ClimbPlan(pole, PHI, 1 / 60, 0.03, squeeze=g.squeeze, compliance_slope=g.slope)
        result = Climber(link, robot, p, observer=watch, grip=g.analysis).run()
    assert result.ok, [f.message for f in result.faults]
    assert heights[-1] - heights[0] > 0.8 * 0.03  # the plant rose with the odometry


@pytest.mark.parametrize("pole", [0.145, 0.12, pytest.param(0.2, marks=pytest.mark.xfail(
        strict=True, reason="a false fault at the settle: a wheel reads as pushing its link down (the sign check)"))])
def test_with_the_height_sensor_it_descends_to_the_start(pole):
    """The same climb and descent with the height sensor fitted: both close on the measured height."""
    run = climb_and_descend(pole, sensor=True)
    assert run["up"].ok, [f.message for f in run["up"].faults]
    assert run["down"].ok, [f.message for f in run["down"].faults]
    start = phase_rows(run, "climb")[0][2]
    end = run["rows"][-1][2]
    assert abs(end - start) <= 0.01  # back within 1 cm of where the climb began (plant)
