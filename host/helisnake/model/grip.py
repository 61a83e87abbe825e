"""Grip and torque analysis: can the coil carry its weight by friction, and at what cost in torque?

Pure SI statics; nothing here knows servo registers (the compliance slope to
stiffness map is the servo layer's, helisnake.servo.dxl).

Friction. The coil touches the pole only through its wheels, and the contact
normals are radial, so horizontal: gravity has no normal component, and the
whole weight W = m g must be carried by the contacts' tangential forces. On the
unrolled pole a wheel heads at φ; W splits into W sin φ along the rolling
direction (traction, which the wheel motors hold: Σ τ_wheel = W r_w sin φ) and
W cos φ across it (side friction, the non-holonomic constraint). Both are
friction at the same contacts, bounded by one cone per contact, so

    μ ΣN ≥ |Σ F_t| = √((W sin φ)² + (W cos φ)²) = W,   N_req = W / μ.

The geometry factor is 1 for every φ: the pitch moves load between the
wheels' torque and their side grip, not onto the normal force. (The issue's own
example, 3.0 kg at μ 0.25 -> 118 N, is this.)

Not every contact can sit on its friction cone at once (the squeeze presses the
wheels unevenly: about half of them carry load), so only FRICTION_USE of μ ΣN
is counted on: N_req = W / (μ · FRICTION_USE). The physics twin fixes it: over
the sweep (bench/sweep.py) coils whose measured ΣN gave μ ΣN / W = 1.13 slid
and 1.65 held; 0.75 puts the line at 1.33.

Squeeze. The grip commands, at joint j, the share w_j of the way from the
helix of radius R to that of R − s (squeeze_profile: 0 at the coil's end
joints, ¼ next to them, 1 inside), while the pole holds the links at R; each
joint then sits Δq off its goal and pushes back k Δq (compliance: torque
proportional to position error). By virtual work the joints' torques against
the coil's radial mode give the total normal force,

    ΣN · δR = Σ τ · δq   ->   ΣN = k Σ e_j · ∂q/∂R,

with e_j = w_j e the joints' error. The coil does not have to keep the commanded
pitch: pressed against the pole it relaxes along ∂q/∂φ too, so e is the part of
a = ∂q/∂R · s_eff orthogonal to b = ∂q/∂φ, and

    ΣN = k C s_eff,   C = CHAIN_RELAXATION Σ_j w_j (|a|² − (a·b)²/|b|²),
    s_eff = max(0, s − δ_straddle − δ_c).

The chain's other modes (its free ends, a twist) relax it further still; the
twin and the MuJoCo prototype agree on CHAIN_RELAXATION = 0.62 (the twin's
58 N/mm at slope 8 on the paper's pole against 93 N/mm with the pitch alone).
δ_straddle: a link's two wheels sit ± track/2 along its axle, which crosses the
pole at the pitch, so a wheel's rim at d from the link's centre line stands
(d sin φ)² / (2 r_p) off the surface where the centre line touches it; the squeeze
counts once each wheel bears across its width, out to its outer edge,
d = (track + width) / 2: 0.74 mm on the paper's pole (the twin's contact begins
at 0.74 mm of squeeze), 2.4 mm on a 0.12 m pole at 25°. δ_c is the
covering's own give (0 for the twin's pole). For the paper's coil (R 0.1275 m,
φ 15°, 6 joints) squeezed at every joint C = 660 m⁻² (1770 if the pitch could
not relax); with the ends ramped (Σ w_j = 2.5 of 6) C = 275 m⁻². The MuJoCo
prototype's figures (physics-notes) follow: 100 N·m/rad at 2 mm gives 83 N
(measured 89 N), 23 N·m/rad at 3 mm gives 34 N (measured 40 N; it falls: 34 N
is below the 44 N the friction use asks), 100 N·m/rad at 1 mm gives 17 N
(measured: slides while settling).

Why the ends are ramped (squeeze_profile). An end link has one neighbour: a squeezed end
joint presses it on the pole with its whole torque and pulls the next link off by the same
force. On the twin a squeeze at every joint leaves links 1 and 5 at 0 N; the climb's
leading unit (links 5–6) is then pushed from the joint between links 4 and 5 (id 14), 1.5
links behind its loaded wheels, and rolling without side slip turns its heading further the
further it goes (a pushed
trailer: link 6 rises from 16° to 24° of elevation and link 5 lifts 10 mm off the pole,
in either direction of travel, at 0.1 of the mass, with either wheel loop) until the
joints hold what friction gives that lever, μ N₆ · 0.285 m ≈ 0.9 · 17 N · 0.285 m ≈ 4.4 N·m:
that joint's pitch sits at the 3.7 N·m stall. With the ends ramped the leading link presses
lightly (2 N instead of 16 N after the grip), its wheels side-slip before the joints behind
it load up, and the paper's climb at slope 4 and 2 mm peaks at 2.6 N·m roll and 1.8 pitch
once the wheels have started (tests/physics/test_grip_profile.py).

Torques. A joint axis holds k |e| from the squeeze plus the link's own weight,
the paper's G (eq. 1-3, helisnake.model.dynamics) at the joint's angles. The
wheels: half of them carry load (physics-notes: about 7 of 14) and one servo
drives both wheels of its link, so the worst servo holds
wheels_per_link · W r_w sin φ / (wheels / 2). Each is compared with stall and
with the maker's continuous guidance (1/5 of stall; the stall torques are the
robot's, 3.7 N·m for the DX-117 and RX-28 at 18.5 V); the margin is the ratio
capacity / need.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from helisnake.errors import HelisnakeError
from helisnake.model.dynamics import G, link_gravity
from helisnake.model.helix import link_frames, make_helix
from helisnake.model.kinematics import inverse_kinematics
from helisnake.model.robot import AXES, Robot

CONTINUOUS_FRACTION = 0.2  # the maker's recommended continuous load: at most 1/5 of stall
CARPET_MU = 0.9  # the paper's carpeted pole: the friction of the MuJoCo prototype's base case
CARPET_GIVE = 0.0  # m, what the covering gives before the coil bends (the twin's pole: none)
# Rubber on dry rough concrete reaches about 1; no wheel covering on a pole is near 3 (the
# twin's pole takes the same range). A larger μ is a typo, and the margins it would print
# (3e8 at μ 1e9) mean nothing.
MU_MAX = 3.0
FRICTION_USE = 0.75  # share of μ ΣN the coil can count on (see the module docstring)
CHAIN_RELAXATION = 0.62  # the chain's stiffness against the pole beyond the pitch mode (ditto)
_STEP = 1e-6  # m and rad, central-difference step for the coil's derivatives


class GripRefused(HelisnakeError):
    """The plan cannot hold the robot on the pole, or needs torque beyond stall."""


@dataclass(frozen=True)
class Surface:
    """The pole's surface: friction coefficient μ and the give δ_c (m) of its covering."""

    mu: float = CARPET_MU
    give: float = CARPET_GIVE

    def __post_init__(self) -> None:
        if not (math.isfinite(self.mu) and 0.0 < self.mu <= MU_MAX):
            raise GripRefused(f"friction {self.mu!r} must be > 0 and <= {MU_MAX:g} (rubber on dry "
                              f"concrete is about 1)")
        if not (math.isfinite(self.give) and self.give >= 0.0):
            raise GripRefused(f"surface give {self.give!r} m must be >= 0")


