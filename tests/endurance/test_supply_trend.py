"""The supply's trend and its forecast (controller/supply.py), against lines worked by hand,
and the lowest supply the grip stands, against the regulated grip's torques."""

import math

import numpy as np
import pytest

from helisnake.controller.supply import WINDOW_S, SupplyTrend, supply_floor
from helisnake.model import regulated_grip, thermal
from helisnake.model.grip import Surface
from helisnake.model.robot import default_robot
from helisnake.planner import plan, plan_grip


def fed(line, t_end: float, every: float = 0.01, quantum: float = 0.1) -> SupplyTrend:
    """A trend fed readings of `line(t)` in Present Voltage's 0.1 V steps, as 25 servos give them."""
    trend = SupplyTrend()
    for t in np.arange(0.0, t_end, every):
        trend.update(float(t), round(line(t) / quantum) * quantum)
    return trend


def test_a_falling_supply_is_forecast_to_its_limit():
    # 16 V falling 1 V/min: at 60 s it reads 15 V, and 13 V comes 120 s later
    f = fed(lambda t: 16.0 - t / 60.0, 60.0).forecast(60.0, 13.0)
    assert f.volts == pytest.approx(15.0, abs=0.02)
    assert f.slope == pytest.approx(-1 / 60.0, rel=0.03)
    assert f.seconds == pytest.approx(120.0, rel=0.03)
    assert f.text().startswith("the supply would fall to its 13.0 V limit in 1 min 5") and "V/min" in f.text()


def test_a_steady_or_rising_supply_never_runs_out():
    assert fed(lambda t: 16.4, 60.0).forecast(60.0, 13.0).seconds > 24 * 3600.0  # rounding's slope
    assert fed(lambda t: 14.0 + t / 600.0, 60.0).forecast(60.0, 13.0).seconds == math.inf


def test_no_forecast_before_the_window_has_filled():
    # the drive starting drops the bus by I·R at once: a short history would read it as a fall
    f = fed(lambda t: 16.5 if t < 5.0 else 16.2, WINDOW_S - 1.0).forecast(WINDOW_S - 1.0, 13.0)
    assert f.seconds == math.inf
    assert fed(lambda t: 16.0 - t / 60.0, WINDOW_S + 1.0).forecast(WINDOW_S + 1.0, 13.0).seconds < math.inf


def test_a_step_of_the_load_fades_from_the_trend():
    # 0.3 V down when the wheels start, then steady for a few windows: no longer a fall
    f = fed(lambda t: 16.5 if t < 5.0 else 16.2, 5.0 + 4 * WINDOW_S).forecast(5.0 + 4 * WINDOW_S, 13.0)
    assert f.seconds > 3600.0
    assert f.volts == pytest.approx(16.2, abs=0.05)


def test_below_the_limit_there_is_no_time_left():
    assert fed(lambda t: 13.5 - t / 600.0, 60.0).forecast(60.0, 13.6).seconds == 0.0


def test_readings_that_are_no_voltage_are_ignored():
    trend = fed(lambda t: 16.0 - t / 60.0, 60.0)
    for bad in (math.nan, 0.0, -1.0):
        trend.update(60.0, bad)
    assert trend.forecast(60.0, 13.0).seconds == pytest.approx(120.0, rel=0.03)


def test_the_grip_floor_is_where_its_worst_joint_meets_the_overload_threshold():
    """By hand: the regulated grip's worst joint holds a share L of the rated stall, which at a
    supply V is L · 18.5 / V of the stall left; that meets --max-load m at V = 18.5 L / m."""
    robot = default_robot()
    helix = plan(robot, math.radians(15.0), pole_diameter=0.145).helix
    g = plan_grip(robot, helix, Surface())
    held = regulated_grip.regulated(robot, helix.radius, g.analysis)
    share = float(np.max(held.joint_torque)) / robot.joint_stall_torque
    assert supply_floor(robot, helix.radius, g.analysis, 12.0, 0.8) == pytest.approx(18.5 * share / 0.8)
    assert 12.0 < 18.5 * share / 0.8 < thermal.FULL_PACK_V  # above the health check's, on the paper's pole
    # a lenient threshold leaves the health check's own
    assert supply_floor(robot, helix.radius, g.analysis, 12.0, 0.99) == pytest.approx(max(12.0, 18.5 * share / 0.99))
    # where the model would put the floor above a full pack it is not believed
    thick = plan(robot, math.radians(15.0), pole_diameter=0.2).helix
    g2 = plan_grip(robot, thick, Surface())
    assert supply_floor(robot, thick.radius, g2.analysis, 12.0, 0.8) == 12.0
