"""MJCF for the twin, laid out as a MuJoCo Menagerie model: the robot apart from its scene.

    robot_xml = robot_mjcf(default_robot())     # what `helisnake export mjcf` writes
    model = scene_model(default_robot(), Pole(0.145, mu=0.9))   # robot + pole + floor, compiled

robot_mjcf is the robot alone (its `<option>`, `<default>` classes, body tree and
actuators); scene_mjcf is the world it stands in (the floor and the pole), which
includes the robot's document as ROBOT_FILE, as a Menagerie scene.xml includes its
robot. scene_model compiles the two together.

Frames follow helisnake's link frame (model/kinematics.py): link x along the
link (the rolling direction), y away from the pole (the wheels touch at
−wheel_offset along y), z along the axle. Each link body has its origin at the
link midpoint; link k+1 is a child of link k, with its three hinges at the
joint, L/2 behind its midpoint, about x, z, y in that order. MuJoCo applies the
hinges of one body in sequence, so they compose to Rx(α)·Rz(β)·Ry(γ): the
paper's x'z'y' order. Link 0 carries a free joint (the base). World z is up;
the pole stands on the floor at the origin.

Names (Names below is their one home): bodies link{i} and axle{i}; hinges
joint{k}_roll / joint{k}_pitch / joint{k}_yaw between link k and k+1, and
axle{i} (positive turns roll the link along +x); actuators named after their
joints; geoms link{i}_box, wheel{i}_{j}_rim (a wheel's mass), wheel{i}_{j} (its
contact); pole and floor.

Contact: COLLISION names who touches whom, once (wheels the pole and the floor,
boxes the floor only). Friction combines by maximum, so the robot's geoms carry
μ 0 and the pole its μ. Choices and their reasons are in README.md next to this
file.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from helisnake.model.robot import AXES, Robot
from helisnake.sim.physics.pole import Pole
from helisnake.sim.physics.tuning import CONTACT_TIME, TIMESTEP
from helisnake.sim.physics.servos import WHEEL_KV

SOLREF = f"{CONTACT_TIME:g} 1"  # critically damped (tuning.py: the step and the contacts' time constant)
CONDIM = 3  # sliding friction only: no torsional or rolling friction at a wheel's contact
IMPRATIO = 100  # elliptic cones: friction as stiff as the normal; at 10 a stopped coil creeps ~10 mm/min
FLOOR_MU = 1.0
FLOOR_HALF_SIZE = 5.0  # m, the floor plane's half extent
TAPER_SEGMENTS = 128  # facets of a tapered pole's mesh (a straight pole is an exact cylinder)
GRAVITY = 9.80665
ROBOT_FILE = "robot.xml"  # the name the scene includes the robot's document by


class Names:
    """The model's element names (module docstring); the twin and the tests look them up here."""

    BASE = "base"
    POLE = "pole"
    FLOOR = "floor"

    @staticmethod
    def link(i: int) -> str:
        return f"link{i}"

    @staticmethod
    def link_box(i: int) -> str:
        return f"link{i}_box"

    @staticmethod
    def joint(k: int, axis: str) -> str:
        """The hinge (and its motor) about `axis` between link k and link k+1."""
        return f"joint{k}_{axis}"

    @staticmethod
    def axle(i: int) -> str:
        """Link i's axle: its body, its hinge and the hinge's velocity actuator."""
        return f"axle{i}"

    @staticmethod
    def wheel(i: int, j: int) -> str:
        """Wheel j of link i: its contact geom."""
        return f"wheel{i}_{j}"

    @staticmethod
    def wheel_rim(i: int, j: int) -> str:
        return f"wheel{i}_{j}_rim"


# Collision bits, named once. A robot part has its own bit as contype; a scene part lists
# the bits of the parts it touches as conaffinity. MuJoCo tests a pair by
# (contype₁ & conaffinity₂) | (contype₂ & conaffinity₁), so robot parts never touch each
# other (a wheel and the next link's box are not parent and child: MuJoCo would not filter them).
WHEEL_BIT = 1
BOX_BIT = 2


@dataclass(frozen=True)
class Collision:
    contype: int
    conaffinity: int

    def attrs(self) -> str:
        return f'contype="{self.contype}" conaffinity="{self.conaffinity}"'