@dataclass(frozen=True)
class CoilCompliance:
    """How the coil of radius R at pitch φ answers a squeeze, per metre of effective squeeze."""

    error_per_squeeze: np.ndarray  # (3,) rad/m, each joint's position error (present − goal) per axis
    normal_per_stiffness: float  # C, m⁻²: ΣN = k C s_eff


def squeeze_profile(joints: int) -> np.ndarray:
    """(joints,) the share of the grip's squeeze each joint commands, from the coil's ends
    inward 0, ¼, then 1 (see the module docstring: a squeezed end joint levers its
    neighbour off the pole). On the twin 0, ½, 1 still let the leading links wind up to
    81–84 % of stall in 3 of 5 climbs; 0, ¼, 1 stayed under 80 % in 4 of 4."""
    j = np.arange(joints)
    # (the 0.5's sign is squared away: the mutation gate's −0.5 is an equivalent mutant)
    return np.minimum(1.0, (0.5 * np.minimum(j, joints - 1 - j)) ** 2)


def coil_compliance(robot: Robot, pitch: float, radius: float,
                    profile: np.ndarray | None = None) -> CoilCompliance:
    """The joints' error and the normal force per unit squeeze and stiffness (see the module
    docstring). `profile`: each joint's share of the squeeze (squeeze_profile); None: all of it."""

    def angles(r: float, phi: float) -> np.ndarray:
        h = make_helix(phi, robot.links, robot.link_length, radius=r, wheel_offset=0.5 * r)
        return inverse_kinematics(link_frames(h))

    # Every joint of a helix has the same angles, so joint 0 stands for all.
    a = (angles(radius + _STEP, pitch) - angles(radius - _STEP, pitch))[0] / (2 * _STEP)
    # ∂q/∂φ up to its scale (1 / 2 step), which the projection below cancels
    b = (angles(radius, pitch + _STEP) - angles(radius, pitch - _STEP))[0]
    # the part the pitch cannot relax, less what the chain's other modes relax (the
    # energy k|e|²/2 per unit squeeze shrinks by CHAIN_RELAXATION, the errors by its root)
    e = (a - (a @ b) / (b @ b) * b) * math.sqrt(CHAIN_RELAXATION)
    # The goal is R − s, the pole holds R: present − goal = q(R) − q(R − s) = +a s (at full share).
    shares = np.ones(robot.links - 1) if profile is None else np.asarray(profile, dtype=float)
    return CoilCompliance(error_per_squeeze=e, normal_per_stiffness=float(np.sum(shares) * (e @ e)))


