"""The monitor's boundaries, each from the side a plausible slip in the code would cross
(the mutation gate's survivors, docs/mutation.md). The figures are the module docstring's
rules worked by hand on the paper robot: one wheel's share of W r_w sin φ is
0.43 kg · 9.80665 · 0.05 m · sin 15° = 0.0546 N·m; the wheels must carry a quarter of
7 shares together; a wheel is the wrong way round once its load points down by half a share."""

import math

import numpy as np
import pytest

from helisnake.controller.monitor import Monitor

from .test_monitor import GOAL, GRIP, N_J, OMEGA, PHI, ROBOT, SHARE, SPEED, World, run, stand, state


def test_the_share_is_worked_out_by_hand():
    # the numbers below lean on it: 7 links of 0.43 kg, wheels of 0.05 m, 15°
    assert SHARE == pytest.approx(0.43 * 9.80665 * 0.05 * math.sin(math.radians(15.0)), rel=1e-12)


@pytest.mark.parametrize("sign", [+1.0, -1.0])
def test_a_joint_off_its_goal_either_way_is_deforming(sign):
    # the coil gives way whichever side of its goal the joint is pushed to
    fault, _ = run(World(joint_error=sign * 1.1 * GRIP.deforming_threshold.max()), Monitor(ROBOT, PHI, GRIP), 3.0)
    assert fault is not None and fault.kind == "deforming"
    assert fault.message.startswith(f"joint 1 roll (id 1) is {'+' if sign > 0 else '-'}")


def test_holding_a_deforming_coil_is_a_fault():
    # the hold phase judges the shape too: a coil that gives way while the robot holds
    world, m = World(wheel_speed=0.0, joint_error=-1.1 * GRIP.deforming_threshold.max()), Monitor(ROBOT, PHI, GRIP)
    t = 0.0
    for _ in range(300):
        t += 0.01
        world.read(t)
        fault = m.check(t, "hold", world.servos, 0.0, GOAL)
        if fault is not None:
            break
    assert fault is not None and fault.kind == "deforming"
    assert t < 0.5  # two samples of joint 1, a round of the servos (0.25 s) apart


def test_holding_a_good_coil_is_not_a_fault():
    world, m = World(wheel_speed=0.0, joint_error=0.5 * GRIP.deforming_threshold.min()), Monitor(ROBOT, PHI, GRIP)
    for t in np.arange(0.01, 3.0, 0.01):
        world.read(t)
        assert m.check(t, "hold", world.servos, 0.0, GOAL) is None


def test_odd_samples_that_never_come_two_in_a_row_are_no_fault():
    """Every other reading of wheel 1 points down its link: never two consecutive samples, so
    never a wrong sign (a counter that forgot the good samples between would fire)."""
    world, m = World(wheel_speed=0.0), Monitor(ROBOT, PHI, GRIP)
    odd = False
    for t in np.arange(0.01, 5.0, 0.01):
        world.read(t)
        if world.next == N_J + 1:  # wheel 1 was just read
            odd = not odd
            if odd:
                world.servos[N_J] = state(N_J, t, torque=-SHARE)
        assert m.check(t, "settle", world.servos, 0.0, GOAL) is None


def test_a_joint_off_its_goal_every_other_sample_is_not_deforming():
    world, m = World(), Monitor(ROBOT, PHI, GRIP)
    odd = False
    far = GOAL.flat[0] + 1.1 * GRIP.deforming_threshold.max()
    m.start_drive(0.0, OMEGA, SPEED, 1.0)
    for k in range(1, 500):
        t = 0.01 * k
        world.read(t)
        if world.next == 1:  # joint 1 was just read
            odd = not odd
            if odd:
                world.servos[0] = state(0, t, position=far)
        assert m.check(t, "climb", world.servos, SPEED * t, GOAL) is None


@pytest.mark.parametrize("down, faults", [(0.3, False), (0.45, False), (0.55, True), (0.7, True)])
def test_a_wheel_is_the_wrong_way_round_beyond_half_its_share(down, faults):
    """Standing, one wheel's load pointing down its link by `down` of its share (0.0546 N·m):
    beyond half a share its sign is wrong, within it a wheel that happens to push back.
    The other six carry their shares, so the carry check stays within its band."""
    world = World(wheel_speed=0.0, wheel_torque=lambda w: -down * SHARE if w == 3 else SHARE)
    fault, _ = stand(world, Monitor(ROBOT, PHI, GRIP), 2.0)
    if faults:
        assert fault is not None and fault.kind == "wheel_sign" and fault.servo_id == 24
    else:
        assert fault is None


