"""`export mjcf` writes the twin's model; MuJoCo's forward kinematics of it and yourdfpy's of the
URDF agree on every link frame, wheel and mass: the two descriptions are one robot."""

import io
import math

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")
yourdfpy = pytest.importorskip("yourdfpy")

from helisnake.cli import main  # noqa: E402
from helisnake.export.bodies import body_tree  # noqa: E402
from helisnake.export.urdf import robot_urdf  # noqa: E402
from helisnake.model.robot import AXES, default_robot  # noqa: E402
from helisnake.planner import plan  # noqa: E402
from helisnake.sim.physics.mjcf import Names, robot_mjcf  # noqa: E402


@pytest.mark.parametrize("links", [7, 12])
def test_mjcf_and_urdf_give_the_same_robot_on_the_coil(links):
    robot = default_robot(links)
    q = plan(robot, math.radians(15), pole_diameter=0.145).joint_angles
    m = mujoco.MjModel.from_xml_string(robot_mjcf(robot))
    d = mujoco.MjData(m)
    d.qpos[3:7] = [1, 0, 0, 0]
    for j in range(links - 1):
        for k, axis in enumerate(AXES):
            d.qpos[m.joint(Names.joint(j, axis)).qposadr[0]] = q[j, k]
    mujoco.mj_kinematics(m, d)
    urdf = yourdfpy.URDF.load(io.StringIO(robot_urdf(robot)), load_meshes=False,
                              build_collision_scene_graph=False, load_collision_meshes=False)
    urdf.update_cfg({f"joint_{j + 1}_{a}": q[j, k] for j in range(links - 1) for k, a in enumerate(AXES)})
    base = m.body(Names.link(0)).id
    r0, p0 = d.xmat[base].reshape(3, 3), d.xpos[base]
    for i in range(links):
        b = m.body(Names.link(i)).id
        rot = r0.T @ d.xmat[b].reshape(3, 3)
        pos = r0.T @ (d.xpos[b] - p0)
        t = urdf.get_transform(f"link_{i + 1}", "link_1")
        assert np.abs(pos - t[:3, 3]).max() < 1e-9
        assert np.abs(rot - t[:3, :3]).max() < 1e-9
        for w in range(robot.wheels_per_link):
            g = m.geom(Names.wheel(i, w)).id
            name = f"wheel_{i + 1}" if w == 0 else f"wheel_{i + 1}_{w + 1}"
            tw = urdf.get_transform(f"{name}_wheel", "link_1")
            assert np.abs(r0.T @ (d.geom_xpos[g] - p0) - tw[:3, 3]).max() < 1e-9
    urdf_mass = sum(lk.inertial.mass for lk in urdf.robot.links if lk.inertial is not None)
    assert m.body_subtreemass[base] == pytest.approx(urdf_mass, rel=1e-12)
    assert urdf_mass == pytest.approx(links * robot.link_mass, rel=1e-12)


def test_cli_export_mjcf_loads_in_mujoco(tmp_path, capsys):
    out = tmp_path / "robot.xml"
    assert main(["export", "mjcf", "-o", str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    m = mujoco.MjModel.from_xml_path(str(out))
    assert m.nbody == 1 + 2 * default_robot().links  # world, a link and an axle each


def test_mujoco_loads_the_urdf_and_its_wheels_sit_where_yourdfpy_puts_them():
    """A third reader: MuJoCo's URDF importer (it refuses massless moving bodies)."""
    robot = default_robot()
    q = plan(robot, math.radians(15), pole_diameter=0.145).joint_angles
    text = robot_urdf(robot)
    m = mujoco.MjModel.from_xml_string(text)
    d = mujoco.MjData(m)
    for j in range(robot.links - 1):
        for k, axis in enumerate(AXES):
            d.qpos[m.joint(f"joint_{j + 1}_{axis}").qposadr[0]] = q[j, k]
    mujoco.mj_kinematics(m, d)
    urdf = yourdfpy.URDF.load(io.StringIO(text), load_meshes=False, build_collision_scene_graph=False,
                              load_collision_meshes=False)
    urdf.update_cfg({f"joint_{j + 1}_{a}": q[j, k] for j in range(robot.links - 1) for k, a in enumerate(AXES)})
    for i in range(1, robot.links):  # link_1 is the root, which MuJoCo fuses into its world
        for name in (f"wheel_{i + 1}_wheel", f"wheel_{i + 1}_2_wheel"):
            t = urdf.get_transform(name, "link_1")
            assert np.abs(d.xpos[m.body(name).id] - t[:3, 3]).max() < 1e-9
            assert np.abs(d.xmat[m.body(name).id].reshape(3, 3) - t[:3, :3]).max() < 1e-9
    # every moving body's mass: all but the root box, which is part of MuJoCo's static world
    root = next(lk for lk in urdf.robot.links if lk.name == "link_1").inertial.mass
    assert m.body_subtreemass[0] == pytest.approx(robot.links * robot.link_mass - root, rel=1e-12)


@pytest.mark.parametrize("wheels", [1, 2, 3])
def test_mujocos_masses_and_inertias_of_the_mjcf_are_the_body_trees(wheels):
    """MuJoCo works each body's inertia out of its shapes and masses; the tree states it. A
    link's body holds its box and the frames of the joint before it (their token mass); an
    axle's, its wheels, each a disc off the axle's middle by its place along the axle."""
    robot = default_robot(wheels_per_link=wheels)
    tree = body_tree(robot)
    bodies = {b.name: b for b in tree.bodies}
    m = mujoco.MjModel.from_xml_string(robot_mjcf(robot, mass_scale=1.3))
    for i in range(robot.links):
        box = bodies[Names.link(i)].inertial
        frames = sum(bodies[f"{Names.joint(i - 1, a)}_frame"].inertial.mass for a in AXES) if i else 0.0
        b = m.body(Names.link(i))
        assert b.mass[0] == pytest.approx(1.3 * (box.mass + frames), rel=1e-12)
        # the box's moments at the mass it carries (the frames' 3 mg spread over it)
        assert b.inertia == pytest.approx(np.array(box.inertia) * b.mass[0] / box.mass, rel=1e-9)
        wheel_joints = [j for j in tree.joints if j.kind == "continuous" and j.parent == Names.link(i)]
        axle = m.body(Names.axle(i) + "_axle")
        middle = np.mean([j.origin for j in wheel_joints], axis=0)
        assert m.body(axle.parentid[0]).name == Names.link(i)
        assert axle.pos == pytest.approx(middle, abs=1e-12)
        ix = iy = iz = mass = 0.0
        for j in wheel_joints:
            w = bodies[j.child].inertial
            z = j.origin[2] - middle[2]
            ix, iy, iz = ix + w.inertia[0] + w.mass * z * z, iy + w.inertia[1] + w.mass * z * z, iz + w.inertia[2]
            mass += w.mass
        assert axle.mass[0] == pytest.approx(1.3 * mass, rel=1e-12)
        assert sorted(axle.inertia) == pytest.approx(sorted(1.3 * np.array([ix, iy, iz])), rel=1e-9)
    # every hinge is a tree joint, every tree joint with an axis a hinge or a mimicking wheel
    hinges = {m.joint(k).name for k in range(m.njnt)} - {Names.BASE}
    assert hinges == {j.name for j in tree.joints if j.kind != "fixed" and j.mimic is None}
    assert [m.actuator(k).name for k in range(m.nu)] == list(tree.servo_joints)
