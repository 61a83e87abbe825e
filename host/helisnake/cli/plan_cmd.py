"""`helisnake plan`: the helix, joint angles, servo goals and wheel drive for a pole."""

from __future__ import annotations

import argparse
import json
import math
from typing import Any

from helisnake.controller.options import option
from helisnake.errors import ConfigError
from helisnake.model.grip import CARPET_MU, FRICTION_USE, MU_MAX, Surface
from helisnake.model.helix import MODELS
from helisnake.model.thermal import format_duration
from helisnake.planner import MIN_TURNS, Endurance, GripPlan, Plan, endurance, plan, plan_grip
from helisnake.protocol import spec
from helisnake.model.robot import AXES, Robot, default_robot, load_robot
from helisnake.servo.dxl import SLOPE_LEVELS, slope_stiffness
from helisnake.servo.mapping import encode_wheel_speed

# the paper's climb: the climb options' defaults (controller/options.py), in the CLI's units
from helisnake.sim.physics.pole import PAPER_POLE_DIAMETER  # noqa: E402 - m, the paper's pole
PAPER_PITCH_DEG = option("pitch").default
PAPER_CLIMB_M_PER_MIN = option("speed").default


def finite_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: '{text}'") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"not a finite number: '{text}'")
    return value


# The default wiring numbers joint j's servos 3j-2..3j and the wheels after them
# (robot.default_robot): 63 links are the most whose ids all stay below 253.
MAX_LINKS = 63


def links_arg(text: str) -> int:
    """--links: an integer count the bus's id space can number (checked before any
    robot is built, so a huge count is refused at once instead of hanging)."""
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid int value: '{text}'") from None
    if not 2 <= n <= MAX_LINKS:
        raise argparse.ArgumentTypeError(
            f"{n}: need at least 2 links and at most {MAX_LINKS} (the default wiring gives each "
            f"link 4 servo ids, all below 253)")
    return n


def add_helix_arguments(p: argparse.ArgumentParser) -> None:
    """The options that choose a robot and a helix; shared with `plot`."""
    g = p.add_argument_group("helix")
    g.add_argument("--radius", type=finite_float, metavar="M",
                   help="helix radius R at the link centre-line, in metres "
                        "(with --pole-diameter too, the wheel offset is R minus the pole radius)")
    g.add_argument("--pole-diameter", type=finite_float, metavar="M",
                   help=f"pole diameter in metres (default {PAPER_POLE_DIAMETER} when no --radius: "
                        "the paper's pole)")
    g.add_argument("--wheel-offset", type=finite_float, metavar="M",
                   help="R minus the pole radius, in metres (default: the robot's, 0.055 for the "
                        "paper's robot)")
    g.add_argument("--pitch", type=finite_float, default=PAPER_PITCH_DEG, metavar="DEG",
                   help=f"pitch angle φ, each link's elevation above the horizontal, in degrees, "
                        f"0 < φ < 90 (default {PAPER_PITCH_DEG:g})")
    g.add_argument("--model", choices=MODELS, default="tangent",
                   help="discretisation: tangent puts link midpoints on radius R (default); chord "
                        "puts the joints there")
    r = p.add_argument_group("robot")
    r.add_argument("--robot", metavar="FILE.toml",
                   help="robot description (default: the paper's 7-link robot; see "
                        "helisnake/data/paper_robot.toml)")
    r.add_argument("--links", type=links_arg, metavar="N",
                   help=f"number of links, 2..{MAX_LINKS} (default: the robot's, 7)")
    r.add_argument("--link-length", type=finite_float, metavar="M",
                   help="joint-to-joint link length in metres (default: the robot's, 0.19)")
    r.add_argument("--wheel-radius", type=finite_float, metavar="M",
                   help="wheel radius in metres (default: the robot's, 0.05)")
    # the quantity climb's --speed sets, under the same name (--climb-speed: its former name here)
    p.add_argument("--speed", "--climb-speed", dest="climb_speed", type=finite_float,
                   default=PAPER_CLIMB_M_PER_MIN, metavar="M_PER_MIN",
                   help=f"climb speed along the pole in m/min, as climb's --speed; negative descends "
                        f"(default {PAPER_CLIMB_M_PER_MIN:g})")


