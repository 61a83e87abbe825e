"""The recording's static part and its per-cycle verdicts where the mutation gate found no test
looking (docs/mutation.md): the frame tree a viewer starts from, the pole it draws, the
diagnostics level of a fault, the height's source, the stamps. Figures worked by hand from
the robot's dimensions and ROS's message definitions."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from helisnake.controller.climber import ClimbPlan, Cycle
from helisnake.controller.health import Fault, FaultKind
from helisnake.controller.height import HeightSource
from helisnake.controller.phases import PhaseName
from helisnake.link.telemetry import ServoState
from helisnake.model.robot import default_robot
from helisnake.record.topics import (DIAGNOSTICS, HEIGHT, HEIGHT_FIELDS, JOINT_STATES, POLE, TF, TF_STATIC,
                                     ClimbTopics, Snapshot)

ROBOT = default_robot()
PLAN = ClimbPlan(pole_diameter=0.145, pitch=math.radians(15.0), speed=1 / 60, height=0.3)


def topics(t0=0.0):
    return ClimbTopics(ROBOT, PLAN, t0=t0, simulated_time=False)


def cycle(t=1.0, fault=None, **kw):
    nan = np.full((6, 3), np.nan)
    return Cycle(t=t, phase=PhaseName.CLIMB, wheel_cmd=0.0, wheel_meas=0.0, odometry=0.0, odometry_speed=0.0,
                 joint_goal=np.full((6, 3), 0.1), joint_present=nan, joint_error=nan, load_max=0.0,
                 voltage_min=16.0, temp_max=30.0, fault=fault, **kw)


def one(messages, topic):
    (m,) = [m for m in messages if m.topic == topic]
    return m


def static_frames():
    return {t["child_frame_id"]: t for t in one(topics().start(), TF_STATIC).data["transforms"]}


def test_the_static_frames_put_the_pole_odom_and_the_first_link_where_the_model_has_them():
    frames = static_frames()
    at = lambda f: [frames[f]["transform"]["translation"][k] for k in "xyz"]  # noqa: E731
    rot = lambda f: [frames[f]["transform"]["rotation"][k] for k in "xyzw"]  # noqa: E731
    # the model's frame shares the world's origin, turned +90° about x (its y up the pole is z)
    assert frames["pole"]["header"]["frame_id"] == "world" and at("pole") == [0.0, 0.0, 0.0]
    s = math.sqrt(0.5)
    assert rot("pole") == pytest.approx([s, 0.0, 0.0, s])
    # odometry starts at the world's origin, unturned; base_link is link 0 itself
    assert frames["odom"]["header"]["frame_id"] == "world"
    assert at("odom") == [0.0, 0.0, 0.0] and rot("odom") == [0.0, 0.0, 0.0, 1.0]
    assert frames["link_1"]["header"]["frame_id"] == "base_link"
    assert at("link_1") == [0.0, 0.0, 0.0] and rot("link_1") == [0.0, 0.0, 0.0, 1.0]


def test_the_static_frames_carry_each_link_half_a_link_past_its_yaw_and_nothing_that_moves():
    """After joint j's yaw frame, link j+1's midpoint is L/2 = 0.095 m along x (fixed); the
    revolute joints and the wheels move, so /tf carries them, not /tf_static."""
    frames = static_frames()
    links = [f"link_{i}" for i in range(2, 8)]  # link_1 is base_link's
    assert set(frames) == {"pole", "odom", "link_1", *links}
    for name in links:
        assert frames[name]["header"]["frame_id"].endswith("_yaw_frame")
        assert [frames[name]["transform"]["translation"][k] for k in "xyz"] == pytest.approx([0.095, 0.0, 0.0])
        assert [frames[name]["transform"]["rotation"][k] for k in "xyzw"] == [0.0, 0.0, 0.0, 1.0]


def test_the_pole_drawn_reaches_a_robot_length_past_both_ends_of_the_climb():
    """A cylinder standing on world z, 0.145 m across, from a robot length (7 · 0.19 = 1.33 m)
    below the start to a robot length above the 0.3 m climb's top: −1.33 to 1.63 m."""
    (marker,) = one(topics().start(), POLE).data["markers"]
    assert marker["type"] == 3 and marker["action"] == 0  # CYLINDER, ADD
    z, length = marker["pose"]["position"]["z"], marker["scale"]["z"]
    assert (marker["pose"]["position"]["x"], marker["pose"]["position"]["y"]) == (0.0, 0.0)  # on world z
    assert (z - length / 2, z + length / 2) == (pytest.approx(-1.33), pytest.approx(1.63))
    assert marker["scale"]["x"] == marker["scale"]["y"] == 0.145
    assert all(0.0 <= v <= 1.0 for v in marker["color"].values())


def test_a_fault_is_an_error_in_the_diagnostics_and_a_clean_cycle_is_ok():
    """diagnostic_msgs/DiagnosticStatus: OK = 0, WARN = 1, ERROR = 2, STALE = 3."""
    t = topics()
    fault = Fault(FaultKind.SLIPPING, "slipping: the wheels carry 10 % of the weight")
    bad = one(t.cycle(Snapshot(cycle(fault=fault), ())), DIAGNOSTICS).data["status"][0]
    assert bad["level"] == 2 and bad["message"] == fault.message
    good = one(t.cycle(Snapshot(cycle(t=1.1), ())), DIAGNOSTICS).data["status"][0]
    assert good["level"] == 0 and good["message"] == str(PhaseName.CLIMB)


