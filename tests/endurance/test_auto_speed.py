"""`climb --speed auto` on the twin: the thermally constrained speed climbs to the top faster
than the fixed 1 m/min, on the same pole, in the same warm world (45 °C) with the same
Temperature Limit, and no servo crosses it (ground truth: the twin's case nodes, where the
alarm looks, and its shutdown latches). With the factory 80 °C both reach the top; with the
limit at 57 °C the fixed climb's thermal guard turns it back short of the top (the heat is
spent by the second: slower is hotter), where auto gets there. The choice is said, with
what it came from.

The grip bounds the choice too: at the maker's 18.5 V rating a start from rest straight to
the cap's 3 m/min slides the coil (the drive's first pull sheds the squeeze loop's grip before
the loop can answer), as does a stop from it in one wheel ramp. So the climb starts at the
plan's speed and rises, and slows, by that step a ramp (climb_speed.grip_ceiling).

The twin's windings are not the measure: the model puts a joint's winding 110 K above its
case at the regulated grip's 0.59 of stall (R_wc 9 K/W, model/thermal.py), past 80 °C
seconds after the grip at any speed; the alarm, and so the limit, is the case's.

The height sensor is fitted, so both climbs close on the true height: by odometry alone the
coil's wound-up wheels skid sideways and the plant climbs ~13 % less than the wheels roll
(sim/physics/README.md), which would blur the comparison of two speeds."""

import math
from dataclasses import replace

import numpy as np
import pytest

from helisnake.controller.climber import Climber, ClimbPlan
from helisnake.controller.options import option
from helisnake.link import BridgeClient
from helisnake.model import climb_speed
from helisnake.model.grip import Surface
from helisnake.model.rangefinder import HeightSensor
from helisnake.model.robot import default_robot
from helisnake.planner import plan, plan_grip
from helisnake.servo.dxl import TEMP_LIMIT, WRITE
from helisnake.sim.port import simulated

pytest.importorskip("mujoco")

PHI = math.radians(15.0)
AMBIENT = 45.0
# °C, register 11 on every servo: low enough that the fixed speed's guard turns back (at the
# maker's 18.5 V rating the fixed climb reaches the top with the 62 °C of the guard's world)
LOW_LIMIT = 57
HEIGHT = 0.3


def climb(auto: bool, limit: int = 80):
    robot = replace(default_robot(), height_sensor=HeightSensor())
    g = plan_grip(robot, plan(robot, PHI, pole_diameter=0.145).helix, Surface())
    peak = {"case": -math.inf, "winding": -math.inf, "off": False, "height": 0.0}
    with BridgeClient.open(f"sim://?plant=physics&sensor=tof&ambient={AMBIENT:g}", robot, connect=False) as link:
        twin = simulated(link.port).plant
        for sid in robot.servo_ids:
            twin.bus.servo(sid).handle(WRITE, bytes([TEMP_LIMIT, limit]))
        p = ClimbPlan(0.145, PHI, 1 / 60, HEIGHT, squeeze=g.squeeze, compliance_slope=g.slope, hold_time=0.5,
                      ambient=AMBIENT, auto_speed=auto)
        climber = Climber(link, robot, p, grip=g.analysis)

        def observe(c):
            st = twin.state
            peak["case"] = max(peak["case"], float(np.max(st.case_c)))
            peak["winding"] = max(peak["winding"], float(np.max(st.winding_c)))
            peak["off"] = peak["off"] or bool(st.torque_off)
            peak["height"] = max(peak["height"], st.height)
        climber.observer = observe
        result = climber.run()
        peak["final"] = twin.state.height
    climbs = [ph for ph in result.phases if ph.name == "climb"]  # a pause splits it in two
    return result, climbs[-1].end_s - climbs[0].start_s, peak


@pytest.fixture(scope="module")
def both():
    return climb(False), climb(True)


@pytest.fixture(scope="module")
def low_limit():
    return climb(False, LOW_LIMIT), climb(True, LOW_LIMIT)


