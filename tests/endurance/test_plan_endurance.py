"""`helisnake plan` knows the time: each servo's time to its temperature limit, holding and
climbing, from the grip's torques; `climb --height` is refused up front when the servos
cannot climb there and back down. The reference times are worked out here from the two-node
equations by scipy, not by the planner's own code."""

import json
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from helisnake.cli import main
from helisnake.model import thermal
from helisnake.model.grip import Surface
from helisnake.model.robot import default_robot
from helisnake.planner import endurance, plan, plan_grip

PHI = math.radians(15.0)


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def reference_time(load, ambient=25.0, limit=80.0, start=None):
    """s until the case reaches the limit, integrating the two-node equations from ambient."""
    p = thermal.SERVO_THERMAL
    p_w, p_c = (1.9 * load) ** 2 * 18.5 / 1.9, 0.05 * thermal.FULL_PACK_V
    cw, cc = p.tau_w / p.r_wc, p.tau_c / p.r_ca

    def f(_t, y):
        return [(p_w - (y[0] - y[1]) / p.r_wc) / cw, (p_c + (y[0] - y[1]) / p.r_wc - (y[1] - ambient) / p.r_ca) / cc]
    event = lambda _t, y: y[1] - limit  # noqa: E731
    sol = solve_ivp(f, (0, 1e5), start or [ambient, ambient], events=event, rtol=1e-9, atol=1e-9)
    return sol.t_events[0][0] if len(sol.t_events[0]) else math.inf


@pytest.fixture(scope="module")
def paper():
    robot = default_robot()
    helix = plan(robot, PHI, pole_diameter=0.145).helix
    g = plan_grip(robot, helix, Surface())
    return robot, g, helix.radius


def test_the_binding_servo_is_the_most_loaded_joint_and_its_time_is_the_odes(paper):
    robot, g, _ = paper
    e = endurance(robot, g.strained, 1 / 60, 0.0)
    worst = int(np.argmax(e.hold_load))
    assert e.hold_servo == worst and robot.servo_labels[worst].endswith("pitch")
    assert e.hold_load[worst] == pytest.approx(float(np.max(g.strained.joint_torque)) / robot.joint_stall_torque)
    assert e.hold_time == pytest.approx(reference_time(e.hold_load[worst]), rel=1e-3)
    # climbing 1 m/min and back down: the reach is the climb time at the climbing speed, halved
    assert e.reach == pytest.approx(e.climb_time / 60.0 / 2.0)
    hot = endurance(robot, g.strained, 1 / 60, 0.0, ambient=50.0)
    assert hot.hold_time < 0.6 * e.hold_time


def test_plan_prints_the_binding_servo_and_its_time(capsys, paper):
    robot, g, radius = paper
    code, out, _ = run(capsys, "plan", "--height", "0.3")
    assert code == 0
    # the climb's default: the squeeze loop holds the grip at its target, whatever the plan's squeeze
    e = endurance(robot, g.strained, 1 / 60, 0.3, radius=radius, loop=True)
    line = next(x for x in out.splitlines() if "can hold" in x)
    assert f"can hold {thermal.format_duration(e.hold_time)} at 0.3 m (joint" in line
    assert f"climb {e.reach:.2f} m and back down" in line
    assert "(the squeeze loop's grip" in line and "squeeze lowered" not in line


def test_the_regulated_grip_presses_the_loops_target_and_costs_less_torque(paper):
    """The planner's loads come from the grip at the loop's target force, W/(μ·use) with its
    margin (worked out here from the robot's mass, not by the model's code), and squeeze.py
    regulates to the same force (one home: model/regulated_grip.py)."""
    from helisnake.controller.squeeze import SqueezeLoop
    from helisnake.model.grip import FRICTION_USE, squeeze_profile
    from helisnake.model.regulated_grip import LOOP_MARGIN, regulated
    robot, g, radius = paper
    weight = robot.links * robot.link_mass * 9.81
    target = LOOP_MARGIN * weight / (0.9 * FRICTION_USE)
    r = regulated(robot, radius, g.strained)
    assert r.normal_available == pytest.approx(target, rel=2e-3)
    assert r.squeeze < g.squeeze and float(np.max(r.joint_torque)) < float(np.max(g.strained.joint_torque))
    loop = SqueezeLoop(robot, radius, PHI, np.zeros((robot.links - 1, 3)), squeeze_profile(robot.links - 1),
                       g.analysis, g.squeeze)
    assert loop.target == pytest.approx(target, rel=2e-3)
    e = endurance(robot, g.strained, 1 / 60, 0.0, radius=radius, loop=True)
    assert e.regulated and e.lowered is None  # the loop already holds the need: nothing to lower
    assert e.hold_load.max() == pytest.approx(float(np.max(r.joint_torque)) / robot.joint_stall_torque)
    assert e.hold_time == pytest.approx(reference_time(e.hold_load.max()), rel=1e-3)


