"""MJCF for the twin, laid out as a MuJoCo Menagerie model: the robot apart from its scene.

    robot_xml = robot_mjcf(default_robot())     # what `helisnake export mjcf` writes
    model = scene_model(default_robot(), Pole(0.145, mu=0.9))   # robot + pole + floor, compiled

robot_mjcf is the robot alone (its `<option>`, `<default>` classes, body tree and
actuators); scene_mjcf is the world it stands in (the floor and the pole), which
includes the robot's document as ROBOT_FILE, as a Menagerie scene.xml includes its
robot. scene_model compiles the two together.

The robot's bodies are export/bodies.py's tree, the one the URDF is written from: its
frames, sizes, masses, joint axes and names. MuJoCo applies the hinges of one body in
sequence, so each robot joint's three revolute joints and the frames between them fuse
into the body of the link after it (its hinges at the joint, L/2 behind its midpoint,
about x, z, y: Rx(α)·Rz(β)·Ry(γ), the paper's x'z'y' order), the frames' token mass into
its box; a link's driven wheel and the wheels that mimic it fuse into one axle body, at
the middle of its wheels, whose hinge is the driven wheel's joint. Link frames are
model/kinematics.py's (link x along the link, y away from the pole, z along the axle).
The first link carries a free joint (the base). World z is up; the pole stands on the
floor at the origin. The joints carry no range: a DX-117's angle limits clamp its goal
(the twin's servo law reads them from the registers); they are not hard stops.

Names are the tree's (Names below looks them up by index): bodies link_{i}, hinges
joint_{k}_roll / _pitch / _yaw and wheel_{i} (the axle's hinge: positive turns roll the
link along +x), actuators named after their joints; geoms link_{i}_box, wheel_{i}_wheel
and wheel_{i}_2_wheel (a wheel's contact) with `_rim` (its mass); the axle body
wheel_{i}_axle; pole and floor.

Contact: COLLISION names who touches whom, once (wheels the pole and the floor,
boxes the floor only). Friction combines by maximum, so the robot's geoms carry
μ 0 and the pole its μ. Choices and their reasons are in README.md next to this
file.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TypeVar

import mujoco
import numpy as np

from helisnake.export.bodies import Body, BodyTree, Box, Cylinder, Joint, body_tree, joint_name, link_name, \
    wheel_body_name, wheel_joint_name
from helisnake.model.robot import Robot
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
T = TypeVar("T")


class Names:
    """The model's element names (module docstring): the tree's, by index; the twin and the
    tests look them up here."""

    BASE = "base"
    POLE = "pole"
    FLOOR = "floor"

    @staticmethod
    def link(i: int) -> str:
        return link_name(i)

    @staticmethod
    def link_box(i: int) -> str:
        return link_name(i) + BOX_SUFFIX

    @staticmethod
    def joint(k: int, axis: str) -> str:
        """The hinge (and its motor) about `axis` between link k and link k+1."""
        return joint_name(k, axis)

    @staticmethod
    def axle(i: int) -> str:
        """Link i's axle hinge and its velocity actuator: the driven wheel's joint."""
        return wheel_joint_name(i)

    @staticmethod
    def wheel(i: int, j: int) -> str:
        """Wheel j of link i: its contact geom."""
        return wheel_body_name(i, j)

    @staticmethod
    def wheel_rim(i: int, j: int) -> str:
        return wheel_body_name(i, j) + RIM_SUFFIX


BOX_SUFFIX = "_box"  # a link's box geom: its body's name and this
RIM_SUFFIX = "_rim"  # a wheel's mass geom (its contact geom is named as its body)
AXLE_SUFFIX = "_axle"  # a link's axle body: its driven wheel joint's name and this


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


def _one(values: list[T], what: str) -> T:
    """The value a `<default>` class states once for all its elements."""
    if len(set(values)) != 1:
        raise ValueError(f"the body tree's {what} differ from joint to joint: {sorted(set(values))}")
    return values[0]


def _defaults(robot: Robot, tree: BodyTree) -> list[str]:
    """The robot's `<default>` classes: one per kind of part."""
    hinges = [j for j in tree.joints if j.kind == "revolute"]
    d_joint = _one([j.effort / j.velocity for j in hinges], "joint damping (effort / velocity)")
    axle = _one([j.axis for j in tree.joints if j.kind == "continuous"], "wheel axes")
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
        f'      <joint type="hinge" axis="{_f(*axle)}" {arm}/>',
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


def _add(*vs: tuple[float, ...]) -> tuple[float, ...]:
    return tuple(sum(c) for c in zip(*vs, strict=True))