@pytest.mark.parametrize("carried, faults", [(0.15, True), (0.2, True), (0.3, False), (0.5, False)])
def test_climbing_wheels_carrying_less_than_a_quarter_mean_slipping(carried, faults):
    # each wheel carries `carried` of its share of W r_w sin φ, plus its gearbox's 0.2 N·m of drag
    fault, t = run(World(wheel_torque=carried * SHARE + 0.2), Monitor(ROBOT, PHI, GRIP), 4.0)
    if faults:
        assert fault is not None and fault.kind == "slipping"
        assert f"{carried:.0%} of the" in fault.message
        assert t == pytest.approx(0.25 + 2.0, abs=0.05)  # a whole window once every wheel is read
    else:
        assert fault is None


@pytest.mark.parametrize("carried, kind", [(0.15, "slipping"), (0.2, "slipping"), (0.3, None), (1.0, None),
                                           (1.4, None), (1.8, "overweight")])
def test_standing_wheels_carry_between_a_quarter_and_1_6_of_the_weight(carried, kind):
    fault, _ = stand(World(wheel_speed=0.0, wheel_torque=carried * SHARE), Monitor(ROBOT, PHI, GRIP), 1.5)
    assert (fault.kind if fault is not None else None) == kind


def test_the_overweight_message_names_the_planned_links():
    fault, _ = stand(World(wheel_speed=0.0, wheel_torque=2 * SHARE), Monitor(ROBOT, PHI, GRIP), 1.0)
    assert "the planned 7 links' weight" in fault.message


def test_progress_is_judged_over_this_drive_only():
    """Up for 3 s, then straight into a descent at the commanded speed, odometry carrying on
    from where the climb left it: the descent's first window is its own, not the climb's
    rise (judged over both, odometry would have gone the wrong way)."""
    m, w = Monitor(ROBOT, PHI, GRIP), World()
    m.start_drive(0.0, OMEGA, SPEED, 1.0)
    odo = 0.0
    for k in range(1, 301):
        odo += SPEED * 0.01
        w.read(0.01 * k)
        assert m.check(0.01 * k, "climb", w.servos, odo, GOAL) is None
    w = World(wheel_speed=-OMEGA)
    m.start_drive(3.0, -OMEGA, -SPEED, -1.0)
    for k in range(301, 700):
        odo -= SPEED * 0.01
        w.read(0.01 * k)
        assert m.check(0.01 * k, "descend", w.servos, odo, GOAL) is None


def all_read(t, wheel_torque=SHARE, joint_error=None, wheel_speed=0.0):
    """Every servo fresh at once, as after a READ of the whole table."""
    servos = {}
    for i in range(N_J):
        err = 0.0 if joint_error is None else joint_error.get(i, 0.0)
        servos[i] = state(i, t, position=GOAL.flat[i] + err)
    for w in range(7):
        torque = wheel_torque(w) if callable(wheel_torque) else wheel_torque
        servos[N_J + w] = state(N_J + w, t, speed=wheel_speed, torque=torque)
    return servos


@pytest.mark.parametrize("grip", [GRIP, None])
def test_a_whole_table_read_at_once_checks_every_servo(grip):
    """One READ brings all 25 servos in one cycle: the joints are judged, and the wheels after
    them too (a wrong wheel sign shows whether or not there is a grip to judge the joints by)."""
    m = Monitor(ROBOT, PHI, grip)
    fault = None
    for k in range(1, 100):
        fault = m.check(0.01 * k, "settle", all_read(0.01 * k, lambda w: -SHARE if w == 6 else SHARE), 0.0, GOAL)
        if fault is not None:
            break
    assert fault is not None and fault.kind == "wheel_sign" and fault.servo_id == 27
    assert k == 2  # two consecutive samples


def test_a_wheel_that_goes_wrong_after_good_samples_faults_on_its_second_bad_one():
    world, m = World(wheel_speed=0.0), Monitor(ROBOT, PHI, GRIP)
    bad_from = 1.0
    t = 0.0
    fault = None
    while fault is None and t < 3.0:
        t += 0.01
        world.read(t)
        if t >= bad_from and world.next == N_J + 1:  # wheel 1 just read: from now on it reads down
            world.servos[N_J] = state(N_J, t, torque=-SHARE)
        fault = m.check(t, "settle", world.servos, 0.0, GOAL)
    assert fault is not None and fault.kind == "wheel_sign" and fault.servo_id == 21
    assert t - bad_from < 0.25 + 0.25 + 0.02  # its second bad sample, a round (0.25 s) after the first