COLLISION = {
    "wheel": Collision(WHEEL_BIT, 0),
    # boxes meet the floor only: to touch the pole a box must first push its wheels
    # 17.5 mm into it, and box–cylinder pairs would cost a convex test every step
    "box": Collision(BOX_BIT, 0),
    "rim": Collision(0, 0),  # the wheel's mass only; its contact is the sphere
    "pole": Collision(0, WHEEL_BIT),
    "floor": Collision(0, WHEEL_BIT | BOX_BIT),
}


def _f(*v: float) -> str:
    return " ".join(f"{x:.12g}" for x in v)


def _masses(robot: Robot, mass_scale: float) -> tuple[float, float]:
    """kg of a link's box (the module less its wheels) and of one wheel."""
    wheel = robot.wheel_mass * mass_scale
    return robot.link_mass * mass_scale - robot.wheels_per_link * wheel, wheel


def wheel_positions(robot: Robot) -> np.ndarray:
    """Each wheel's mid-plane along the axle (link z), m: spread evenly over the track."""
    n = robot.wheels_per_link
    return np.zeros(1) if n == 1 else np.linspace(-0.5 * robot.wheel_track, 0.5 * robot.wheel_track, n)


def axle_height(robot: Robot) -> float:
    """Link y of the axle: the wheels touch the surface wheel_offset below the centre line."""
    return -(robot.wheel_offset - robot.wheel_radius)


def _defaults(robot: Robot) -> list[str]:
    """The robot's `<default>` classes: one per kind of part."""
    d_joint = robot.joint_stall_torque / robot.joint_max_speed
    arm = f'armature="{robot.servo_armature:.12g}"'
    return [
        '  <default>',
        f'    <geom solref="{SOLREF}" condim="{CONDIM}"/>',
        f'    <default class="link"><geom type="box" {COLLISION["box"].attrs()} friction="0 0 0"/></default>',
        # back-EMF: the DC motor's torque-speed line τ = stall·(u − ω/ω0) has slope stall/ω0;
        # as joint damping it is integrated implicitly, the servo law adds stall·u.
        f'    <default class="joint_servo"><joint type="hinge" damping="{d_joint:.12g}" {arm}/></default>',
        # the wheels' speed loop and gearbox friction are the twin's (servos.py)
        '    <default class="wheel">',
        f'      <joint type="hinge" axis="0 0 -1" {arm}/>',
        f'      <velocity kv="{WHEEL_KV:.12g}"/>',
        # the contact is a sphere of the wheel's radius at its centre: on a pole it touches
        # where the rim would (the wheel's plane holds the radial direction), and
        # sphere–cylinder collision is analytic where cylinder–cylinder is not
        f'      <default class="wheel_contact"><geom type="sphere" {COLLISION["wheel"].attrs()} '
        'friction="0 0 0" mass="0"/></default>',
        f'      <default class="wheel_rim"><geom type="cylinder" {COLLISION["rim"].attrs()}/></default>',
        '    </default>',
        '  </default>',
    ]


def _link(robot: Robot, i: int, box_mass: float, wheel_mass: float, indent: str) -> list[str]:
    L = robot.link_length
    out = []
    if i == 0:
        out.append(f'{indent}<body name="{Names.link(0)}">')
        out.append(f'{indent}  <freejoint name="{Names.BASE}"/>')
    else:
        out.append(f'{indent}<body name="{Names.link(i)}" pos="{_f(L, 0, 0)}">')
        for axis, vec in zip(AXES, ((1, 0, 0), (0, 0, 1), (0, 1, 0)), strict=True):
            out.append(f'{indent}  <joint name="{Names.joint(i - 1, axis)}" class="joint_servo" '
                       f'pos="{_f(-L / 2, 0, 0)}" axis="{_f(*vec)}"/>')
    out.append(f'{indent}  <geom name="{Names.link_box(i)}" class="link" '
               f'size="{_f(L / 2, robot.link_height / 2, robot.link_width / 2)}" mass="{box_mass:.12g}"/>')
    # the next link before this link's axle: the joint hinges then take consecutive qpos
    # entries (7..), the axles the last ones, so the twin reads them as slices
    if i + 1 < robot.links:
        out += _link(robot, i + 1, box_mass, wheel_mass, indent + "  ")
    out.append(f'{indent}  <body name="{Names.axle(i)}" childclass="wheel" pos="{_f(0, axle_height(robot), 0)}">')
    out.append(f'{indent}    <joint name="{Names.axle(i)}"/>')
    for j, z in enumerate(wheel_positions(robot)):
        out.append(f'{indent}    <geom name="{Names.wheel_rim(i, j)}" class="wheel_rim" pos="{_f(0, 0, z)}" '
                   f'size="{_f(robot.wheel_radius, robot.wheel_width / 2)}" mass="{wheel_mass:.12g}"/>')
        out.append(f'{indent}    <geom name="{Names.wheel(i, j)}" class="wheel_contact" pos="{_f(0, 0, z)}" '
                   f'size="{robot.wheel_radius:.12g}"/>')
    out.append(f'{indent}  </body>')
    out.append(f'{indent}</body>')
    return out


