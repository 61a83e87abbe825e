"""The servo laws where a slip would show only with unequal registers or a fast profile
(docs/mutation.md: the gate's survivors), against numbers worked by hand."""

import numpy as np
import pytest

from helisnake.servo.compliance import ComplianceLaw
from helisnake.servo.mapping import UNITS_PER_RAD
from helisnake.sim.physics import servos as law


def test_the_cw_and_ccw_margins_each_judge_their_own_side():
    """CW margin 2, CCW margin 6, both slopes 32, punch 32, full torque limit. An error of +4
    (the output CW of its goal) is 2 units past the CW margin: punch plus 2 of the 30-unit
    ramp; −4 is inside the CCW margin: no torque. −8 is 2 past the CCW margin, on a 26-unit ramp."""
    one = np.ones(1)
    c = ComplianceLaw(2 * one, 6 * one, 32 * one, 32 * one, 32 * one, 1023 * one)
    p = 32 / 1023
    assert c.duty(np.array([4.0]))[0] == pytest.approx(p + (1 - p) * 2 / 30)
    assert c.duty(np.array([-4.0]))[0] == 0.0
    assert c.duty(np.array([-8.0]))[0] == pytest.approx(-(p + (1 - p) * 2 / 26))


def test_the_cw_and_ccw_slopes_each_judge_their_own_side():
    """Margins 1; CW slope 8 (7 units of ramp), CCW slope 64 (63): 4 units out is half way up
    the CW ramp and 3/63 up the CCW one."""
    one = np.ones(1)
    c = ComplianceLaw(one, one, 8 * one, 64 * one, 0 * one, 1023 * one)
    assert c.duty(np.array([4.0]))[0] == pytest.approx(3 / 7)
    assert c.duty(np.array([-4.0]))[0] == pytest.approx(-3 / 63)


def test_the_profile_never_moves_faster_than_the_servo_can():
    """Moving Speed 1023 asks for 1023 · 0.111 rpm = 11.9 rad/s; a servo of 8.9 rad/s no-load
    speed moves its setpoint at 8.9 rad/s: 8.9 · 195.6 units/rad · 0.01 s = 17.4 units a step."""
    asked = 1023 * 0.111 * 2 * np.pi / 60
    assert asked == pytest.approx(11.89, abs=0.01)
    stride = law.profile_stride(np.array([1023.0, 500.0]), 8.9, 0.01)
    assert stride[0] == pytest.approx(8.9 * UNITS_PER_RAD * 0.01)
    assert stride[1] == pytest.approx(500 * 0.111 * 2 * np.pi / 60 * UNITS_PER_RAD * 0.01)
    step = law.profile_step(np.array([0.0]), np.array([1000.0]), stride[:1])
    assert step[0] == pytest.approx(17.4, abs=0.05)


def test_a_profile_step_moves_towards_the_goal_either_way_and_stops_on_it():
    stride = np.array([10.0, 10.0, 10.0])
    step = law.profile_step(np.array([100.0, 100.0, 100.0]), np.array([150.0, 50.0, 104.0]), stride)
    assert step.tolist() == [110.0, 90.0, 104.0]


def test_the_gearbox_sticks_then_slips():
    """A stiff spring (5 N·m/rad) to the anchor until it would pass the holding friction: 0.2 N·m
    is 0.04 rad of stretch; beyond it the anchor is dragged along."""
    torque, anchor = law.gearbox_hold(np.array([0.0, 0.0, 0.0]), np.array([0.01, -0.01, 0.5]), 0.2)
    assert torque.tolist() == pytest.approx([-0.05, 0.05, -0.2])
    assert anchor.tolist() == pytest.approx([0.0, 0.0, 0.46])


def test_the_wheel_envelope_at_a_reduced_torque_limit_either_way():
    lo, hi = law.wheel_envelope(np.array([-8.9, 8.9, 0.0]), 3.7, 8.9, np.array([512.0, 512.0, 512.0]))
    tl = 512 / 1023
    # driven backwards at no-load speed the motor can still push forward to the limit
    assert hi.tolist() == pytest.approx([3.7 * tl, 0.0, 3.7 * tl])
    assert lo.tolist() == pytest.approx([0.0, -3.7 * tl, -3.7 * tl])


def test_the_slowest_moving_speed_is_slow_and_only_0_is_top_speed():
    """Moving Speed 1 is 0.111 rpm, the slowest setting; only 0 means the servo's top speed."""
    stride = law.profile_stride(np.array([1.0, 0.0]), 8.9, 0.01)
    assert stride[0] == pytest.approx(0.111 * 2 * np.pi / 60 * UNITS_PER_RAD * 0.01)
    assert stride[1] == pytest.approx(8.9 * UNITS_PER_RAD * 0.01)
