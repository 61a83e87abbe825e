"""The twin where a slip would show only with a wheel mounted the other way, a sideways contact
force or a coil that never touches (docs/mutation.md: the gate's survivors)."""

import dataclasses
import math

import mujoco
import numpy as np
import pytest

from helisnake.model.helix import link_frames, make_helix
from helisnake.model.kinematics import inverse_kinematics
from helisnake.model.robot import default_robot
from helisnake.model.velocity import climb_velocity
from helisnake.servo.dxl import PRESENT_SPEED
from tests.physics.conftest import PHI, Rig


def flipped_wheel_robot(link=2):
    paper = default_robot()
    w = paper.wheel_servos
    return dataclasses.replace(paper, wheel_servos=w[:link] + (dataclasses.replace(w[link], sign=-w[link].sign),)
                               + w[link + 1:])


def test_a_wheel_mounted_the_other_way_rolls_its_link_forward():
    """The world's robot file says wheel 3 is mounted the other way; the host commands it with
    that sign (wheel_commands). In the plant every wheel rolls its link the same way, at the
    commanded speed, and the coil climbs; the servo reports its speed with its own sign."""
    robot = flipped_wheel_robot()
    rig = Rig(mu=0.9, slope=4, squeeze=0.002, robot=robot)
    rig.grip()
    v = climb_velocity(1 / 60, PHI, rig.helix.pole_radius, robot.wheel_radius)
    rig.wheels(v.wheel_speed)
    h0 = rig.run(0.5).height
    st = rig.run(1.5)
    axle = rig.twin.data.qvel[rig.twin.at.axle_dof]
    assert np.all(axle > 0) and axle == pytest.approx(np.full(7, v.wheel_speed), rel=0.15)
    assert (st.height - h0) / 1.5 * 60 == pytest.approx(1.0, rel=0.15)
    present = [rig.bus.servo(int(sid)).get(PRESENT_SPEED) for sid in robot.wheel_ids]
    assert [bool(p & 0x400) for p in present] == [False, False, True, False, False, False, False]


def test_the_grip_margin_counts_both_tangential_components():
    """Ground truth, by its definition: 1 − Σ|f_t| / (μ Σ f_n) over the wheel–pole contacts,
    |f_t| the length of the contact force's whole tangential part, recomputed here from the
    contacts. Climbing, the wheels' traction and their side grip are both present."""
    rig = Rig(mu=0.9, slope=4, squeeze=0.002)
    rig.grip()
    rig.wheels(climb_velocity(1 / 60, PHI, rig.helix.pole_radius, rig.robot.wheel_radius).wheel_speed)
    st = rig.run(1.0)
    m, d, at = rig.twin.model, rig.twin.data, rig.twin.at
    f6 = np.zeros(6)
    fn = ft = side = 0.0
    for i in range(d.ncon):
        c = d.contact[i]
        if at.pole_geom in (c.geom1, c.geom2) and ({int(c.geom1), int(c.geom2)} & at.wheel_geoms):
            mujoco.mj_contactForce(m, d, i, f6)
            fn += f6[0]
            ft += float(np.linalg.norm(f6[1:3]))
            side += min(abs(f6[1]), abs(f6[2]))
    assert fn == pytest.approx(st.normal_force)
    assert side > 0.05 * ft  # both tangential directions carry load: dropping one would show
    assert st.grip_margin == pytest.approx(1.0 - ft / (0.9 * fn), abs=1e-9)


def test_the_hands_hold_the_weight_until_the_goals_stand_still():
    """A coil that never touches the pole (made for a 0.6 m one): the person lets go of the
    joints 0.5 s after the goals stop changing, and of the weight 1.2 s after that; until then
    the robot does not fall."""
    rig = Rig(mu=0.9, slope=4, squeeze=0.0, pole_diameter=0.145)
    rig.goals(inverse_kinematics(link_frames(make_helix(PHI, 7, 0.19, pole_diameter=0.6))))
    rig.run(0.6)
    released = rig.twin.released_at
    assert released is not None and released == pytest.approx(0.5, abs=0.02)
    held = rig.run(released + 1.1 - rig.t)
    assert held.height > -1e-3  # still in the hands
    fallen = rig.run(1.0)
    assert fallen.height < -0.05 and math.isfinite(fallen.height)