def robot_mjcf(robot: Robot, *, mass_scale: float = 1.0, timestep: float = TIMESTEP) -> str:
    """The robot's MJCF document, without a scene: see the module docstring.
    mass_scale multiplies every mass (and so every inertia)."""
    box_mass, wheel_mass = _masses(robot, mass_scale)
    lines = [
        f'<mujoco model="{robot.name}">',
        '  <compiler angle="radian" autolimits="true"/>',
        f'  <option timestep="{timestep:.12g}" integrator="implicitfast" cone="elliptic" '
        f'impratio="{IMPRATIO}" gravity="{_f(0, 0, -GRAVITY)}"/>',
        *_defaults(robot),
        '  <worldbody>',
        *_link(robot, 0, box_mass, wheel_mass, "    "),
        '  </worldbody>',
        '  <actuator>',
    ]
    for k in range(robot.links - 1):
        for axis in AXES:
            lines.append(f'    <motor name="{Names.joint(k, axis)}" joint="{Names.joint(k, axis)}"/>')
    for i in range(robot.links):
        lines.append(f'    <velocity name="{Names.axle(i)}" class="wheel" joint="{Names.axle(i)}"/>')
    lines += ['  </actuator>', '</mujoco>']
    return "\n".join(lines) + "\n"


def _pole_geom(pole: Pole) -> str:
    common = (f'name="{Names.POLE}" class="pole" friction="{_f(pole.mu, 0, 0)}"')
    if pole.taper == 0.0:
        return (f'    <geom {common} type="cylinder" pos="{_f(0, 0, pole.height / 2)}" '
                f'size="{_f(pole.radius, pole.height / 2)}"/>')
    return f'    <geom {common} type="mesh" mesh="{Names.POLE}"/>'


def scene_mjcf(pole: Pole, robot_file: str = ROBOT_FILE) -> str:
    """The scene's MJCF document: the floor and `pole`, and the robot included from `robot_file`.
    The scene's geoms come before the robot's, as the robot's bodies come after the world's."""
    contact = f'solref="{SOLREF}" condim="{CONDIM}"'
    lines = [
        '<mujoco model="helisnake scene">',
        '  <default>',
        f'    <default class="floor"><geom type="plane" {contact} {COLLISION["floor"].attrs()}/></default>',
        f'    <default class="pole"><geom {contact} {COLLISION["pole"].attrs()}/></default>',
        '  </default>',
    ]
    if pole.taper != 0.0:
        r0, r1 = pole.radius_at(0.0), pole.radius_at(pole.height)
        ang = np.linspace(0.0, 2 * math.pi, TAPER_SEGMENTS, endpoint=False)
        ring = lambda r, z: [v for a in ang for v in (r * math.cos(a), r * math.sin(a), z)]  # noqa: E731
        lines += ['  <asset>',
                  f'    <mesh name="{Names.POLE}" vertex="{_f(*ring(r0, 0.0), *ring(r1, pole.height))}"/>',
                  '  </asset>']
    lines += [
        '  <worldbody>',
        f'    <geom name="{Names.FLOOR}" class="floor" size="{_f(FLOOR_HALF_SIZE, FLOOR_HALF_SIZE, 0.1)}" '
        f'friction="{_f(FLOOR_MU, 0, 0)}"/>',
        _pole_geom(pole),
        '  </worldbody>',
        f'  <include file="{robot_file}"/>',
        '</mujoco>',
    ]
    return "\n".join(lines) + "\n"


def scene_model(robot: Robot, pole: Pole, *, mass_scale: float = 1.0,
                timestep: float = TIMESTEP) -> mujoco.MjModel:
    """The compiled model of `robot` on `pole`: scene_mjcf with robot_mjcf as its ROBOT_FILE."""
    robot_xml = robot_mjcf(robot, mass_scale=mass_scale, timestep=timestep)
    return mujoco.MjModel.from_xml_string(scene_mjcf(pole), {ROBOT_FILE: robot_xml.encode()})