def straddle(robot: Robot, pitch: float, pole_radius: float) -> float:
    """m: how far a link's wheels, out to their outer edges, stand off a round pole
    where its centre line touches it."""
    d = 0.5 * (robot.wheel_track + robot.wheel_width) * math.sin(pitch)
    return d * d / (2.0 * pole_radius)  # d's sign is squared away (an equivalent mutant)


@dataclass(frozen=True)
class GripAnalysis:
    """What the coil needs and what it gives. SI: kg, N, N·m, N·m/rad, m, rad."""

    mass: float
    weight: float
    pitch: float
    mu: float
    squeeze: float
    stiffness: float
    normal_required: float  # N, W / μ
    normal_available: float  # N, k C s_eff
    joint_torque: np.ndarray  # (3,) N·m, holding torque per axis (roll, pitch, yaw), worst joint
    wheel_torque: float  # N·m, the most loaded wheel servo
    gravity_torque: np.ndarray  # (3,) N·m, the part of joint_torque the links' own weight needs
    expected_error: np.ndarray  # (3,) rad, |present − goal| per axis while gripping
    stall_torque: float  # N·m, the joint servos' (the robot's joint_stall_torque)
    wheel_stall_torque: float  # N·m, the wheel servos'

    @property
    def grip_margin(self) -> float:
        return self.normal_available / self.normal_required

    @property
    def joint_stall_margin(self) -> float:
        return self.stall_torque / float(np.max(self.joint_torque))

    @property
    def joint_continuous_margin(self) -> float:
        return CONTINUOUS_FRACTION * self.joint_stall_margin

    @property
    def wheel_stall_margin(self) -> float:
        return self.wheel_stall_torque / self.wheel_torque

    @property
    def wheel_continuous_margin(self) -> float:
        return CONTINUOUS_FRACTION * self.wheel_stall_margin

    @property
    def deforming_threshold(self) -> np.ndarray:
        """(3,) rad: the joint error beyond which an axis cannot push back. Torque grows
        as k · error up to stall, so past (stall − the link's own weight torque) / k the
        servo is saturated and the coil gives way; never below the grip's own error."""
        return np.maximum((self.stall_torque - self.gravity_torque) / self.stiffness, self.expected_error)

    @property
    def holds(self) -> bool:
        return self.refusal() is None

    def refusal(self) -> str | None:
        """One line naming the limit this plan breaks, or None when it holds."""
        deg = math.degrees(self.pitch)
        if self.grip_margin < 1.0:
            return (f"friction {self.mu:g} cannot hold {self.mass:.1f} kg at {deg:g}°: the coil must "
                    f"press {self.normal_required:.0f} N, it presses {self.normal_available:.0f} N "
                    f"(squeeze {self.squeeze * 1e3:g} mm at {self.stiffness:.0f} N·m/rad)")
        worst = int(np.argmax(self.joint_torque))
        if self.joint_torque[worst] > self.stall_torque:
            return (f"the {AXES[worst]} joints must hold {self.joint_torque[worst]:.2f} N·m to grip "
                    f"with {self.squeeze * 1e3:g} mm at {self.stiffness:.0f} N·m/rad, beyond the "
                    f"servos' {self.stall_torque:g} N·m stall")
        if self.wheel_torque > self.wheel_stall_torque:
            return (f"a wheel servo must hold {self.wheel_torque:.2f} N·m to carry {self.mass:.1f} kg "
                    f"at {deg:g}°, beyond its {self.wheel_stall_torque:g} N·m stall")
        return None


