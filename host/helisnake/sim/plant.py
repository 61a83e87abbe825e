"""Simulated pole climbing: the coil as a rigid body screwing about the pole axis.

The plant is pure: time advances only through `step(dt, wheel_speeds)`.

Shape. The coil's shape comes from the joint angles the joint servos report,
through forward kinematics from an arbitrary base. Every joint's motion (link k
frame to link k+1 frame) is a screw; on a helix all of them share one axis, the
pole axis. The plant takes the mean of those screw axes as the coil's axis and
places the shape around the pole with that axis on world y, link 0's midpoint at
coil angle 0 and link 0's contact at height 0. The state (coil angle θ, height
h) then turns and lifts that placed shape about the pole axis. A straight chain
has no screw axis: it is not coiled, and its wheels cannot climb.

Motion. Over a step the coil moves by the least-squares screw (ω_z, v_z) of
helisnake.model.constraint.fit_screw over every wheel's no-slip constraint; the
residual is the slip. On a helix every wheel heads at φ, so one screw satisfies
all of them with p = v_z/ω_z = r_p tan φ and the slip is zero; any other shape
leaves a residual. Joint motion within a step is ignored (quasi-static shape).

The pole. A coil whose nearest wheel is more than CONTACT_TOLERANCE outside the
pole's surface does not touch it: the wheels roll on nothing, and it does not
climb (ω_z = v_z = 0; `on_pole` is False). A coil tighter than the pole is taken
as pressing on it (a grip) and climbs. The kinematic plant has no friction,
mass or taper: those need the twin (sim.physics).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from helisnake.model.constraint import fit_screw, heading_spread, wheel_headings
from helisnake.model.dynamics import G
from helisnake.errors import GeometryError
from helisnake.model.helix import LinkFrames
from helisnake.model.kinematics import forward_kinematics
from helisnake.model.robot import Robot


# A joint rotating by less than this (rad) has no usable screw axis.
MIN_SCREW_ANGLE = 1e-6
# m: a wheel this far outside the pole still counts as touching it. The joint servos'
# 0.29° position steps move the contacts by up to about 1 mm along the chain; a coil
# planned for another pole is off by centimetres (0.6 m on 0.145 m: 227 mm).
CONTACT_TOLERANCE = 0.003


@dataclass(frozen=True)
class PlantState:
    """What the plant exposes at one instant. SI units."""

    t: float  # s, plant time
    height: float  # m, rise of the coil along the pole since the start
    coil_angle: float  # rad, turn of the coil about the pole axis since the start
    omega_z: float  # rad/s, last step's coil rate about +y
    v_z: float  # m/s, last step's climb speed
    slip: float  # m/s, RMS slip velocity over the wheels (fit residual)
    slip_ratio: float  # slip / mean wheel rolling speed (0 when the wheels stand still)
    heading_spread: float  # rad, largest minus smallest wheel heading on the unrolled pole
    contact_gap: float  # m, largest |contact radius − pole radius| over the wheels
    coiled: bool  # the shape has a screw axis, i.e. it can wrap a pole
    on_pole: bool = False  # coiled, and its nearest wheel within CONTACT_TOLERANCE of the surface
    joint_torque: None = None  # the kinematic plant has no forces
    grip_margin: float = math.nan


def _rotation_axis(r: np.ndarray) -> tuple[np.ndarray, float]:
    """Unit axis and angle in [0, π] of a rotation matrix."""
    w = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    s = 0.5 * float(np.linalg.norm(w))
    c = 0.5 * (float(np.trace(r)) - 1.0)
    angle = math.atan2(s, c)
    if s < 1e-12:
        return np.zeros(3), angle
    return w / (2.0 * s), angle


def _align(u: np.ndarray) -> np.ndarray:
    """A rotation taking unit vector u onto +y (Rodrigues, with the antiparallel case)."""
    y = np.array([0.0, 1.0, 0.0])
    v = np.cross(u, y)
    c = float(np.dot(u, y))
    if c < -1.0 + 1e-12:
        return np.diag([1.0, -1.0, -1.0])  # half turn about x
    k = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    return np.eye(3) + k + k @ k / (1.0 + c)


def place_on_pole(frames: LinkFrames, wheel_offset: float) -> LinkFrames | None:
    """The shape moved so its mean screw axis is world y, link 0's midpoint at
    coil angle 0 (on +z) and link 0's contact at height 0; None when straight."""
    rot, mid = frames.rotations, frames.midpoints
    axes, points = [], []
    for k in range(len(rot) - 1):
        r = rot[k + 1] @ rot[k].T  # this joint's motion, in the base frame
        t = mid[k + 1] - r @ mid[k]
        u, angle = _rotation_axis(r)
        if angle < MIN_SCREW_ANGLE:
            continue
        axes.append(u)
        # point on the axis nearest the origin: (I − R) p = t − (u·t) u, p ⊥ u
        t_perp = t - np.dot(u, t) * u
        p = np.linalg.lstsq(np.eye(3) - r, t_perp, rcond=None)[0]
        points.append(p - np.dot(p, u) * u)
    if not axes:
        return None
    u = np.mean(axes, axis=0)
    norm = float(np.linalg.norm(u))
    if norm < 1e-9:
        return None
    u /= norm
    # the point nearest (least squares) to every axis line, all taken parallel to u
    p0 = np.mean([p - np.dot(p, u) * u for p in points], axis=0)
    q = _align(u)
    rot_w = np.einsum("ij,kjl->kil", q, rot)
    mid_w = (mid - p0) @ q.T
    # turn about y so link 0's midpoint lies on +z, then drop its contact to height 0
    ang = math.atan2(mid_w[0, 0], mid_w[0, 2])
    ca, sa = math.cos(ang), math.sin(ang)
    ry = np.array([[ca, 0.0, -sa], [0.0, 1.0, 0.0], [sa, 0.0, ca]])  # rotation by −ang about y
    rot_w = np.einsum("ij,kjl->kil", ry, rot_w)
    mid_w = mid_w @ ry.T
    contact0 = mid_w[0] - wheel_offset * rot_w[0][:, 1]
    mid_w[:, 1] -= contact0[1]
    return LinkFrames(rotations=rot_w, midpoints=mid_w)


