"""URDF export checked by an independent reader (yourdfpy): its forward kinematics of the
planned coil must give helisnake's link frames, and its masses, limits and wheels the robot's."""

import io
import math
from pathlib import Path

import numpy as np
import pytest

yourdfpy = pytest.importorskip("yourdfpy")

from helisnake.cli import main  # noqa: E402
from helisnake.export.bodies import FRAME_MASS  # noqa: E402
from helisnake.export.urdf import robot_urdf  # noqa: E402
from helisnake.model.kinematics import forward_kinematics  # noqa: E402
from helisnake.model.robot import AXES, default_robot, load_robot  # noqa: E402
from helisnake.planner import plan  # noqa: E402

PHI = math.radians(15.0)
PAPER_TOML = Path(__file__).parents[2] / "host/helisnake/data/paper_robot.toml"

TWELVE_TOML = """
name = "twelve"
links = 12
[link]
length_m = 0.15
mass_kg = 0.5
[wheel]
radius_m = 0.04
[joint]
limit_deg = 110.0
"""


def read(robot):
    return yourdfpy.URDF.load(io.StringIO(robot_urdf(robot)), load_meshes=False,
                              build_collision_scene_graph=False, load_collision_meshes=False)


@pytest.fixture(params=["paper", "twelve"])
def robot(request, tmp_path):
    if request.param == "paper":
        return load_robot(PAPER_TOML)
    path = tmp_path / "twelve.toml"
    path.write_text(TWELVE_TOML)
    return load_robot(path)


def coil_cfg(robot, angles):
    return {f"joint_{j + 1}_{axis}": float(angles[j, k])
            for j in range(robot.links - 1) for k, axis in enumerate(AXES)}


def rotation_error(a, b):
    """Angle of a^T b, rad; atan2 keeps it exact near 0, where acos of the trace loses half the digits."""
    r = a.T @ b
    w = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    return math.atan2(0.5 * float(np.linalg.norm(w)), 0.5 * (float(np.trace(r)) - 1.0))


def test_reader_fk_of_the_coil_matches_helisnake_link_frames(robot):
    p = plan(robot, PHI, pole_diameter=0.145)
    assert robot.links in (7, 12)
    urdf = read(robot)
    assert urdf.validate()
    urdf.update_cfg(coil_cfg(robot, p.joint_angles))
    fk = forward_kinematics(p.frames.rotations[0], p.frames.midpoints[0], p.joint_angles, robot.link_length)
    base = np.eye(4)
    base[:3, :3], base[:3, 3] = p.frames.rotations[0], p.frames.midpoints[0]
    for i in range(robot.links):
        world = base @ urdf.get_transform(f"link_{i + 1}", "link_1")
        for frames in (p.frames, fk):
            assert np.abs(world[:3, 3] - frames.midpoints[i]).max() < 1e-9
            assert rotation_error(world[:3, :3], frames.rotations[i]) < 1e-9


def test_random_joint_angles_match_forward_kinematics():
    robot = default_robot(12)
    rng = np.random.default_rng(3)
    angles = rng.uniform(robot.joint_min, robot.joint_max)
    urdf = read(robot)
    urdf.update_cfg(coil_cfg(robot, angles))
    fk = forward_kinematics(np.eye(3), np.zeros(3), angles, robot.link_length)
    for i in range(robot.links):
        t = urdf.get_transform(f"link_{i + 1}", "link_1")
        assert np.abs(t[:3, 3] - fk.midpoints[i]).max() < 1e-9
        assert rotation_error(t[:3, :3], fk.rotations[i]) < 1e-9


def test_joints_limits_and_order_come_from_the_robot_file(tmp_path):
    path = tmp_path / "limits.toml"
    path.write_text('links = 3\n[[joints]]\nroll = { id = 1, min_deg = -30.0, max_deg = 45.0, sign = -1, '
                    'offset_deg = 20.0 }\npitch = { id = 2 }\nyaw = { id = 3 }\n'
                    '[[joints]]\nroll = { id = 4 }\npitch = { id = 5, max_deg = 12.5 }\nyaw = { id = 6 }\n')
    robot = load_robot(path)
    urdf = read(robot)
    revolute = [j for j in urdf.robot.joints if j.type == "revolute"]
    assert [j.name for j in revolute] == [f"joint_{j}_{a}" for j in (1, 2) for a in AXES]
    assert [tuple(j.axis) for j in revolute[:3]] == [(1, 0, 0), (0, 0, 1), (0, 1, 0)]
    lim = {j.name: (j.limit.lower, j.limit.upper) for j in revolute}
    assert lim["joint_1_roll"] == pytest.approx((math.radians(-30), math.radians(45)), abs=1e-15)
    assert lim["joint_2_pitch"] == pytest.approx((math.radians(-100), math.radians(12.5)), abs=1e-15)
    # sign and offset are servo calibration: the URDF's zero is the model's zero
    assert all(j.origin[:3, :3].tolist() == np.eye(3).tolist() for j in urdf.robot.joints)
    wheels = [j for j in urdf.robot.joints if j.type == "continuous"]
    assert len(wheels) == robot.links * robot.wheels_per_link
    driven = [j.name for j in wheels if j.mimic is None]
    assert driven == [f"wheel_{i + 1}" for i in range(robot.links)]
    assert urdf.actuated_joint_names == [j.name for j in revolute] + driven


