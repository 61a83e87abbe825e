"""The grip analysis at the edges the mutation gate found unguarded (docs/mutation.md): a
covering's give, a joint's share of the squeeze, the joints' sag under their own weight, the
continuous margin, and records that cannot be edited after their checks. Each figure is worked
by hand from the rule, not read back from the code."""

import dataclasses
import math

import numpy as np
import pytest

from helisnake.model.grip import (CONTINUOUS_FRACTION, GripRefused, Surface, analyse, coil_compliance,
                                  squeeze_profile)
from helisnake.model.robot import default_robot

ROBOT = default_robot()
PHI = math.radians(15.0)
R = 0.1275  # the paper's helix: 0.145 m pole + 0.055 m offset
K = 92.0  # N·m/rad, slope 8


def test_a_covering_that_gives_needs_that_much_more_squeeze():
    # δ_c of the covering is taken up before the coil bends: 3 mm into a 1 mm covering
    # presses as 2 mm into a bare pole, no more and no less
    soft = analyse(ROBOT, PHI, R, Surface(0.9, 1e-3), 3e-3, K)
    bare = analyse(ROBOT, PHI, R, Surface(0.9, 0.0), 2e-3, K)
    assert soft.normal_available == pytest.approx(bare.normal_available)
    np.testing.assert_allclose(soft.joint_torque, bare.joint_torque)
    # and a covering that gives all of the squeeze leaves no press at all
    assert analyse(ROBOT, PHI, R, Surface(0.9, 3e-3), 3e-3, K).normal_available == 0.0


def test_unsqueezed_joints_stand_off_their_goals_by_their_weight_over_the_stiffness():
    # no squeeze: each axis deflects until k · error carries the link's own gravity torque
    a = analyse(ROBOT, PHI, R, Surface(), 0.0, K)
    assert np.all(a.gravity_torque[:2] > 0.05)
    np.testing.assert_allclose(a.expected_error, a.gravity_torque / K)
    # squeezed, the press's error adds to the sag (both load the joint the same way): the
    # error expected is the one at which the servo's k · error holds the joint's torque
    s = analyse(ROBOT, PHI, R, Surface(), 2e-3, K)
    assert np.all(s.expected_error > a.expected_error)
    np.testing.assert_allclose(s.expected_error * K, s.joint_torque)


def test_the_worst_joint_of_a_short_coil_holds_only_its_share_of_the_squeeze():
    # five links, four joints: the ramp 0, ¼, ¼, 0 leaves no joint a whole share, so the
    # worst joint presses a quarter of what a squeeze at every joint would make it press
    five = default_robot(5)
    np.testing.assert_array_equal(squeeze_profile(4), [0.0, 0.25, 0.25, 0.0])
    every = analyse(five, PHI, R, Surface(), 2e-3, K)
    ramped = analyse(five, PHI, R, Surface(), 2e-3, K, profile=squeeze_profile(4))
    np.testing.assert_allclose(ramped.joint_torque - ramped.gravity_torque,
                               0.25 * (every.joint_torque - every.gravity_torque))
    np.testing.assert_allclose(ramped.expected_error - ramped.gravity_torque / K,
                               0.25 * (every.expected_error - every.gravity_torque / K))
    # ΣN by virtual work over the shares: ½ of the four whole ones
    assert ramped.normal_available == pytest.approx(every.normal_available * 0.5 / 4)


def test_no_joint_of_a_long_coil_commands_more_than_the_whole_squeeze():
    # from the ends inward 0, ¼, then the whole squeeze however long the coil: (j/2)² would
    # reach 2.25 at the middle of nine joints
    np.testing.assert_array_equal(squeeze_profile(8), [0.0, 0.25, 1.0, 1.0, 1.0, 1.0, 0.25, 0.0])
    np.testing.assert_array_equal(squeeze_profile(9), [0.0, 0.25, 1.0, 1.0, 1.0, 1.0, 1.0, 0.25, 0.0])


def test_the_continuous_margin_compares_the_worst_joint_with_a_fifth_of_stall():
    # the maker's continuous rating, a fifth of stall, against the most loaded axis
    a = analyse(ROBOT, PHI, R, Surface(), 2e-3, K)
    worst = float(np.max(a.joint_torque))
    assert CONTINUOUS_FRACTION == 0.2
    assert a.joint_continuous_margin == pytest.approx(0.2 * ROBOT.joint_stall_torque / worst)
    assert a.joint_continuous_margin < a.joint_stall_margin


def test_a_surface_taken_cannot_be_changed_to_one_refused():
    s = Surface(0.9, 0.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.mu = 99.0  # type: ignore[misc]
    with pytest.raises(GripRefused):
        Surface(99.0, 0.0)


def test_an_analysis_and_its_coil_cannot_be_edited_after_the_verdict():
    # a refused grip stays refused: its figures are the ones it was judged on
    a = analyse(ROBOT, PHI, R, Surface(0.1), 1e-3, K)
    assert not a.holds
    with pytest.raises(dataclasses.FrozenInstanceError):
        a.normal_available = 1e6  # type: ignore[misc]
    c = coil_compliance(ROBOT, PHI, R)
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.normal_per_stiffness = 0.0  # type: ignore[misc]
    assert not a.holds