def screw_frames(frames: LinkFrames, theta: float, height: float) -> LinkFrames:
    """Frames turned by θ about world y and lifted by `height`."""
    c, s = math.cos(theta), math.sin(theta)
    ry = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    mid = frames.midpoints @ ry.T
    mid[:, 1] += height
    return LinkFrames(rotations=np.einsum("ij,kjl->kil", ry, frames.rotations), midpoints=mid)


class Plant:
    """The coil on a pole of radius `pole_radius`; see the module docstring."""

    def __init__(self, robot: Robot, pole_radius: float) -> None:
        if not pole_radius > 0.0:
            raise GeometryError(f"pole radius {pole_radius} m must be positive")
        self.robot = robot
        self.pole_radius = pole_radius
        self.t = 0.0
        self.height = 0.0
        self.coil_angle = 0.0
        self.rolled = np.zeros(robot.links)  # m, distance each wheel rolled: ∫ r_w ω_w dt
        self.slip_distance = 0.0  # m, ∫ RMS slip dt: what the wheels scrubbed
        self._joints: np.ndarray | None = None
        self._placed: LinkFrames | None = None
        self._contacts = np.zeros((robot.links, 3))
        self._rolling = np.zeros((robot.links, 3))
        self._spread = 0.0
        self._gap = math.inf
        self._on_pole = False
        self._press = 0.0
        self._rise = 0.0
        self._last = (0.0, 0.0, 0.0, 0.0)  # ω_z, v_z, slip, slip ratio
        self._screw_key: bytes | None = None  # wheel speeds the screw was fitted for
        self._screw = None
        self._w_key: bytes | None = None      # wheel speeds of the last step, and from them:
        self._w_moving = False
        self._rolling_speed = 0.0
        self.set_joint_angles(np.zeros((robot.links - 1, 3)))

    # -- shape -----------------------------------------------------------------
    def set_joint_angles(self, joint_angles: np.ndarray) -> None:
        """The joint angles (n-1, 3) rad the joint servos report now."""
        q = np.asarray(joint_angles, dtype=float).reshape(self.robot.links - 1, 3)
        if self._joints is not None and np.array_equal(q, self._joints):
            return
        self._joints = q.copy()
        self._screw_key = None
        fk = forward_kinematics(np.eye(3), np.zeros(3), q, self.robot.link_length)
        self._placed = place_on_pole(fk, self.robot.wheel_offset)
        if self._placed is None:
            self._spread, self._gap, self._rise, self._on_pole = 0.0, math.inf, 0.0, False
            self._press = 0.0
            return
        self._contacts = self._placed.contacts(self.robot.wheel_offset)
        self._rolling = self._placed.rotations[:, :, 0]
        self._spread = heading_spread(wheel_headings(self._contacts, self._rolling))
        self._rise = float(np.mean(self._rolling[:, 1]))
        radii = np.hypot(self._contacts[:, 0], self._contacts[:, 2])
        self._gap = float(np.max(np.abs(radii - self.pole_radius)))
        self._on_pole = float(np.min(radii)) - self.pole_radius <= CONTACT_TOLERANCE
        self._press = max(0.0, self.pole_radius - float(np.mean(radii)))

    @property
    def press(self) -> float:
        """m the coil's wheels reach inside the pole's surface, on the mean (0: not pressing)."""
        return self._press
    @property
    def rise_sine(self) -> float:
        """Mean sine of the links' elevation: sin φ on a helix, 0 when straight."""
        return self._rise

    @property
    def coiled(self) -> bool:
        return self._placed is not None

    @property
    def on_pole(self) -> bool:
        return self._on_pole

    def frames(self) -> LinkFrames | None:
        """Link frames in the world now, or None when the chain is straight."""
        if self._placed is None:
            return None
        return screw_frames(self._placed, self.coil_angle, self.height)

    # -- motion ----------------------------------------------------------------
    def step(self, dt: float, wheel_speeds: np.ndarray | float) -> PlantState:
        """Advance by dt s with wheel speeds (n,) rad/s (positive rolls a link along +x)."""
        if not dt >= 0.0:
            raise ValueError(f"dt {dt} s must be >= 0")
        w = np.asarray(wheel_speeds, dtype=float)
        if w.shape != self.rolled.shape:
            w = np.broadcast_to(w, self.rolled.shape)
        r_w = self.robot.wheel_radius
        self.t += dt
        self.rolled += r_w * w * dt
        key = w.tobytes()
        if key != self._w_key:  # wheel speeds and shape mostly hold still between steps
            self._w_key = key
            self._w_moving = bool(w.any())
            self._rolling_speed = float(np.mean(np.abs(w))) * r_w
            self._screw_key = None
        if not self._on_pole or not self._w_moving:
            # not wrapped round the pole (the plant models the pole only) or standing still
            self._last = (0.0, 0.0, 0.0, 0.0)
            return self.state()
        if key != self._screw_key:
            self._screw = fit_screw(self._contacts, self._rolling, w, r_w)
            self._screw_key = key
        screw = self._screw
        self.coil_angle += screw.omega_z * dt
        self.height += screw.v_z * dt
        self.slip_distance += screw.residual * dt
        self._last = (screw.omega_z, screw.v_z, screw.residual, screw.residual / self._rolling_speed)
        return self.state()

    def state(self) -> PlantState:
        omega_z, v_z, slip, ratio = self._last
        return PlantState(
            t=self.t,
            height=self.height,
            coil_angle=self.coil_angle,
            omega_z=omega_z,
            v_z=v_z,
            slip=slip,
            slip_ratio=ratio,
            heading_spread=self._spread,
            contact_gap=self._gap,
            coiled=self._placed is not None,
            on_pole=self._on_pole,
        )

    @property
    def potential_energy(self) -> float:
        """J gained against gravity since the start: total mass · g · height."""
        return self.robot.links * self.robot.link_mass * G * self.height
