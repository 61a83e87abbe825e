"""A sagging battery brings the robot back to the ground while it still can, on the twin.

The pack is nearly empty (SOC_START of its charge at the start, the twin's 2.2 A·h 4S pack):
holding, the 25 servos draw ~3.5 A and it falls into the knee of its discharge curve, ~0.7 V a
minute (model/thermal.py). The climb's guard forecasts the bus voltage's trend to the lowest
supply the grip stands (controller/supply.py: on the paper's pole 13.7 V, where the squeeze
loop's worst joint would reach the health check's 80 % overload threshold of the stall left)
and descends before it. Ground truth is the twin's: its height, its supply, its shutdown
latches. Without the forecast the robot holds on into the sag (shown once, below)."""

import math

import numpy as np
import pytest

from helisnake.controller.climber import Climber, ClimbPlan
from helisnake.link import BridgeClient
from helisnake.model import thermal
from helisnake.model.grip import Surface
from helisnake.model.robot import default_robot
from helisnake.planner import plan, plan_grip
from helisnake.sim.port import simulated

pytest.importorskip("mujoco")
# ~100 s of simulated hold each: well past pytest's 300 s on a loaded machine
pytestmark = pytest.mark.timeout(1200)

PHI = math.radians(15.0)
POLE = 0.145
HEIGHT = 0.1
SOC_START = 0.07  # of the pack's charge: 14.5 V at rest, ~14.2 V holding
HOLD = 90.0  # s asked for: the forecast turns back about a minute into it


def run(guarded: bool = True):
    robot = default_robot()
    g = plan_grip(robot, plan(robot, PHI, pole_diameter=POLE).helix, Surface())
    seen = {"min_v_up": math.inf, "off": False, "final": math.nan, "down_v": math.nan, "top": 0.0}
    with BridgeClient.open("sim://?plant=physics", robot, connect=False) as link:
        twin = simulated(link.port).plant
        twin.heat.soc = SOC_START  # the fault: a pack put on the robot nearly empty
        p = ClimbPlan(POLE, PHI, 1 / 60, HEIGHT, squeeze=g.squeeze, compliance_slope=g.slope, hold_time=HOLD)
        climber = Climber(link, robot, p, grip=g.analysis)
        if not guarded:  # the forecast never sees the fall
            climber.supply.forecast = lambda t, limit: type(climber.supply).forecast(climber.supply, -math.inf, limit)

        def observe(c):
            st = twin.state
            seen["off"] = seen["off"] or bool(st.torque_off)
            seen["top"] = max(seen["top"], st.height)
            if st.height > 0.01:  # up the pole: the supply it stood on
                seen["min_v_up"] = min(seen["min_v_up"], st.supply_v)
            elif seen["top"] > 0.05 and math.isnan(seen["down_v"]):
                seen["down_v"] = st.supply_v  # back at the foot
        climber.observer = observe
        result = climber.run()
        seen["final"] = twin.state.height
        seen["floor"] = climber._supply_floor
    return result, seen


@pytest.fixture(scope="module")
def guarded():
    return run()


def test_the_robot_comes_down_before_the_supply_sags_below_what_the_grip_stands(guarded):
    result, seen = guarded
    said = [a for a in result.thermal_actions if a.startswith("the supply would fall")]
    assert said and "descending now" in said[0], result.thermal_actions
    assert not result.faults and result.in_hold
    assert seen["top"] > 0.6 * HEIGHT  # it climbed (by odometry: the wound-up coil skids, ~25 % less), then
    assert -0.12 < seen["final"] < 0.02  # back at the foot (a fallen coil lies on the floor, 0.15 m below)
    assert not seen["off"]
    # up the pole the supply never fell below the health check's lowest (ground truth)
    assert seen["min_v_up"] > 12.0 and seen["down_v"] > 12.0
    assert 12.0 < seen["floor"] < thermal.FULL_PACK_V


def test_without_the_forecast_the_robot_holds_on_into_the_sag():
    result, seen = run(guarded=False)
    assert not any(a.startswith("the supply would fall") for a in result.thermal_actions)
    # still on the pole when the supply had fallen below the grip's floor
    assert seen["min_v_up"] < seen["floor"]