def analyse(robot: Robot, pitch: float, radius: float, surface: Surface, squeeze: float,
            stiffness: float, mass: float | None = None,
            profile: np.ndarray | None = None) -> GripAnalysis:
    """The grip of `robot` coiled at radius R (m) and pitch φ (rad), squeezed by s (m)
    with joint stiffness k (N·m/rad), on `surface`. `mass` (kg) defaults to the robot's;
    `profile` is each joint's share of the squeeze (squeeze_profile, as the climb commands
    it), None a squeeze at every joint. The worst joint holds its largest share."""
    if not (math.isfinite(squeeze) and squeeze >= 0.0):
        raise GripRefused(f"squeeze {squeeze!r} m must be >= 0")
    if not (math.isfinite(stiffness) and stiffness > 0.0):
        raise GripRefused(f"joint stiffness {stiffness!r} N·m/rad must be > 0")
    m = robot.links * robot.link_mass if mass is None else mass
    weight = m * G
    coil = coil_compliance(robot, pitch, radius, profile)
    s_eff = max(0.0, squeeze - surface.give - straddle(robot, pitch, radius - robot.wheel_offset))
    share = 1.0 if profile is None else float(np.max(profile))
    squeeze_error = np.abs(coil.error_per_squeeze) * s_eff * share
    # The paper's gravity term at the coil's joint angles, scaled to the mass carried.
    h = make_helix(pitch, robot.links, robot.link_length, radius=radius, wheel_offset=0.5 * radius)
    q = np.zeros((robot.links - 1, 4))
    q[:, :3] = inverse_kinematics(link_frames(h))
    # every joint of the helix has the same angles, so the same G: joint 0 stands for all
    gravity = np.abs(link_gravity(robot, q)[0, :3]) * (m / (robot.links * robot.link_mass))
    joint = stiffness * squeeze_error + gravity
    wheels = robot.links * robot.wheels_per_link
    wheel = robot.wheels_per_link * weight * robot.wheel_radius * math.sin(pitch) / (wheels / 2.0)
    return GripAnalysis(
        mass=m, weight=weight, pitch=pitch, mu=surface.mu, squeeze=squeeze, stiffness=stiffness,
        normal_required=weight / (surface.mu * FRICTION_USE),
        normal_available=stiffness * coil.normal_per_stiffness * s_eff,
        joint_torque=joint, wheel_torque=wheel, gravity_torque=gravity,
        expected_error=squeeze_error + gravity / stiffness,
        stall_torque=robot.joint_stall_torque, wheel_stall_torque=robot.wheel_stall_torque,
    )
