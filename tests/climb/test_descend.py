"""Getting the robot down after a fault: `descend` from the coil the fault's hold left,
on the same simulated robot, checked against the plant's ground truth."""

import math

import pytest

from helisnake.cli import main
from helisnake.controller.climber import CheckFailed, Climber, ClimbPlan
from helisnake.controller.descend import Descender
from helisnake.link import BridgeClient
from helisnake.model.robot import default_robot


def test_down_from_a_fault_hold_then_unwrap_at_the_foot():
    robot = default_robot()
    link = BridgeClient.open("sim://?silent=7&silent_at=6", robot, connect=False)
    hook = link.port.plant
    up = Climber(link, robot, ClimbPlan(0.145, math.radians(15), 1 / 60, 0.5)).run()
    assert up.faults[0].kind == "servo_timeout" and up.in_hold
    stuck_at = hook.state.height
    assert 0.02 < stuck_at < 0.5
    link.port.bus.servo(7).faults.silent = False           # the cable is fixed; the robot still holds
    down = Descender(link, robot, ClimbPlan(0.145, math.radians(15), 1 / 60, stuck_at, descend=True)).run()
    assert down.ok, down.faults
    assert [p.name for p in down.phases] == ["connect", "check", "descend", "hold", "unwrap", "hold"]
    assert abs(hook.state.height) < 0.01
    assert all(abs(link.port.bus.servo(i).position - 512) < 4 for i in range(1, 19))   # straight again
    link.close()


def test_descend_refuses_a_robot_that_is_not_coiled(capsys):
    """Driving the wheels of a robot that does not grip the pole would slide it off."""
    assert main(["descend", "--height", "0.1", "--pole-diameter", "0.145"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "the joints are not in the coil of this pole and pitch" in err


def test_descender_needs_the_same_pole_as_the_climb():
    robot = default_robot()
    link = BridgeClient.open("sim://", robot, connect=False)
    assert Climber(link, robot, ClimbPlan(0.145, math.radians(15), 1 / 60, 0.02)).run().ok
    with pytest.raises(CheckFailed, match="not in the coil"):
        Descender(link, robot, ClimbPlan(0.10, math.radians(15), 1 / 60, 0.02)).run()
    link.close()
