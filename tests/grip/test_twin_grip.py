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
from helisnake.controller.height import HeightSource
from helisnake.model.rangefinder import HeightSensor
from helisnake.model.robot import default_robot
from helisnake.planner import plan, plan_grip
from helisnake.servo.mapping import goal_positions
from helisnake.sim.port import simulated

PHI = math.radians(15.0)
HEIGHT = 0.04  # m up, then down
STALL = 3.7  # N·m, DX-117 and RX-28
_RUNS: dict[float, dict] = {}


def climb_and_descend(pole, sensor=False):
    """Rows of (t, phase, plant height, plant ΣN, estimated ΣN, estimated diameter, |wheel τ| max,
    |joint τ| max, the joints' goals in position units) and the two results; cached per pole
    and sensor."""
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
                             float(np.abs(st.joint_torque).max()), goal_positions(robot, c.joint_goal)))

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


# The 0.2 m pole's coil slides 5 mm settling (its plan, 7 mm at slope 8, holds a joint at 0.87 of
# stall; the loop loosens it as the weight comes on) and slips on the way down: its joints wind up
# to the loop's 0.7 of stall and let go at once (4–8 mm in 0.2 s, plant). The grip, not the descent.
POLE_02_DESCENT = pytest.mark.xfail(strict=True, reason=(
    "0.2 m by odometry alone: the wound-up coil slips 4-8 mm at once on the way down; the descent "
    "ends 11.5 mm below the start (plant)"))


@pytest.mark.parametrize("pole", [0.145, 0.12, 0.17, pytest.param(0.2, marks=POLE_02_DESCENT)])
def test_climbs_and_descends_to_the_start_without_a_fault(pole):
    """By odometry alone. Each stop of the wheels lost 2–3 mm on the twin when they ramped over
    0.3 s (the wound-up coil lets go as they slow, and slips): the paper's pole came back 13.2 mm
    below its start; over 0.6 s 5.4 mm (plant). Judging the grip done while its loop still
    loosened cost more: judged once the loop stands (climber._grip_closing), 6.9 mm at 0.3 s."""
    run = climb_and_descend(pole)
    assert run["up"].ok, [f.message for f in run["up"].faults]
    assert run["down"].ok, [f.message for f in run["down"].faults]
    start = phase_rows(run, "climb")[0][2]
    end = run["rows"][-1][2]
    assert abs(end - start) <= 0.01  # back within 1 cm of where the climb began (plant)


@pytest.mark.parametrize("pole", POLES)
def test_the_descent_starts_from_the_goals_the_climb_left(pole):
    """Descender reads back the joints' Goal Positions and its squeeze loop starts from the squeeze
    they hold: from the plan's squeeze instead it re-pressed 7.0 mm where the climb's loop had left
    7.22 on the 0.2 m pole, a step of the goals with the wheels about to start."""
    rows = climb_and_descend(pole)["rows"]
    first = next(i for i, r in enumerate(rows) if r[1] == "descend")
    held, down = rows[first - 1], rows[first]  # the climb's last hold, the descent's first cycle
    assert held[1] == "hold"
    assert np.array_equal(down[8], held[8])  # from the plan's squeeze: a unit off on every pole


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


@pytest.mark.parametrize("pole", [0.145, 0.12, 0.17, pytest.param(0.2, marks=pytest.mark.xfail(
        strict=True, reason="a false fault at the climb's settle: the coil slides 5 mm as its weight comes on, and "
                            "a lightly pressed wheel reads as pushing its link down (the sign check)"))])
def test_with_the_height_sensor_it_descends_to_the_start(pole):
    """The same climb and descent with the height sensor fitted: both close on the measured height.
    The descent zeroes the sensor standing in hold where it starts (the climb's settle would read
    the wheels' gearbox friction, left by the climb, as a robot 4 times too heavy), so its way down
    is measured too."""
    run = climb_and_descend(pole, sensor=True)
    assert run["up"].ok, [f.message for f in run["up"].faults]
    assert run["down"].ok, [f.message for f in run["down"].faults]
    assert run["down"].height_source == HeightSource.MEASURED
    assert [p.name for p in run["down"].phases] == ["connect", "check", "hold", "descend", "hold"]
    start = phase_rows(run, "climb")[0][2]
    end = run["rows"][-1][2]
    assert abs(end - start) <= 0.01  # back within 1 cm of where the climb began (plant)