def add_grip_arguments(p: argparse.ArgumentParser, squeeze_help: str) -> None:
    """The options of the grip analysis; shared with `climb`."""
    g = p.add_argument_group("grip")
    g.add_argument("--mu", type=finite_float, default=CARPET_MU, metavar="M",
                   help=f"friction coefficient between wheels and pole (default {CARPET_MU:g}: the "
                        f"paper's carpeted pole)")
    g.add_argument("--squeeze", type=finite_float, metavar="M", help=squeeze_help)
    g.add_argument("--compliance-slope", type=int, choices=SLOPE_LEVELS, metavar="N",
                   help="DX-117 compliance slope (registers 28/29), one of "
                        f"{', '.join(map(str, SLOPE_LEVELS))}; smaller is stiffer (default: recommended)")
    g.add_argument("--mass", type=finite_float, metavar="KG",
                   help="robot mass the coil carries (default: the robot's, links × link mass)")
    g.add_argument("--taper", type=finite_float, default=0.0, metavar="M_PER_M",
                   help="change of the pole's diameter per metre of height, negative when it narrows "
                        "upwards (default 0); the grip is judged at both ends of the climb")


def grip_from_args(args: argparse.Namespace, p: Plan) -> GripPlan:
    """The grip analysis for the plan; the squeeze and slope are recommended unless given."""
    if not 0 < args.mu <= MU_MAX:
        raise ConfigError(f"--mu {args.mu:g} must be > 0 and <= {MU_MAX:g} (rubber on dry concrete is "
                          f"about 1)")
    if args.squeeze is not None:
        option("squeeze").check(option("squeeze").from_cli(args.squeeze), cli=True)
    if args.mass is not None and not args.mass > 0:
        raise ConfigError(f"--mass {args.mass:g} kg must be > 0")
    return plan_grip(p.robot, p.helix, Surface(args.mu), squeeze=args.squeeze,
                     slope=args.compliance_slope, mass=args.mass, taper=args.taper, height=args.height)


def robot_from_args(args: argparse.Namespace) -> Robot:
    robot = load_robot(args.robot) if args.robot is not None else default_robot()
    changes = {k: v for k, v in (("links", args.links), ("link_length", args.link_length),
                                 ("wheel_radius", args.wheel_radius)) if v is not None}
    return robot.with_overrides(**changes)


def plan_from_args(args: argparse.Namespace, min_turns: float = MIN_TURNS) -> tuple[Plan, dict[str, Any]]:
    """The plan, and the inputs it was made from as the user gave them (SI lengths).
    `plot` passes min_turns=0 so that a coil too short to grip is drawn, with a warning."""
    pole = args.pole_diameter
    if pole is None and args.radius is None:
        pole = PAPER_POLE_DIAMETER
    robot = robot_from_args(args)
    result = plan(
        robot,
        math.radians(args.pitch),
        radius=args.radius,
        pole_diameter=pole,
        wheel_offset=args.wheel_offset,
        climb_speed=args.climb_speed / 60.0,
        model=args.model,
        min_turns=min_turns,
    )
    inputs = {
        "radius_m": args.radius,
        "pole_diameter_m": pole,
        "wheel_offset_m": args.wheel_offset,
        "pitch_deg": args.pitch,
        "links": robot.links,
        "link_length_m": robot.link_length,
        "wheel_radius_m": robot.wheel_radius,
        "climb_speed_m_per_min": args.climb_speed,
        "model": args.model,
        "robot": args.robot,
    }
    return result, inputs


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "plan",
        help="plan the helix: joint angles, servo goals, wheel speed",
        description="Plan the helical coil for a pole: link frames, joint angles (x'z'y' Euler, "
        "eq. 15-17), DX-117 goal positions, and the wheel and coil speeds for a climb speed. "
        "Defaults reproduce the paper's experiment: 0.145 m pole, 15°, 1 m/min.",
    )
    add_helix_arguments(p)
    add_grip_arguments(p, "squeeze in metres: grip with the helix radius this much below the pole's "
                          "(default: recommended)")
    p.add_argument("--height", type=finite_float, default=0.0, metavar="M",
                   help="height the climb will rise, in metres: with --taper, where the grip is judged "
                        "(default 0)")
    add_ambient_argument(p)
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.set_defaults(func=run)