@pytest.mark.parametrize("axis", [0, 1, 2])
@pytest.mark.parametrize("joint", [0, 1])
def test_each_axis_is_judged_by_its_own_threshold(axis, joint):
    """Roll, pitch and yaw reach stall at different errors (the grip analysis' thresholds):
    a joint just inside its own axis' threshold holds, just beyond it deforms."""
    i = 3 * joint + axis
    limit = GRIP.deforming_threshold[axis]
    assert len(set(np.round(GRIP.deforming_threshold, 6))) == 3  # the axes differ, or this tests nothing
    for share, faults in ((0.97, False), (1.03, True)):
        m = Monitor(ROBOT, PHI, GRIP)
        fault = None
        for k in range(1, 6):
            fault = m.check(0.01 * k, "hold", all_read(0.01 * k, joint_error={i: share * limit}), 0.0, GOAL)
            if fault is not None:
                break
        if faults:
            assert fault is not None and fault.kind == "deforming" and fault.servo_id == ROBOT.servo_ids[i]
        else:
            assert fault is None


def test_a_drive_phase_not_started_is_not_judged():
    """The climb phase entered, the wheels not yet commanded (start_drive not called), or
    stopped at its end before the hold: no progress, stall or slip judgement, whatever odometry says."""
    m = Monitor(ROBOT, PHI, GRIP)
    for k in range(1, 400):
        assert m.check(0.01 * k, "climb", all_read(0.01 * k), 0.0, GOAL) is None
    m.start_drive(4.0, OMEGA, SPEED, 1.0)
    m.stop_drive()
    for k in range(400, 800):
        assert m.check(0.01 * k, "climb", all_read(0.01 * k), 0.0, GOAL) is None


def test_a_loaded_wheel_at_most_of_a_slow_command_is_not_stalled():
    """Commanded 0.5 rad/s, turning at 0.4 (80 %) under 60 % of stall: slow is judged as a share
    of the command, so this wheel keeps up; at 0.1 rad/s (20 %) it stalls."""
    for speed, stalls in ((0.4, False), (0.1, True)):
        m = Monitor(ROBOT, PHI, GRIP)
        m.start_drive(0.0, 0.5, 0.5 * 0.05 * math.sin(PHI), 1.0)
        fault = None
        for k in range(1, 50):
            fault = m.check(0.01 * k, "climb", all_read(0.01 * k, wheel_torque=0.6 * 3.7, wheel_speed=speed),
                            0.5 * 0.05 * math.sin(PHI) * 0.01 * k, GOAL)
            if fault is not None:
                break
        assert (fault is not None and fault.kind == "stall") == stalls, fault


def test_a_drive_is_due_at_one_and_a_half_times_its_time_plus_3_s():
    """0.02 m at 1 m/min is 1.2 s; the drive is due 1.2 × 1.5 + 3 = 4.8 s after its start
    (the module docstring's rule, worked by hand), odometry never getting there."""
    fault, t = run(World(), Monitor(ROBOT, PHI, GRIP), 10.0, odometry_speed=0.6 * SPEED, distance=0.02)
    assert fault.kind == "no_progress" and "deadline" in fault.message
    assert t == pytest.approx(4.8, abs=0.02)
    fault, t = run(World(), Monitor(ROBOT, PHI, GRIP), 20.0, odometry_speed=0.6 * SPEED, distance=0.1)
    assert t == pytest.approx(6.0 * 1.5 + 3.0, abs=0.02)  # 0.1 m: 6 s


def test_the_limits_are_the_callers_and_stay_as_given():
    """A caller's limits are used (three consecutive samples asked for: two are no fault), and
    cannot be changed under a running monitor."""
    import dataclasses

    from helisnake.controller.monitor import MonitorLimits

    lim = MonitorLimits(samples=3)
    world = World(wheel_speed=0.0, wheel_torque=lambda w: -SHARE if w == 2 else SHARE)
    fault, t = stand(world, Monitor(ROBOT, PHI, GRIP, lim), 5.0)
    assert fault.kind == "wheel_sign" and 0.5 < t < 0.85  # the third sample of wheel 3
    with pytest.raises(dataclasses.FrozenInstanceError):
        lim.samples = 1
