"""The plan of a coil: helix -> link frames -> joint angles -> servo goals, plus the wheel drive.

plan() is what `plan` and `plot` print and what `climb` checks before anything
moves; the climb itself does not call it per cycle (it samples its shape
trajectories and sends the one wheel speed). It does everything with
whole-array operations, so 1000 links cost about as much Python as 7.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np

from helisnake.errors import GeometryError, ServoRangeError
from helisnake.model import collision, constraint, grip, regulated_grip, thermal
from helisnake.model.helix import Helix, LinkFrames, Model, link_frames, make_helix
from helisnake.model.kinematics import inverse_kinematics, rot_xzy
from helisnake.model.robot import Robot, check_joint_limits
from helisnake.model.velocity import ClimbVelocity, climb_velocity
from helisnake.servo import dxl
from helisnake.servo import mapping as servo_map


# A coil grips by wrapping the pole: less than one full turn leaves an open side the
# robot slides off through (the grip analysis may ask for more, never for less).
MIN_TURNS = 1.0
WHEEL_OFFSET_TOLERANCE = 0.002  # m the centre-line may sit above the robot's wheel offset


def check_coil(helix: Helix, robot: Robot, min_turns: float = MIN_TURNS) -> None:
    """Refuse (GeometryError) a helix the robot cannot hang on: fewer than `min_turns`
    turns of the pole, wheels that do not reach it, or a body that hits it."""
    reach = robot.wheel_offset + WHEEL_OFFSET_TOLERANCE
    if helix.wheel_offset > reach:
        raise GeometryError(
            f"wheel offset {helix.wheel_offset:.4g} m: the wheels would not reach the pole; "
            f"the robot's wheels ({robot.source}) put the link centre-line {robot.wheel_offset:g} m "
            f"above it")
    floor = robot.link_height / 2.0
    if helix.wheel_offset <= floor:
        raise GeometryError(
            f"wheel offset {helix.wheel_offset:.4g} m: the link body (half height {floor:g} m) "
            f"would hit the pole")
    if not helix.turns >= min_turns:
        raise GeometryError(
            f"the coil makes {helix.turns:.3g} turns of the pole; it must make at least "
            f"{min_turns:g} to grip it ({helix.links} links of {helix.link_length:g} m, pitch "
            f"{math.degrees(helix.pitch):g}°, pole diameter {2 * helix.pole_radius:.4g} m): use more "
            f"links, a lower pitch or a thinner pole")


def realised_rise_sine(robot: Robot, joint_angles: np.ndarray) -> float:
    """sin of the pitch of the coil the servos actually hold for these joint angles (rad).

    Goal positions are whole servo units (0.29°), so the chain the servos hold is a
    slightly different helix: for the paper's coil, φ = 15.10° instead of 15°, a 0.66%
    faster climb per wheel turn. Each joint's relative rotation turns about the coil's
    axis (expressed in the link's frame), and the link's x makes the pitch with the
    plane normal to it: sin φ = |axis · x|, averaged over the joints."""
    held = servo_map.joint_angles_from_positions(robot, servo_map.goal_positions(robot, joint_angles))
    r = rot_xzy(held)
    w = np.stack([r[:, 2, 1] - r[:, 1, 2], r[:, 0, 2] - r[:, 2, 0], r[:, 1, 0] - r[:, 0, 1]], axis=-1)
    norm = np.linalg.norm(w, axis=-1)
    if not np.all(norm > 1e-12):
        raise GeometryError("the joint angles are not a coil (a joint does not turn)")
    return float(np.mean(np.abs(w[:, 0]) / norm))


@dataclass(frozen=True)
class Plan:
    robot: Robot
    helix: Helix
    frames: LinkFrames
    joint_angles: np.ndarray  # (n-1, 3) rad, columns roll, pitch, yaw
    goal_positions: np.ndarray  # (n-1, 3) DX-117 Goal Position
    velocity: ClimbVelocity
    wheel_commands: np.ndarray  # (n,) RX-28 wheel-mode Moving Speed

    # The slip check is a diagnostic, not part of the command path, so it is
    # worked out only when asked for.
    @cached_property
    def contacts(self) -> np.ndarray:
        """(n, 3) m, wheel contact points: wheel offset below each midpoint."""
        return self.frames.contacts(self.helix.wheel_offset)

    @cached_property
    def headings(self) -> np.ndarray:
        """(n,) rad, each wheel's rolling direction on the unrolled pole surface."""
        return constraint.wheel_headings(self.contacts, self.frames.rotations[:, :, 0])

    @cached_property
    def heading_spread(self) -> float:
        return constraint.heading_spread(self.headings)

    @cached_property
    def screw(self) -> constraint.Screw:
        """Least-squares coil motion for the commanded wheel speed, with its slip."""
        return constraint.fit_screw(
            self.contacts, self.frames.rotations[:, :, 0],
            self.velocity.wheel_speed, self.robot.wheel_radius,
        )


def plan(
    robot: Robot,
    pitch: float,
    *,
    radius: float | None = None,
    pole_diameter: float | None = None,
    wheel_offset: float | None = None,
    climb_speed: float = 0.0,
    model: Model = "tangent",
    theta0: float = 0.0,
    height0: float = 0.0,
    min_turns: float = MIN_TURNS,
    squeeze: float = 0.0,
) -> Plan:
    """Plan the helix of pitch φ (rad) for `robot` and drive it at climb_speed (m/s).

    Give radius (R, m), or pole_diameter (m), or both. The wheel offset
    R − pole radius defaults to the robot's. Link 0's midpoint sits at angle
    theta0 (rad) and height height0 (m). Raises GeometryError, JointLimitError or
    ServoRangeError rather than return a plan the robot cannot follow: among them
    a coil of fewer than `min_turns` turns, wheels that miss the pole (check_coil), and bodies
    that intersect: link with link, link or wheel with the pole, wheel with link (collision).
    `squeeze` (m): this is a grip's coil, commanded that much inside the pole, whose surface
    stops it; its bodies may reach that much further into the pole.
    """
    if wheel_offset is None and (radius is None or pole_diameter is None):
        wheel_offset = robot.wheel_offset
    helix = make_helix(
        pitch, robot.links, robot.link_length,
        radius=radius, pole_diameter=pole_diameter, wheel_offset=wheel_offset, model=model,
    )
    check_coil(helix, robot, min_turns)
    frames = link_frames(helix, theta0, height0)
    angles = inverse_kinematics(frames)
    check_joint_limits(robot, angles)
    collision.check_bodies(robot, frames, helix.pole_radius, squeeze)
    goals = servo_map.goal_positions(robot, angles)
    velocity = climb_velocity(climb_speed, pitch, helix.pole_radius, robot.wheel_radius)
    commands = servo_map.wheel_commands(robot, velocity.wheel_speed)
    if climb_speed != 0.0 and not commands.any():
        _too_slow(robot, climb_speed, velocity.wheel_rpm)
    return Plan(
        robot=robot,
        helix=helix,
        frames=frames,
        joint_angles=angles,
        goal_positions=goals,
        velocity=velocity,
        wheel_commands=commands,
    )


def _too_slow(robot: Robot, climb_speed: float, wheel_rpm: float) -> None:
    """Refuse a climb speed whose wheel command rounds to 0: the robot would stand still."""
    units = abs(wheel_rpm) * robot.wheel_units_per_rpm
    slowest = 0.5 / units * abs(climb_speed)  # m/s at which the command rounds to one unit
    raise ServoRangeError(
        f"climb speed {climb_speed * 60.0:.3g} m/min turns the wheels at {abs(wheel_rpm):.3g} rpm, "
        f"{units:.3g} RX-28 speed units, which rounds to 0: the wheels would not turn "
        f"(the slowest climb is {slowest * 60.0:.3g} m/min)")


# --- grip ---------------------------------------------------------------------

GRIP_TARGET = 1.5  # grip margin the recommendation aims for: friction and give are never known exactly
# Holding torque the recommendation keeps below, as a share of stall. With the grip's
# ends ramped (grip.squeeze_profile) the climb does not wind the coil up: on the twin the
# paper's climb at slope 4 and 2 mm (the analysis' holding torque 2.56 N·m, 0.69 of stall)
# peaked at 2.6 N·m roll and 1.8 pitch once the wheels had started, under the monitor's 0.8.
# (A squeeze at every joint, as the MuJoCo prototype had, wound the leading links up until
# a pitch joint sat at stall, 3.7 N·m against 1.68 holding: that took a reserve of half.)
HOLD_SHARE = 0.7
SQUEEZE_STEP = 0.5e-3  # m, the recommendation's squeeze grid
SQUEEZE_MAX = 10e-3  # m
# Stiffest first: a stiff coil keeps its shape under the climbing loads, and deflection
# spreads the links' headings into slip (twin, ends ramped 0, ½, 1: slope 8 and 3 mm climbed
# at 0.86 m/min where slope 4 and 2 mm climbed at 0.98; the prototype's 23 N·m/rad coil
# sagged and slid).
RECOMMENDED_SLOPES = (4, 8, 16, 32)


@dataclass(frozen=True)
class GripPlan:
    """The grip analysis of the settings a climb will use, and where they came from.

    On a tapered pole the squeeze changes as the coil climbs: `analysis` is the grip
    where it is weakest (bottom or top of the climb), `strained` where the joints
    work hardest."""

    analysis: grip.GripAnalysis
    strained: grip.GripAnalysis
    squeeze: float  # m, the squeeze to command (at the bottom of the climb)
    slope: int  # DX-117 compliance slope (registers 28 and 29)
    recommended: bool  # squeeze and slope are the analysis' own choice, not the user's
    normal_max: float  # N, the most the coil can press at any recommended slope within stall

    def refusal(self) -> str | None:
        """One line naming the limit, or None when the plan holds."""
        a = self.analysis
        if self.recommended and a.grip_margin < 1.0:
            return (f"friction {a.mu:g} cannot hold {a.mass:.1f} kg at {math.degrees(a.pitch):g}°: the "
                    f"coil must press {a.normal_required:.0f} N, it can press at most {self.normal_max:.0f} N")
        return a.refusal() or self.strained.refusal()

    def check(self) -> None:
        """Raise GripRefused with the one-line reason when the plan does not hold."""
        reason = self.refusal()
        if reason is not None:
            raise grip.GripRefused(reason)


def plan_grip(robot: Robot, helix: Helix, surface: grip.Surface, *, squeeze: float | None = None,
              slope: int | None = None, mass: float | None = None, taper: float = 0.0,
              height: float = 0.0) -> GripPlan:
    """Analyse the grip on `helix`; recommend the squeeze (m) and compliance slope unless given.

    `taper` (m of diameter per m of height) and the climb `height` (m): the pole's
    radius changes by taper · height / 2 over the climb, and the squeeze with it, so
    the grip is judged at both ends. The recommendation: at the stiffest slope of
    RECOMMENDED_SLOPES that allows it, the smallest squeeze on the SQUEEZE_STEP grid
    with grip margin >= GRIP_TARGET and every holding torque <= HOLD_SHARE of stall;
    failing that, the same within stall; failing that, the setting with the best grip
    margin within stall (which check() refuses when it is below 1). A given squeeze or
    slope is kept and only the other chosen.
    """
    change = 0.5 * taper * height  # m, the squeeze gained (lost when < 0) by the top
    top = 2.0 * (helix.pole_radius + change)
    if not top > 0.0:
        raise GeometryError(f"taper {taper:g} m/m over a climb of {height:g} m narrows the pole from "
                            f"{2.0 * helix.pole_radius:.4g} m to {top:.4g} m: no pole is left at the top")
    profile = grip.squeeze_profile(robot.links - 1)  # as the climber commands the grip

    def at(s: float, sl: int) -> tuple[grip.GripAnalysis, grip.GripAnalysis]:
        k = dxl.slope_stiffness(sl)
        bottom = grip.analyse(robot, helix.pitch, helix.radius, surface, s, k, mass, profile)
        if change == 0.0:
            return bottom, bottom
        top = grip.analyse(robot, helix.pitch, helix.radius, surface, max(0.0, s + change), k, mass,
                           profile)
        weak, hard = (bottom, top) if bottom.grip_margin <= top.grip_margin else (top, bottom)
        return weak, hard if hard.joint_stall_margin < weak.joint_stall_margin else weak

    slopes = (slope,) if slope is not None else RECOMMENDED_SLOPES
    squeezes = ((squeeze,) if squeeze is not None else
                tuple(SQUEEZE_STEP * i for i in range(1, round(SQUEEZE_MAX / SQUEEZE_STEP) + 1)))
    options = [(sl, *at(s, sl), s) for sl in slopes for s in squeezes]
    within = [o for o in options if o[2].joint_stall_margin >= 1.0]
    normal_max = max((o[1].normal_available for o in within), default=0.0)
    chosen = None
    for share in (HOLD_SHARE, 1.0):
        good = [o for o in within if o[1].grip_margin >= GRIP_TARGET and o[2].joint_stall_margin >= 1.0 / share]
        if good:
            chosen = good[0]  # the stiffest slope, then the smallest squeeze
            break
    if chosen is None:
        chosen = max(within or options, key=lambda o: o[1].grip_margin)
    return GripPlan(analysis=chosen[1], strained=chosen[2], squeeze=chosen[3], slope=chosen[0],
                    recommended=squeeze is None and slope is None, normal_max=normal_max)


# --- endurance ------------------------------------------------------------------

@dataclass(frozen=True)
class Endurance:
    """How long the servos stay below their temperature limit (register 11, on the case
    sensor) holding and climbing with the grip's torques, and the charge a climb uses.
    Times in s (inf: the servo settles below its limit), per servo in table order."""

    robot: Robot
    ambient: float  # °C
    limit: float  # °C, the servos' Temperature Limit
    height: float  # m the climb rises
    speed: float  # m/s climbing
    hold_load: np.ndarray  # (n_servos,) share of stall each servo holds
    climb_load: np.ndarray  # (n_servos,) share of stall climbing
    hold_s: np.ndarray  # from a standing start at ambient
    climb_s: np.ndarray  # climbing from ambient
    hold_after_climb_s: np.ndarray  # holding at the top, after climbing `height`
    charge_ah: float  # A·h the climb up and back down draws from the battery
    supply_v: float
    squeeze: float  # m, the squeeze these loads come from
    # the same with the squeeze lowered to what the grip needs (the climb's thermal guard does
    # that first when a servo runs hot): None when there is nothing to lower
    lowered: Endurance | None = None
    regulated: bool = False  # the loads are the squeeze loop's grip at its target force

    @property
    def hold_servo(self) -> int:
        return int(np.argmin(self.hold_after_climb_s))

    @property
    def climb_servo(self) -> int:
        return int(np.argmin(self.climb_s))

    @property
    def hold_time(self) -> float:
        """s the robot may hold at `height` once there."""
        return float(np.min(self.hold_after_climb_s))

    @property
    def climb_time(self) -> float:
        """s of climbing (up or down) before a servo reaches its limit."""
        return float(np.min(self.climb_s))

    @property
    def limit_time(self) -> float:
        """s from the start of the climb until the first servo reaches its limit, climbing
        `height` and then holding there (in the climb when it comes before the top)."""
        t_up = self.height / self.speed if self.speed > 0 else 0.0
        return self.climb_time if self.climb_time < t_up else t_up + self.hold_time

    @property
    def reach(self) -> float:
        """m the robot can climb and come back down from before the limit."""
        return self.speed * self.climb_time / 2.0

    @property
    def best_reach(self) -> float:
        """m reachable and back, the squeeze lowered where that helps."""
        return max(self.reach, self.lowered.reach) if self.lowered is not None else self.reach

    def refusal(self) -> str | None:
        """One line when climbing to `height` and back down would take a servo past its limit,
        even with the squeeze lowered to the grip's need."""
        if self.lowered is not None:
            reason = self.lowered.refusal()
            return None if reason is None else (
                f"{reason} (with the squeeze lowered to the grip's need, {self.lowered.squeeze * 1e3:.1f} mm)")
        if self.height <= 0 or self.speed <= 0:
            return None
        need = 2.0 * self.height / self.speed
        if need <= self.climb_time:
            return None
        i = self.climb_servo
        return (f"climbing {self.height:g} m and back down at {self.speed * 60:g} m/min takes "
                f"{thermal.format_duration(need)}; {self.robot.servo_name(i)} at {self.climb_load[i]:.0%} of stall "
                f"reaches its {self.limit:g} °C limit after {thermal.format_duration(self.climb_s[i])} "
                f"(ambient {self.ambient:g} °C): at most {self.reach:.2f} m")

    def summary(self) -> str:
        """'can hold 3 min 37 s at 3 m (joint 3 pitch), climb 1.8 m and back down before the limit'."""
        where = f"at {self.height:g} m" if self.height > 0 else "on the pole"
        reach = "any height" if not math.isfinite(self.reach) else f"{self.reach:.2f} m"
        text = (f"can hold {thermal.format_duration(self.hold_time)} {where} "
                f"({self.robot.servo_labels[self.hold_servo]}), climb {reach} and back down before the "
                f"{self.limit:g} °C limit ({self.robot.servo_labels[self.climb_servo]})")
        if self.speed > 0 and self.limit_time < self.height / self.speed:
            text += (f"; the limit comes {self.speed * self.limit_time:.2f} m up, climbing, "
                     f"{thermal.format_duration(self.limit_time)} in")
        if self.regulated:
            text += f" (the squeeze loop's grip, {self.squeeze * 1e3:.1f} mm in the model)"
        if self.lowered is not None:
            low = self.lowered
            text += (f"; with the squeeze lowered to {low.squeeze * 1e3:.1f} mm, {thermal.format_duration(low.hold_time)}"
                     f" and {low.reach:.2f} m")
        return text


def servo_loads(robot: Robot, analysis: grip.GripAnalysis) -> np.ndarray:
    """(n_servos,) share of stall each servo holds on the pole, table order: each joint its
    axis' gravity torque plus its share of the squeeze (squeeze_profile), each wheel the
    most loaded wheel's torque."""
    profile = grip.squeeze_profile(robot.links - 1)
    share = profile / max(float(np.max(profile)), 1e-12)
    squeeze = np.maximum(analysis.joint_torque - analysis.gravity_torque, 0.0)
    joints = analysis.gravity_torque[None, :] + share[:, None] * squeeze[None, :]
    return np.concatenate([joints.ravel() / analysis.stall_torque,
                           np.full(robot.links, analysis.wheel_torque / analysis.wheel_stall_torque)])


# Grip margin a lowered squeeze keeps: the recommendation's own target (friction and give are
# never known exactly). At 1.0 the twin's coil slid down the pole (0.075 m in 2 s).
GRIP_NEED = GRIP_TARGET
RELAX_STEP = 0.25e-3  # m: a squeeze within this of the need is not worth moving the joints for


def needed_squeeze(robot: Robot, radius: float, analysis: grip.GripAnalysis, margin: float = GRIP_NEED) -> float:
    """m: the squeeze whose grip margin is `margin`, no more (regulated_grip.squeeze_for)."""
    return regulated_grip.squeeze_for(robot, radius, analysis, margin * analysis.normal_required)


def endurance(robot: Robot, analysis: grip.GripAnalysis, speed: float, height: float, *,
              ambient: float = thermal.DEFAULT_AMBIENT_C, limit: float = thermal.DEFAULT_TEMP_LIMIT_C,
              supply_v: float = thermal.FULL_PACK_V, radius: float | None = None,
              loop: bool = False) -> Endurance:
    """The endurance of the grip `analysis` climbing `height` m at `speed` m/s (model/thermal.py).
    With the coil's `radius` (m): `loop`, the squeeze loop regulates the grip (the climb's
    default), so the joints hold the torques of the grip at its target force
    (regulated_grip.regulated), whatever the planned squeeze; open loop, also with the squeeze
    lowered to the grip's need (`lowered`)."""
    if loop:
        if radius is None:
            raise ValueError("endurance(loop=True) needs the coil's radius")
        analysis = regulated_grip.regulated(robot, radius, analysis)
        return replace(_endurance(robot, analysis, speed, height, ambient, limit, supply_v), regulated=True)
    e = _endurance(robot, analysis, speed, height, ambient, limit, supply_v)
    if radius is None:
        return e
    need = needed_squeeze(robot, radius, analysis)
    if analysis.squeeze - need < RELAX_STEP:
        return e
    low = grip.analyse(robot, analysis.pitch, radius, grip.Surface(analysis.mu), need, analysis.stiffness,
                       analysis.mass, grip.squeeze_profile(robot.links - 1))
    return replace(e, lowered=_endurance(robot, low, speed, height, ambient, limit, supply_v))


def _endurance(robot: Robot, analysis: grip.GripAnalysis, speed: float, height: float, ambient: float,
               limit: float, supply_v: float) -> Endurance:
    model = thermal.TwoNode()
    hold = servo_loads(robot, analysis)
    wheel_speed = abs(speed) / (robot.wheel_radius * math.sin(analysis.pitch))  # rad/s (model/velocity.py)
    omega = np.concatenate([np.zeros(robot.n_joint_servos), np.full(robot.links, wheel_speed)])
    climb = hold.copy()
    out = climb * np.concatenate([np.full(robot.n_joint_servos, analysis.stall_torque),
                                  np.full(robot.links, analysis.wheel_stall_torque)]) * omega
    p_c = thermal.case_power(supply_v)
    at = np.full(robot.n_servos, float(ambient))
    p_hold, p_climb = thermal.winding_power(hold), thermal.winding_power(climb)
    hold_s = model.time_to(at, at, p_hold, p_c, ambient, limit)
    climb_s = model.time_to(at, at, p_climb, p_c, ambient, limit)
    t_up = height / speed if speed > 0 else 0.0
    w, c = model.advance(at, at, p_climb, p_c, ambient, t_up)
    hold_after = model.time_to(w, c, p_hold, p_c, ambient, limit)
    current = float(np.sum(thermal.bus_current(climb, out, supply_v)))
    return Endurance(robot=robot, ambient=ambient, limit=limit, height=height, speed=speed, hold_load=hold,
                     climb_load=climb, hold_s=hold_s, climb_s=climb_s, hold_after_climb_s=hold_after,
                     charge_ah=current * 2.0 * t_up / 3600.0, supply_v=supply_v, squeeze=analysis.squeeze)