def add_ambient_argument(p: argparse.ArgumentParser) -> None:
    o = option("ambient")
    p.add_argument(o.flag, type=finite_float, default=o.default, metavar=o.metavar, help=o.cli_help())


def endurance_from_args(args: argparse.Namespace, robot: Robot, g: GripPlan, speed: float,
                        radius: float) -> Endurance:
    """How long the servos last holding and climbing `args.height` at `speed` m/s on a coil of
    `radius` m (ambient checked): with the squeeze loop's grip (the climb's default; `plan`
    has no open loop), or open loop as gripped and with the squeeze lowered."""
    o = option("ambient")
    o.check(o.from_cli(args.ambient), cli=True)
    return endurance(robot, g.strained, abs(speed), args.height, ambient=o.from_cli(args.ambient), radius=radius,
                     loop=getattr(args, "grip_loop", True))


def run(args: argparse.Namespace) -> int:
    """Print the plan and its grip analysis; a plan that cannot hold is refused (exit 1)
    after the analysis is printed, so the numbers behind the refusal are there to read."""
    high = option("height").range.high
    if not 0.0 <= args.height <= high:
        raise ConfigError(f"--height {args.height:g} m must be >= 0 and <= {high:g}")
    result, inputs = plan_from_args(args)
    g = grip_from_args(args, result)
    e = endurance_from_args(args, result.robot, g, args.climb_speed / 60.0, result.helix.radius)
    inputs.update(mu=args.mu, mass_kg=args.mass, squeeze_m=args.squeeze,
                  compliance_slope=args.compliance_slope, taper=args.taper, height_m=args.height,
                  ambient_c=args.ambient)
    if args.json:
        print(json.dumps({**to_json(result, inputs), "grip": grip_json(g), "endurance": endurance_json(e)},
                         indent=1))
    else:
        print(format_table(result) + "\n\n" + format_grip(g) + "\n\n" + format_endurance(e))
    g.check()
    if e.refusal() is not None:
        raise ConfigError(f"--height {args.height:g}: {e.refusal()}")
    return 0


def _seconds(t: float) -> float | None:
    """JSON has no infinity: a servo that settles below its limit has no time (null)."""
    return float(t) if math.isfinite(t) else None


def endurance_json(e: Endurance) -> dict[str, Any]:
    labels = e.robot.servo_labels
    return {
        "ambient_c": e.ambient,
        "temp_limit_c": e.limit,
        "summary": e.summary(),
        "hold_s": _seconds(e.hold_time),
        "hold_servo": labels[e.hold_servo],
        "climb_s": _seconds(e.climb_time),
        "climb_servo": labels[e.climb_servo],
        "reach_m": _seconds(e.reach),
        "limit_s": _seconds(e.limit_time),
        "squeeze_loop": e.regulated,
        "lowered_squeeze_m": None if e.lowered is None else e.lowered.squeeze,
        "lowered_hold_s": None if e.lowered is None else _seconds(e.lowered.hold_time),
        "lowered_reach_m": None if e.lowered is None else _seconds(e.lowered.reach),
        "charge_mah": e.charge_ah * 1e3,
        "refusal": e.refusal(),
        "servos": [{"servo": labels[i], "id": e.robot.servo_ids[i], "hold_load": float(e.hold_load[i]),
                    "hold_s": _seconds(e.hold_s[i]), "climb_s": _seconds(e.climb_s[i]),
                    "hold_after_climb_s": _seconds(e.hold_after_climb_s[i])}
                   for i in range(e.robot.n_servos)],
    }


def format_endurance(e: Endurance) -> str:
    hot = e.hold_servo
    lines = [
        f"endurance (ambient {e.ambient:g} °C, servos' limit {e.limit:g} °C on their case sensor)",
        f"  {e.summary()}",
        f"  hottest servo       {e.robot.servo_name(hot)} at {e.hold_load[hot]:.0%} of stall: "
        f"{format_duration(e.hold_s[hot])} from cold",
        f"  charge              {e.charge_ah * 1e3:.0f} mA·h to climb {e.height:g} m and back down",
    ]
    reason = e.refusal()
    if reason is not None:
        lines.append(f"  verdict             refused: {reason}")
    return "\n".join(lines)