@pytest.mark.parametrize("source, flag", [(HeightSource.MEASURED, 1.0), (HeightSource.ODOMETRY, 0.0)])
def test_the_height_says_whether_it_was_measured(source, flag):
    c = cycle(height=0.12, height_sigma=0.002, height_source=source, range_height=0.121)
    msg = one(topics().cycle(Snapshot(c, ())), HEIGHT).data
    assert msg["layout"]["data_offset"] == 0 and msg["layout"]["dim"][0]["size"] == len(HEIGHT_FIELDS)
    assert dict(zip(HEIGHT_FIELDS, msg["data"])) == {"height_m": 0.12, "height_sigma_m": 0.002,
                                                     "range_height_m": 0.121, "odometry_m": 0.0,
                                                     "measured": flag}


def test_a_stamp_is_the_runs_origin_plus_the_cycles_time_in_whole_nanoseconds():
    t = topics(t0=100.5)
    m = one(t.cycle(Snapshot(cycle(t=2.25), ())), JOINT_STATES)
    assert m.t_ns == 102_750_000_000
    assert m.data["header"]["stamp"] == {"sec": 102, "nanosec": 750_000_000}
    # what start() records is stamped at the run's origin
    assert {s.t_ns for s in t.start()} == {100_500_000_000}
    assert t.t_ns(0.0) == 100_500_000_000


def test_every_servo_read_lands_at_its_own_joint_the_first_included():
    """Servo table index i is /joint_states' i-th joint: the first joint servo (index 0) and
    the last wheel (24) with their readings, the ones not read NaN."""
    def state(i, kind, pos):
        return ServoState(index=i, id=i + 1, kind=kind, answered=True, bad_checksum=False, error=0,
                          position=pos, speed=0.5 * pos, torque=0.1 * pos, voltage=16.0, temperature=30.0, time=1.0)
    msg = one(topics().cycle(Snapshot(cycle(), (state(0, "joint", 0.25), state(24, "wheel", 1.0)))), JOINT_STATES)
    pos, vel, eff = (np.array(msg.data[k]) for k in ("position", "velocity", "effort"))
    assert (pos[0], vel[0], eff[0]) == (0.25, 0.125, 0.025)
    assert (vel[24], eff[24]) == (0.5, 0.1)
    assert np.isnan(pos[1:18]).all() and np.isnan(vel[1:24]).all()


def test_each_joint_frame_turns_by_its_angle_about_its_own_axis():
    """Joint j's roll turns about x, its pitch about z, its yaw about y (the body tree's
    axes): each /tf rotation is the goal angle about that axis (scipy's rotation vector)."""
    goals = np.arange(18).reshape(6, 3) * 0.05 - 0.4
    c = cycle()
    c = Cycle(**{**c.__dict__, "joint_goal": goals})
    tf = {t["child_frame_id"]: t for t in one(topics().cycle(Snapshot(c, ())), TF).data["transforms"]}
    axes = {"roll": (1.0, 0.0, 0.0), "pitch": (0.0, 0.0, 1.0), "yaw": (0.0, 1.0, 0.0)}
    for j in range(6):
        for k, (axis, vector) in enumerate(axes.items()):
            q = tf[f"joint_{j + 1}_{axis}_frame"]["transform"]["rotation"]
            want = Rotation.from_rotvec(np.array(vector) * goals[j, k]).as_quat()  # x, y, z, w
            assert [q["x"], q["y"], q["z"], q["w"]] == pytest.approx(want, abs=1e-12), (j, axis)


def test_the_grip_and_the_plants_slip_arrays_start_at_their_first_field():
    """Float64MultiArray's data_offset is where a reader starts: 0, the first named field."""
    from types import SimpleNamespace

    from helisnake.controller.grip_sense import GripFeel
    from helisnake.record.topics import GRIP, GRIP_FIELDS, PLANT_SLIP, PLANT_SLIP_FIELDS
    feel = GripFeel(np.zeros((6, 3)), 52.5, 0.145, 3.0, 0.4)
    truth = SimpleNamespace(t=1.0, height=0.1, v_z=0.01, slip=0.001, slip_ratio=0.02, coil_angle=0.3,
                            joint_torque=None, grip_margin=0.6)
    out = topics().cycle(Snapshot(cycle(grip=feel, squeeze=2e-3), (), truth))
    grip, slip = one(out, GRIP).data, one(out, PLANT_SLIP).data
    assert grip["layout"]["data_offset"] == 0 and slip["layout"]["data_offset"] == 0
    assert dict(zip(GRIP_FIELDS, grip["data"])) == {"normal_force_n": 52.5, "pole_diameter_m": 0.145,
                                                    "carried_mass_kg": 3.0, "torque_share": 0.4, "squeeze_m": 2e-3}
    assert dict(zip(PLANT_SLIP_FIELDS, slip["data"])) == {"slip_m_s": 0.001, "slip_ratio": 0.02, "grip_margin": 0.6}