def test_auto_is_faster_to_the_top_with_no_limit_crossed(both):
    (fixed, t_fixed, p_fixed), (auto, t_auto, p_auto) = both
    assert fixed.reached and auto.reached and not fixed.faults and not auto.faults
    assert p_auto["height"] > 0.8 * HEIGHT and p_fixed["height"] > 0.8 * HEIGHT  # the plant climbed
    assert t_auto < 0.6 * t_fixed, (t_auto, t_fixed)
    for p in (p_fixed, p_auto):
        assert not p["off"] and p["case"] < 80 - climb_speed.TEMPERATURE_MARGIN_C


def test_at_a_low_limit_auto_gets_to_the_top_where_the_fixed_speed_turns_back(low_limit):
    (fixed, _, p_fixed), (auto, _, p_auto) = low_limit
    assert not fixed.reached and any("descending now" in a for a in fixed.thermal_actions)
    # and it came back down: the wound-up coil's drag on the way (the wheels' carry) does not stop
    # it. The plant slides past the start as it stops (9 cm here, on the squeeze loop's grip: the
    # descent's slide is the grip issue's); a fallen coil would lie on the floor, 0.15 m below
    assert not fixed.faults and fixed.in_hold and -0.12 < p_fixed["final"] < 0.05
    assert auto.reached and not auto.faults and p_auto["height"] > 0.8 * HEIGHT
    for p in (p_fixed, p_auto):
        assert not p["off"] and p["case"] < LOW_LIMIT


def test_auto_says_what_it_chose_and_why(low_limit):
    _, (auto, _, _) = low_limit
    said = [a for a in auto.thermal_actions if a.startswith("speed auto:")]
    assert said and "m/min" in said[0] and " V " in said[0] and f"{LOW_LIMIT - 5:g} °C" in said[0]
    cap = option("speed").word_range.high
    assert 1 / 60 < auto.speed_chosen <= cap


def test_the_choice_follows_the_wheels_speed_torque_line():
    """Independent of the module: τ_s V/V₀ (1 − ω/(ω₀ V/V₀)) ≥ 2 τ_need, solved by hand, with
    V₀ the maker's 18.5 V of the stall and no-load figures."""
    robot = default_robot()
    v, load = 14.0, 0.2  # a sagging pack, a heavy wheel
    scale = v / 18.5
    omega = robot.wheel_no_load_speed * scale * (1 - 2 * load / scale)
    assert climb_speed.wheel_speed_ceiling(robot, v, load) == pytest.approx(omega)
    assert climb_speed.wheel_speed_ceiling(robot, 16.8, 0.6) == 0.0  # cannot give 2 × 0.6 of stall
    assert climb_speed.climb_speed(robot, PHI, omega) == pytest.approx(omega * 0.05 * math.sin(PHI))
    # the heat bounds the speed from below: 0.2 m to go and 0.3 m down at 1 m/min in 60 s
    assert climb_speed.slowest_speed(60.0, 0.2, 0.3, 1 / 60) == pytest.approx(0.2 / (60 - 18 - 15))
    assert climb_speed.slowest_speed(20.0, 0.2, 0.3, 1 / 60) == math.inf
    # the grip: from rest no faster than the step the plan climbs at, then a step a ramp
    assert climb_speed.grip_ceiling(0.0, 1 / 60) == pytest.approx(1 / 60)
    assert climb_speed.grip_ceiling(2 / 60, 1 / 60) == pytest.approx(3 / 60)


def test_the_climb_starts_within_the_grip_and_rises_a_step_at_a_time(both):
    """The first choice is the plan's speed (from rest), each next at most one step above the
    last, and the speed reached is the cap (the wheels and the heat allow more)."""
    _, (auto, _, _) = both
    said = [a for a in auto.thermal_actions if a.startswith("speed auto:")]
    chosen = [float(a.split()[2]) for a in said]  # m/min
    assert chosen[0] == pytest.approx(1.0) and "the grip, ramped from the running speed" in said[0]
    assert all(b - a <= 1.0 + 1e-9 for a, b in zip(chosen, chosen[1:], strict=False))
    assert chosen[-1] == pytest.approx(option("speed").word_range.high * 60)