def grip_json(g: GripPlan) -> dict[str, Any]:
    a, t = g.analysis, g.strained  # the weakest grip, the hardest-working joints
    return {
        "mu": a.mu,
        "mass_kg": a.mass,
        "weight_n": a.weight,
        "squeeze_m": g.squeeze,
        "compliance_slope": g.slope,
        "stiffness_nm_per_rad": a.stiffness,
        "recommended": g.recommended,
        "normal_required_n": a.normal_required,
        "normal_available_n": a.normal_available,
        "normal_max_n": g.normal_max,
        "grip_margin": a.grip_margin,
        "joint_torque_nm": dict(zip(AXES, t.joint_torque.tolist(), strict=True)),
        "joint_stall_margin": t.joint_stall_margin,
        "joint_continuous_margin": t.joint_continuous_margin,
        "wheel_torque_nm": a.wheel_torque,
        "wheel_stall_margin": a.wheel_stall_margin,
        "wheel_continuous_margin": a.wheel_continuous_margin,
        "deforming_threshold_deg": dict(zip(AXES, map(math.degrees, a.deforming_threshold), strict=True)),
        "holds": g.refusal() is None,
        "refusal": g.refusal(),
    }


def format_grip(g: GripPlan) -> str:
    a, t = g.analysis, g.strained  # the weakest grip, the hardest-working joints
    how = "recommended" if g.recommended else "as given"
    cont = a.stall_torque * 0.2
    lines = [
        f"grip (μ {a.mu:g}, {a.mass:.2f} kg, {how})",
        f"  squeeze             {g.squeeze * 1e3:.1f} mm, compliance slope {g.slope}"
        f" (≈ {slope_stiffness(g.slope):.0f} N·m/rad)",
        f"  normal force        needs {a.normal_required:.1f} N (W / {FRICTION_USE:g} μ), squeeze gives "
        f"{a.normal_available:.1f} N: margin {a.grip_margin:.2f}",
        f"  most within stall   {g.normal_max:.1f} N",
        f"  holding torque      roll {t.joint_torque[0]:.2f}, pitch {t.joint_torque[1]:.2f}, "
        f"yaw {t.joint_torque[2]:.2f} N·m: margin {t.joint_stall_margin:.2f} against "
        f"{t.stall_torque:g} N·m stall, {t.joint_continuous_margin:.2f} against {cont:.2f} continuous",
        f"  wheel torque        {a.wheel_torque:.3f} N·m per servo: margin {a.wheel_stall_margin:.1f} "
        f"against stall, {a.wheel_continuous_margin:.1f} against continuous",
        f"  deforming beyond    roll {math.degrees(a.deforming_threshold[0]):.2f}°, pitch "
        f"{math.degrees(a.deforming_threshold[1]):.2f}°, yaw {math.degrees(a.deforming_threshold[2]):.2f}°"
        f" of joint error",
    ]
    reason = g.refusal()
    lines.append(f"  verdict             {'holds' if reason is None else 'refused: ' + reason}")
    return "\n".join(lines)


