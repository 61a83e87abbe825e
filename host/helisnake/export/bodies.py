"""The robot as a tree of rigid bodies and joints: the one source of its URDF and of the twin's MJCF.

Frames follow model/kinematics.py exactly, so a reader's forward kinematics of
this tree reproduces `forward_kinematics` link for link:
- `link_i` (1-based) has its origin at the link's midpoint and its axes along
  the link frame (x along the link, y the outward normal, z the wheel axle).
- Robot joint j, between link j and link j+1, is three revolute joints in the
  paper's x'z'y' order, R = Rx(α)·Rz(β)·Ry(γ): `joint_j_roll` (about x) sits
  L/2 along +x from link j's midpoint, then `joint_j_pitch` (about z) and
  `joint_j_yaw` (about y) at the same point, through two intermediate frames; link
  j+1's midpoint is a further L/2 along its own x (a fixed joint after the
  third frame, since a joint's origin precedes its rotation). The frames
  between the axes carry a token mass (FRAME_MASS) for simulators that
  refuse massless moving bodies. The angles are the model's
  joint angles: servo sign and offset are calibration, not geometry.
- The wheels hang below each link: the axle (wheel_offset − wheel_radius)
  below the midpoint along −y, so the rim touches the surface wheel_offset
  below the centre-line, the wheels spread over the track along z. One RX-28
  drives all of a link's wheels, so `wheel_i` is a continuous joint and its
  sibling wheels mimic it. Its axis is −z: a positive angle rolls the link along
  +x, the sign of ServoState.speed for wheels.

Mass: `link_mass` is the whole module, so the box carries it less its wheels
and the token FRAME_MASS of the three frames of the joint leading into it (link 1
has none): a module is its box and the frames before it. Each wheel is a uniform
disc, the box uniform (as in model/dynamics.py).

Writers: export/urdf.py writes the tree as it stands; sim/physics/mjcf.py (the twin's
model) fuses each joint's frames into the link after it (MuJoCo applies one body's hinges
in sequence) and a link's mimicking wheels into one axle body. Names are the tree's in both.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from helisnake.errors import ConfigError
from helisnake.model.robot import AXES, Robot

Vec3 = tuple[float, float, float]
AXIS_VECTORS: dict[str, Vec3] = {"roll": (1.0, 0.0, 0.0), "pitch": (0.0, 0.0, 1.0), "yaw": (0.0, 1.0, 0.0)}
WHEEL_AXIS: Vec3 = (0.0, 0.0, -1.0)
# The frames between a joint's three axes carry a token mass: MuJoCo refuses a moving body
# without one and Gazebo drops it with its joints. It comes out of the box before them, so a
# module still weighs link_mass; 3 mg at the joint moves the box's centre by ~1 µm.
FRAME_MASS = 1e-6  # kg
FRAME_INERTIA = 1e-12  # kg·m² about each axis


@dataclass(frozen=True)
class Box:
    size: Vec3  # m, along the body's x, y, z


@dataclass(frozen=True)
class Cylinder:
    radius: float  # m
    length: float  # m, along the body's z


@dataclass(frozen=True)
class Inertial:
    mass: float  # kg
    inertia: Vec3  # kg·m², principal moments about the body's x, y, z at its origin (the centre of mass)


@dataclass(frozen=True)
class Body:
    name: str
    inertial: Inertial | None
    geometry: Box | Cylinder | None


@dataclass(frozen=True)
class Joint:
    name: str
    kind: Literal["revolute", "continuous", "fixed"]
    parent: str
    child: str
    origin: Vec3  # m, the joint frame in the parent's frame (no rotation: every frame stays aligned at zero)
    axis: Vec3
    effort: float = 0.0  # N·m
    velocity: float = 0.0  # rad/s
    lower: float | None = None  # rad, revolute only
    upper: float | None = None
    mimic: str | None = None  # the joint this one copies (multiplier 1, offset 0)


@dataclass(frozen=True)
class BodyTree:
    name: str
    bodies: tuple[Body, ...]
    joints: tuple[Joint, ...]

    @property
    def servo_joints(self) -> tuple[str, ...]:
        """The driven joints in servo table order: every joint axis, base first, then every wheel."""
        return tuple(j.name for j in self.joints if j.kind != "fixed" and j.mimic is None)


def link_name(i: int) -> str:
    """URDF link name of robot link i (0-based)."""
    return f"link_{i + 1}"


def joint_name(j: int, axis: str) -> str:
    """Joint name of robot joint j (0-based) about `axis` (roll, pitch, yaw)."""
    return f"joint_{j + 1}_{axis}"


def wheel_joint_name(i: int, w: int = 0) -> str:
    """Joint name of wheel w of link i (0-based); w = 0 is the driven one."""
    return f"wheel_{i + 1}" if w == 0 else f"wheel_{i + 1}_{w + 1}"


def wheel_body_name(i: int, w: int = 0) -> str:
    """Body name of wheel w of link i (0-based)."""
    return f"{wheel_joint_name(i, w)}_wheel"


def wheel_positions(robot: Robot) -> list[Vec3]:
    """Wheel centres in the link frame: the axle (wheel_offset − wheel_radius) below the centre
    line, the wheels' mid-planes spread evenly over the track along it."""
    n = robot.wheels_per_link
    y = -(robot.wheel_offset - robot.wheel_radius)
    zs = [0.0] if n == 1 else [robot.wheel_track * (w / (n - 1) - 0.5) for w in range(n)]
    return [(0.0, y, z) for z in zs]