class _Writer:
    """The tree's bodies as MuJoCo bodies (module docstring: what fuses into what)."""

    def __init__(self, tree: BodyTree, mass_scale: float) -> None:
        self.scale = mass_scale
        self.bodies = {b.name: b for b in tree.bodies}
        self.kids: dict[str, list[Joint]] = {}
        for j in tree.joints:
            self.kids.setdefault(j.parent, []).append(j)

    def _mass(self, body: Body) -> float:
        return 0.0 if body.inertial is None else body.inertial.mass * self.scale

    def link(self, name: str, indent: str, joint: Joint | None = None) -> list[str]:
        """The link `name`; `joint` the first of the chain that leads into it (None: the base)."""
        body, mass, hinges = self.bodies[name], 0.0, []
        if joint is None:
            out = [f'{indent}<body name="{name}">', f'{indent}  <freejoint name="{Names.BASE}"/>']
        else:
            # follow the chain: hinges and the frames between them, to the link they lead to
            pos: tuple[float, ...] = (0.0, 0.0, 0.0)
            while True:
                pos = _add(pos, joint.origin)
                if joint.kind != "fixed":
                    hinges.append((joint, pos))
                if joint.child == name:
                    break
                mass += self._mass(self.bodies[joint.child])
                (joint,) = self.kids[joint.child]
            out = [f'{indent}<body name="{name}" pos="{_f(*pos)}">']
            for h, at in hinges:  # each hinge where the chain put it, seen from the link
                out.append(f'{indent}  <joint name="{h.name}" class="joint_servo" '
                           f'pos="{_f(*_add(at, tuple(-x for x in pos)))}" axis="{_f(*h.axis)}"/>')
        assert isinstance(body.geometry, Box)
        out.append(f'{indent}  <geom name="{name}{BOX_SUFFIX}" class="link" '
                   f'size="{_f(*(0.5 * x for x in body.geometry.size))}" mass="{mass + self._mass(body):.12g}"/>')
        kids = self.kids.get(name, [])
        # the next link before this link's axle: the joint hinges then take consecutive qpos
        # entries (7..), the axles the last ones, so the twin reads them as slices
        for j in kids:
            if j.kind == "revolute":
                out += self.link(self._leads_to(j), indent + "  ", j)
        for j in kids:
            if j.kind == "continuous" and j.mimic is None:
                out += self.axle(j, [w for w in kids if w is j or w.mimic == j.name], indent + "  ")
        out.append(f'{indent}</body>')
        return out

    def _leads_to(self, joint: Joint) -> str:
        """The link a joint chain ends in (the first body with a shape)."""
        while self.bodies[joint.child].geometry is None:
            (joint,) = self.kids[joint.child]
        return joint.child

    def axle(self, driven: Joint, wheels: list[Joint], indent: str) -> list[str]:
        """One axle body for a driven wheel and its mimics, at the middle of their centres."""
        mid = tuple(sum(c) / len(wheels) for c in zip(*(w.origin for w in wheels), strict=True))
        out = [f'{indent}<body name="{driven.name}{AXLE_SUFFIX}" childclass="wheel" pos="{_f(*mid)}">',
               f'{indent}  <joint name="{driven.name}"/>']
        for w in wheels:
            body = self.bodies[w.child]
            assert isinstance(body.geometry, Cylinder)
            at = _f(*_add(w.origin, tuple(-x for x in mid)))
            out.append(f'{indent}  <geom name="{body.name}{RIM_SUFFIX}" class="wheel_rim" pos="{at}" '
                       f'size="{_f(body.geometry.radius, 0.5 * body.geometry.length)}" '
                       f'mass="{self._mass(body):.12g}"/>')
            out.append(f'{indent}  <geom name="{body.name}" class="wheel_contact" pos="{at}" '
                       f'size="{body.geometry.radius:.12g}"/>')
        out.append(f'{indent}</body>')
        return out


def robot_mjcf(robot: Robot, *, mass_scale: float = 1.0, timestep: float = TIMESTEP) -> str:
    """The robot's MJCF document, without a scene: see the module docstring.
    mass_scale multiplies every mass (and so every inertia)."""
    tree = body_tree(robot)
    lines = [
        f'<mujoco model="{tree.name}">',
        '  <compiler angle="radian" autolimits="true"/>',
        f'  <option timestep="{timestep:.12g}" integrator="implicitfast" cone="elliptic" '
        f'impratio="{IMPRATIO}" gravity="{_f(0, 0, -GRAVITY)}"/>',
        *_defaults(robot, tree),
        '  <worldbody>',
        *_Writer(tree, mass_scale).link(tree.bodies[0].name, "    "),
        '  </worldbody>',
        '  <actuator>',
    ]
    hinges = {j.name for j in tree.joints if j.kind == "revolute"}
    for name in tree.servo_joints:  # the servo table's order: every joint axis, then every wheel
        lines.append(f'    <motor name="{name}" joint="{name}"/>' if name in hinges else
                     f'    <velocity name="{name}" class="wheel" joint="{name}"/>')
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
