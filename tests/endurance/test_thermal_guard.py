"""The climb stays within the servos' temperature limits, on the twin: the observer's winding
estimate follows the twin's winding, and before a hold becomes unsustainable the controller
lowers the squeeze and then brings the robot back to the ground before any servo's alarm
shuts it down (ground truth: the twin's height and its servos' shutdown latches).

The world is warm (ambient 45 °C) and its servos' Temperature Limit (register 11) is set to
62 °C, below the controller's 70 °C health limit: without the observer nothing sees the
alarm coming, the servo shuts down on the pole and the coil falls (shown once, in
test_without_the_observer_the_servo_shuts_down_on_the_pole)."""

import math

import numpy as np
import pytest

from helisnake.controller.climber import Climber, ClimbPlan
from helisnake.link import BridgeClient
from helisnake.model.grip import Surface
from helisnake.model.robot import default_robot
from helisnake.planner import plan, plan_grip
from helisnake.servo.dxl import TEMP_LIMIT, WRITE
from helisnake.sim.port import simulated

pytest.importorskip("mujoco")

PHI = math.radians(15.0)
AMBIENT = 45.0
LIMIT = 62
HEIGHT = 0.06  # below the 0.075 m where this open-loop squeeze overloads a roll joint at the maker's rating
HOT_W = 8.0  # W a faulty winding makes beyond its torque's I²R


def fly(guard: bool = True, hold: float = 240.0, height: float = HEIGHT):
    robot = default_robot()
    g = plan_grip(robot, plan(robot, PHI, pole_diameter=0.145).helix, Surface())
    trace = []
    with BridgeClient.open(f"sim://?plant=physics&ambient={AMBIENT:g}", robot, connect=False) as link:
        twin = simulated(link.port).plant
        for sid in robot.servo_ids:
            twin.bus.servo(sid).handle(WRITE, bytes([TEMP_LIMIT, LIMIT]))
        # open loop: the guard lowers the planned squeeze itself (with the squeeze loop on, the
        # loop already holds the grip at its need and the guard leaves the squeeze to it)
        p = ClimbPlan(0.145, PHI, 1 / 60, height, squeeze=g.squeeze, compliance_slope=g.slope, hold_time=hold,
                      ambient=AMBIENT, grip_loop=False)
        climber = Climber(link, robot, p, grip=g.analysis)
        if not guard:
            climber._thermal_watch = lambda: None  # the observer removed

        def observe(c):
            st = twin.state
            w, _ = climber.thermal.estimates(link.clock.now())
            err = np.abs(w - st.winding_c)
            trace.append((c.t, c.phase, st.height, st.torque_off, np.nanmax(err) if np.isfinite(err).any() else math.nan,
                          float(np.max(st.case_c))))
        climber.observer = observe
        result = climber.run()
        link.sleep(2.0)  # the world goes on: where is the robot once it holds?
        final = twin.state
    return result, trace, final


@pytest.fixture(scope="module")
def guarded():
    return fly()


def test_the_observer_follows_the_winding(guarded):
    _, trace, _ = guarded
    holding = [t for t in trace if t[1] == "hold" and t[2] > HEIGHT / 2]
    assert len(holding) > 1000
    assert max(t[4] for t in holding) <= 3.0  # °C, the target


def test_the_robot_is_back_on_the_ground_before_any_shutdown(guarded):
    result, trace, final = guarded
    assert not any(t[3] for t in trace) and not final.torque_off  # no servo ever shut down
    assert max(t[5] for t in trace) < LIMIT  # no case reached its limit
    # back down where the climb started (the descent slides a few cm further on the lowered
    # squeeze), standing still there: a fallen coil would lie on the floor, 0.15 m below
    assert -0.05 < final.height < 0.02 and abs(final.v_z) < 1e-3 and result.in_hold
    phases = [p.name for p in result.phases]
    assert "descend" in phases and phases.index("descend") > phases.index("hold")
    assert any("squeeze lowered" in a for a in result.thermal_actions)
    assert any(f"its {LIMIT} °C limit" in a and "descending now" in a for a in result.thermal_actions)


def test_without_the_observer_the_servo_shuts_down_on_the_pole():
    _, trace, final = fly(guard=False, hold=240.0)
    assert final.torque_off  # a servo's alarm switched its torque off on the pole
    off = next(t for t in trace if t[3])
    assert off[2] > HEIGHT / 2  # up there, holding, when it did



def test_a_hot_servo_with_the_squeeze_loop_comes_down_before_it_shuts_down():
    """The climb's default (the squeeze loop on) and a fault in one servo: joint 3 pitch's
    winding takes HOT_W more than its torque makes (a worn gearbox, a shorted turn), which no
    model knows of; the observer sees it through the case sensor, and the robot is back on
    the ground before that servo's alarm (ground truth: the twin's height and latches)."""
    robot = default_robot()
    g = plan_grip(robot, plan(robot, PHI, pole_diameter=0.145).helix, Surface())
    hot = robot.servo_labels.index("joint 3 pitch")
    peak = {"case": -math.inf, "off": False, "height": 0.0}
    with BridgeClient.open(f"sim://?plant=physics&ambient={AMBIENT:g}", robot, connect=False) as link:
        twin = simulated(link.port).plant
        for sid in robot.servo_ids:
            twin.bus.servo(sid).handle(WRITE, bytes([TEMP_LIMIT, LIMIT]))
        twin.heat.extra_power[hot] = HOT_W
        p = ClimbPlan(0.145, PHI, 1 / 60, HEIGHT, squeeze=g.squeeze, compliance_slope=g.slope, hold_time=240.0,
                      ambient=AMBIENT)
        climber = Climber(link, robot, p, grip=g.analysis)

        def observe(c):
            st = twin.state
            peak["case"] = max(peak["case"], float(st.case_c[hot]))
            peak["off"] = peak["off"] or bool(st.torque_off)
            peak["height"] = max(peak["height"], st.height)
        climber.observer = observe
        result = climber.run()
        link.sleep(2.0)
        final = twin.state
    assert peak["height"] > HEIGHT / 2  # it was up there
    assert not peak["off"] and not final.torque_off and peak["case"] < LIMIT
    assert -0.05 < final.height < 0.02 and abs(final.v_z) < 1e-3 and result.in_hold
    assert any("joint 3 pitch" in a and "descending now" in a for a in result.thermal_actions)