def body_tree(robot: Robot) -> BodyTree:
    """The robot's bodies and joints (see the module docstring for the frames)."""
    n_w = robot.wheels_per_link
    a, b, c = robot.link_length, robot.link_height, robot.link_width

    def box(frames: int) -> Inertial:
        mass = robot.link_mass - n_w * robot.wheel_mass - frames * FRAME_MASS
        if mass <= 0:
            raise ConfigError(f"link mass {robot.link_mass} kg must exceed its {n_w} wheels' "
                              f"{n_w * robot.wheel_mass:g} kg (it is the whole module's mass)")
        return Inertial(mass, (mass * (b * b + c * c) / 12.0, mass * (a * a + c * c) / 12.0,
                               mass * (a * a + b * b) / 12.0))

    r, h, m = robot.wheel_radius, robot.wheel_width, robot.wheel_mass
    across = m * (3.0 * r * r + h * h) / 12.0
    wheel = Inertial(m, (across, across, 0.5 * m * r * r))
    frame = Inertial(FRAME_MASS, (FRAME_INERTIA,) * 3)
    half = 0.5 * robot.link_length
    bodies: list[Body] = []
    joints: list[Joint] = []
    for i in range(robot.links):
        # the joint before link i (every link but the first) carries three frames of its module's mass
        bodies.append(Body(link_name(i), box(3 if i > 0 else 0), Box((a, b, c))))
    for j in range(robot.links - 1):
        parent = link_name(j)
        for k, axis in enumerate(AXES):
            child = f"{joint_name(j, axis)}_frame"
            bodies.append(Body(child, frame, None))
            origin = (half, 0.0, 0.0) if axis == "roll" else (0.0, 0.0, 0.0)
            joints.append(Joint(joint_name(j, axis), "revolute", parent, child, origin,
                                AXIS_VECTORS[axis], robot.joint_stall_torque, robot.joint_max_speed,
                                float(robot.joint_min[j, k]), float(robot.joint_max[j, k])))
            parent = child
        # A joint origin comes before its rotation, but link j+1's midpoint is L/2
        # along link j+1's own x: a fixed joint after the yaw carries that step.
        joints.append(Joint(f"joint_{j + 1}_to_{link_name(j + 1)}", "fixed", parent, link_name(j + 1),
                            (half, 0.0, 0.0), (1.0, 0.0, 0.0)))
    for i in range(robot.links):
        for w, pos in enumerate(wheel_positions(robot)):
            name = wheel_joint_name(i, w)
            bodies.append(Body(wheel_body_name(i, w), wheel, Cylinder(r, h)))
            joints.append(Joint(name, "continuous", link_name(i), wheel_body_name(i, w), pos, WHEEL_AXIS,
                                robot.wheel_stall_torque, robot.wheel_no_load_speed,
                                mimic=None if w == 0 else wheel_joint_name(i, 0)))
    return BodyTree(robot.name, tuple(bodies), tuple(joints))
