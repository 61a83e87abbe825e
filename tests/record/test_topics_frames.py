"""The recording's frames and joint values where a slip would show only after a climb or on
the plant's torques (docs/mutation.md: the gate's survivors): /tf's base link against the
helix model screwed up the pole by hand, the wheel goals against the commanded speed integrated
by hand, the plant's torques against the joint they belong to."""

import math
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from helisnake.controller.climber import ClimbPlan, Cycle
from helisnake.controller.phases import PhaseName
from helisnake.model.helix import link_frames, make_helix
from helisnake.model.robot import default_robot
from helisnake.record.topics import MODEL_TO_WORLD, PLANT_TORQUES, TF, JOINT_GOALS, ClimbTopics, Snapshot

ROBOT = default_robot()
PHI = math.radians(15.0)
PLAN = ClimbPlan(pole_diameter=0.145, pitch=PHI, speed=1 / 60, height=0.3)


def cycle(t, odometry=0.0, wheel_cmd=0.0):
    nan = np.full((6, 3), np.nan)
    return Cycle(t=t, phase=PhaseName.CLIMB, wheel_cmd=wheel_cmd, wheel_meas=wheel_cmd, odometry=odometry,
                 odometry_speed=0.0, joint_goal=np.full((6, 3), 0.1), joint_present=nan, joint_error=nan,
                 load_max=0.0, voltage_min=16.0, temp_max=30.0, fault=None)


def messages(topics, snap, topic):
    return [m for m in topics.cycle(snap) if m.topic == topic]


@pytest.mark.parametrize("height", [0.0, 0.05, 0.3])
def test_the_base_link_screws_up_the_pole_along_its_own_helix(height):
    """Climbing h, the coil screws along itself: link 0 goes where the planned helix puts a
    link at height h, at the angle h / (r_pole tan φ) further round (link_frames(θ0, height0))."""
    topics = ClimbTopics(ROBOT, PLAN, t0=0.0, simulated_time=False)
    c = cycle(1.0, odometry=height)
    (tf,) = messages(topics, Snapshot(c, ()), TF)
    base = next(x for x in tf.data["transforms"] if x["child_frame_id"] == "base_link")
    helix = make_helix(PHI, 7, 0.19, pole_diameter=0.145, wheel_offset=ROBOT.wheel_offset)
    theta = height / (0.0725 * math.tan(PHI))
    want = link_frames(helix, theta0=theta, height0=height)
    p = base["transform"]["translation"]
    assert [p["x"], p["y"], p["z"]] == pytest.approx(MODEL_TO_WORLD @ want.midpoints[0], abs=1e-9)
    q = base["transform"]["rotation"]
    got = Rotation.from_quat([q["x"], q["y"], q["z"], q["w"]]).as_matrix()
    assert got == pytest.approx(MODEL_TO_WORLD @ want.rotations[0], abs=1e-9)
    # the link's midpoint climbs by h in `world` (z up the pole)
    assert p["z"] - (MODEL_TO_WORLD @ link_frames(helix).midpoints[0])[2] == pytest.approx(height)


def test_the_wheel_goals_integrate_the_commanded_speed():
    """Commanded 2 rad/s for 0.5 s, then −1 rad/s for 0.25 s: each wheel's goal position is
    1 − 0.25 = 0.75 rad, its goal velocity the command."""
    topics = ClimbTopics(ROBOT, PLAN, t0=0.0, simulated_time=False)
    t = 0.0
    for k in range(51):
        t = 0.01 * k
        (goals,) = messages(topics, Snapshot(cycle(t, wheel_cmd=2.0), ()), JOINT_GOALS)
    for k in range(1, 26):
        (goals,) = messages(topics, Snapshot(cycle(t + 0.01 * k, wheel_cmd=-1.0), ()), JOINT_GOALS)
    wheels = goals.data["position"][18:]
    assert wheels == pytest.approx([0.75] * 7)
    assert goals.data["velocity"][18:] == pytest.approx([-1.0] * 7)
    assert goals.data["position"][:18] == pytest.approx([0.1] * 18)
    assert goals.data["name"][18:] == topics.names[18:]


def test_the_plant_torques_name_the_joint_they_were_measured_at():
    """The twin's (links − 1, 3) torques, roll/pitch/yaw per joint, each under its joint's name."""
    topics = ClimbTopics(ROBOT, PLAN, t0=0.0, simulated_time=False)
    torque = np.arange(18, dtype=float).reshape(6, 3) / 10  # joint k axis a: k·0.3 + a·0.1
    truth = SimpleNamespace(t=1.0, height=0.0, v_z=0.0, slip=0.0, slip_ratio=0.0, coil_angle=0.0,
                            joint_torque=torque, grip_margin=0.5)
    (m,) = messages(topics, Snapshot(cycle(1.0), (), truth), PLANT_TORQUES)
    by_name = dict(zip(m.data["name"], m.data["effort"]))
    assert len(by_name) == 18
    for k in range(6):
        for a, axis in enumerate(("roll", "pitch", "yaw")):
            name = topics.names[3 * k + a]
            assert axis in name and str(k + 1) in name, name
            assert by_name[name] == pytest.approx(torque[k, a])
    # a torque is at a joint, not in a frame of the world
    assert m.data["header"]["frame_id"] == ""