def to_json(p: Plan, inputs: dict[str, Any]) -> dict[str, Any]:
    """The shape issue 2 fixes (inputs, helix, links, joints, wheels, constraint), plus extras."""
    h, v = p.helix, p.velocity
    deg = math.degrees
    return {
        "inputs": inputs,
        "helix": {
            "radius_m": h.radius,
            "pitch_deg": deg(h.pitch),
            "link_angle_deg": deg(h.link_angle),
            "joint_radius_m": h.joint_radius,
            "midpoint_pitch_deg": deg(h.midpoint_pitch),
            "pitch_distance_m": h.pitch_distance,
            "turns": h.turns,
            "pole_radius_m": h.pole_radius,
            "midpoint_radius_m": h.midpoint_radius,
            "wheel_offset_m": h.wheel_offset,
            "model": h.model,
        },
        "links": [
            {"index": i + 1, "midpoint_m": m.tolist(), "rotation": r.tolist()}
            for i, (m, r) in enumerate(zip(p.frames.midpoints, p.frames.rotations, strict=True))
        ],
        "joints": [
            {
                "index": j + 1,
                **{f"{axis}_deg": deg(a) for axis, a in zip(AXES, angles, strict=True)},
                "servo_ids": ids.tolist(),
                "goal_positions": goals.tolist(),
            }
            for j, (angles, ids, goals) in enumerate(
                zip(p.joint_angles, p.robot.joint_ids, p.goal_positions, strict=True)
            )
        ],
        "wheels": {
            "climb_speed_m_per_min": v.climb_speed * 60.0,
            "wheel_rad_s": v.wheel_speed,
            "wheel_rpm": v.wheel_rpm,
            "coil_rad_s": v.coil_rate,
            # The one-dimensional input as RX-28 wheel-mode Moving Speed, for a wheel
            # mounted with sign +1; "commands" applies each wheel's own sign.
            "command": nominal_wheel_command(p),
            "servo_ids": p.robot.wheel_ids.tolist(),
            "commands": p.wheel_commands.tolist(),
        },
        "constraint": {
            "heading_spread_deg": deg(p.heading_spread),
            "slip_residual": p.screw.residual,
            "slip_residual_unit": "m/s RMS over wheels",
            "headings_deg": [deg(x) for x in p.headings],
            "screw_omega_z_rad_s": p.screw.omega_z,
            "screw_v_z_m_s": p.screw.v_z,
        },
    }


def nominal_wheel_command(p: Plan) -> int:
    """The climb input as the command of a wheel mounted with sign +1."""
    return int(encode_wheel_speed(p.velocity.wheel_speed, p.robot.wheel_units_per_rpm))


def format_table(p: Plan) -> str:
    h, v, deg = p.helix, p.velocity, math.degrees
    lines = [
        f"helix ({h.model} model, robot: {p.robot.source})",
        f"  radius R            {h.radius:.4f} m  (pole radius {h.pole_radius:.4f} m"
        f" + wheel offset {h.wheel_offset:.4f} m)",
        f"  pitch φ             {deg(h.pitch):.3f}°",
        f"  links               {h.links} × {h.link_length:.4f} m",
        f"  link angle Δθ       {deg(h.link_angle):.3f}°",
        f"  joint radius        {h.joint_radius:.4f} m",
        f"  midpoint radius     {h.midpoint_radius:.4f} m",
        f"  midpoint pitch      {deg(h.midpoint_pitch):.3f}°",
        f"  pitch distance      {h.pitch_distance:.4f} m per turn",
        f"  turns               {h.turns:.3f}",
    ]
    n_j = p.robot.n_joint_servos
    if n_j > spec.MAX_JOINTS or p.robot.links > spec.MAX_WHEELS:
        lines.append(f"  note: the bridge drives at most {spec.MAX_JOINTS} joint and {spec.MAX_WHEELS} wheel "
                     f"servos; `climb` refuses this robot ({n_j} and {p.robot.links})")
    lines += ["", "joint   roll°     pitch°    yaw°     servo ids      goal positions"]
    for j, (a, ids, g) in enumerate(zip(p.joint_angles, p.robot.joint_ids, p.goal_positions,
                                        strict=True)):
        a = [deg(x) for x in a]
        lines.append(f"{j + 1:5d} {a[0]:8.3f}  {a[1]:8.3f}  {a[2]:8.3f}   "
                     f"{ids[0]:3d} {ids[1]:3d} {ids[2]:3d}    {g[0]:4d} {g[1]:4d} {g[2]:4d}")
    lines += [
        "",
        "wheels",
        f"  climb speed         {v.climb_speed * 60.0:.3f} m/min",
        f"  wheel speed ω_w     {v.wheel_speed:.4f} rad/s ({v.wheel_rpm:.3f} rpm)",
        f"  coil rate ω_z       {v.coil_rate:.4f} rad/s",
        f"  RX-28 command       {nominal_wheel_command(p)}"
        f"  (ids {p.robot.wheel_ids.min()}-{p.robot.wheel_ids.max()})",
        "",
        "constraint",
        f"  heading spread      {deg(p.heading_spread):.3g}°",
        f"  slip residual       {p.screw.residual:.3g} m/s",
    ]
    return "\n".join(lines)