def test_lowering_the_squeeze_to_the_grips_need_cools_the_joints(paper):
    robot, g, radius = paper
    e = endurance(robot, g.strained, 1 / 60, 0.0, radius=radius)
    low = e.lowered
    assert low is not None and low.squeeze < g.squeeze
    assert low.hold_load.max() < e.hold_load.max() and low.hold_time > e.hold_time and low.reach > e.reach
    # the grip still holds there: the recommendation's margin, not less
    from helisnake.model.grip import analyse, squeeze_profile
    from helisnake.planner import GRIP_TARGET
    a = analyse(robot, PHI, radius, Surface(), low.squeeze, g.strained.stiffness, None, squeeze_profile(6))
    assert a.grip_margin == pytest.approx(GRIP_TARGET, rel=1e-6)


def test_plan_json_carries_it(capsys):
    code, out, _ = run(capsys, "plan", "--json", "--height", "0.3", "--ambient", "30")
    assert code == 0
    e = json.loads(out)["endurance"]
    assert e["ambient_c"] == 30 and e["temp_limit_c"] == 80 and e["hold_servo"].startswith("joint")
    assert e["hold_s"] == min(s["hold_after_climb_s"] for s in e["servos"] if s["hold_after_climb_s"] is not None)
    assert len(e["servos"]) == 25 and e["charge_mah"] > 0 and e["refusal"] is None


@pytest.mark.parametrize("loop", [True, False], ids=["squeeze loop", "open loop"])
def test_climb_refused_up_front_when_it_cannot_come_back_down(capsys, paper, loop):
    robot, g, radius = paper
    reach = endurance(robot, g.strained, 1 / 60, 0.0, radius=radius, loop=loop).best_reach
    code, out, err = run(capsys, "climb", "--pole-diameter", "0.145", "--height", f"{reach * 1.2:.2f}",
                         *([] if loop else ["--open-loop-grip"]))
    assert code != 0 and err.count("\n") == 1 and "Traceback" not in err
    assert "--height" in err and "joint 3 pitch (id 8)" in err and f"at most {reach:.2f} m" in err
    assert "height" not in out  # refused before anything moved


@pytest.mark.parametrize("argv, says", [
    (["plan", "--ambient", "90"], "--ambient 90 °C must be >= -5 and <= 80"),
    (["climb", "--height", "0.1", "--ambient", "-20"], "--ambient -20 °C must be >= -5 and <= 80"),
    (["climb", "--height", "0.1", "--port", "sim://?plant=physics&ambient=99"], "ambient=99.0 out of range"),
    (["climb", "--height", "0.1", "--port", "sim://?plant=physics&battery=50"], "battery=50.0 out of range"),
    (["climb", "--height", "0.1", "--port", "sim://?plant=physics&battery=1"], "battery=1 A·h is too weak"),
    (["climb", "--height", "0.1", "--port", "sim://?ambient=30"], "ambient= needs plant=physics"),
    (["climb", "--height", "0.1", "--speed", "fast"], "not a number: 'fast'"),
    (["descend", "--height", "0.1", "--speed", "auto"], "--speed auto chooses a climb's speed"),
    (["climb", "--height", "0.1", "--port", "sim://?plant=physics&battery=0.05"], "battery=0.05 out of range"),
])
def test_bad_thermal_and_battery_input_is_one_line(capsys, argv, says):
    code, _, err = run(capsys, *argv)
    assert code != 0 and err.count("\n") == 1 and err.startswith("helisnake: error: ") and says in err, err