def test_masses_and_inertias(robot):
    urdf = read(robot)
    links = {lk.name: lk for lk in urdf.robot.links}
    total = sum(lk.inertial.mass for lk in links.values() if lk.inertial is not None)
    assert total == pytest.approx(robot.links * robot.link_mass, rel=1e-12)
    box = links["link_2"]
    # the module less its wheels and the token masses of the three frames of the joint before it
    m = robot.link_mass - robot.wheels_per_link * robot.wheel_mass - 3 * FRAME_MASS
    assert links["link_1"].inertial.mass == pytest.approx(m + 3 * FRAME_MASS)  # no joint before it
    a, b, c = robot.link_length, robot.link_height, robot.link_width
    assert box.inertial.mass == pytest.approx(m)
    assert np.diag(box.inertial.inertia) == pytest.approx([m * (b * b + c * c) / 12, m * (a * a + c * c) / 12,
                                                           m * (a * a + b * b) / 12])
    assert box.visuals[0].geometry.box.size == pytest.approx([a, b, c])
    wheel = links["wheel_1_wheel"]
    assert wheel.visuals[0].geometry.cylinder.radius == robot.wheel_radius
    assert wheel.inertial.inertia[2, 2] == pytest.approx(0.5 * robot.wheel_mass * robot.wheel_radius**2)


def test_wheels_touch_the_pole_where_the_plan_puts_the_contacts(robot):
    p = plan(robot, PHI, pole_diameter=0.145)
    urdf = read(robot)
    urdf.update_cfg(coil_cfg(robot, p.joint_angles))
    contacts = p.frames.contacts(robot.wheel_offset)
    for i in range(robot.links):
        t_link = urdf.get_transform(f"link_{i + 1}", "link_1")
        t_wheel = urdf.get_transform(f"wheel_{i + 1}_wheel", "link_1")
        bottom = t_wheel[:3, 3] - robot.wheel_radius * t_link[:3, 1]  # rim, down the link's y
        world = p.frames.rotations[0] @ bottom + p.frames.midpoints[0]
        across = world - contacts[i]
        # the contact lies on the link's centre plane; the wheel is off it along the axle only
        z = p.frames.rotations[i][:, 2]
        assert np.abs(across - (across @ z) * z).max() < 1e-9
        assert abs(across @ z) == pytest.approx(0.5 * robot.wheel_track)


def test_positive_wheel_angle_rolls_the_link_forward():
    robot = default_robot()
    urdf = read(robot)
    delta = 1e-3
    urdf.update_cfg({"wheel_1": delta})
    # the rim point that was at the bottom: rolling forward carries it backwards (−x)
    t = urdf.get_transform("wheel_1_wheel", "link_1")
    point = t[:3, :3] @ np.array([0.0, -robot.wheel_radius, 0.0])
    assert point[0] == pytest.approx(-robot.wheel_radius * math.sin(delta), rel=1e-9)
    # the sibling wheel mimics the driven one (one RX-28 per link)
    assert urdf.get_transform("wheel_1_2_wheel", "link_1")[:3, :3] == pytest.approx(t[:3, :3])


def test_cli_export_urdf(tmp_path, capsys):
    out = tmp_path / "robot.urdf"
    assert main(["export", "urdf", "--robot", str(PAPER_TOML), "-o", str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    assert yourdfpy.URDF.load(str(out), load_meshes=False).validate()


@pytest.mark.parametrize("argv, msg", [
    # a missing directory is made (cli/outputs.py make_parent); one that cannot be is refused
    (["export", "urdf", "-o", "/proc/nonexistent/robot.urdf"],
     "cannot write -o /proc/nonexistent/robot.urdf: cannot make its directory /proc/nonexistent"),
    (["export", "urdf", "--robot", "/nonexistent.toml", "-o", "x.urdf"], "cannot read robot file"),
    (["export", "step", "-o", "x"], "invalid choice"),
])
def test_cli_export_bad_input_is_one_line(capsys, argv, msg):
    assert main(argv) != 0
    out, err = capsys.readouterr()
    assert msg in err and err.count("\n") == 1 and "Traceback" not in err
