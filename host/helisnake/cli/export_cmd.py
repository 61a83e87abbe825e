"""`helisnake export urdf|mjcf --robot FILE.toml -o FILE`: the robot for other tools.

Both are written from export/bodies.py's body tree: urdf as it stands, mjcf as the twin's
own model (sim/physics/mjcf.py, the one sim://?plant=physics simulates). tests/export
checks with independent readers that both give the same link frames, wheels and masses."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from helisnake.cli.outputs import make_parent
from helisnake.cli.plan_cmd import MAX_LINKS, finite_float, links_arg, robot_from_args
from helisnake.errors import ConfigError

FORMATS = ("urdf", "mjcf")


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "export", help="write the robot description as URDF or MJCF",
        description="Write the robot description for other tools. urdf: every link as a box with "
                    "its mass and inertia, each joint as three revolute joints in the paper's "
                    "x'z'y' order (roll, pitch, yaw) with the robot file's limits, the wheels as "
                    "continuous joints. Joint angles are the model's (servo calibration is not "
                    "geometry). mjcf: the MuJoCo model of the twin (sim://?plant=physics), without a pole.")
    p.add_argument("format", choices=FORMATS, help="output format")
    p.add_argument("-o", "--output", required=True, metavar="FILE", help="file to write")
    p.add_argument("--robot", metavar="FILE.toml", help="robot description (default: the paper's robot)")
    p.add_argument("--links", type=links_arg, metavar="N",
                   help=f"number of links, 2..{MAX_LINKS} (default: the robot's)")
    p.add_argument("--link-length", type=finite_float, metavar="M",
                   help="joint-to-joint link length in metres (default: the robot's)")
    p.add_argument("--wheel-radius", type=finite_float, metavar="M",
                   help="wheel radius in metres (default: the robot's)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    robot = robot_from_args(args)
    start = time.perf_counter()
    if args.format == "urdf":
        from helisnake.export.urdf import robot_urdf

        text = robot_urdf(robot)
    else:
        from helisnake.sim.physics.mjcf import robot_mjcf

        text = robot_mjcf(robot)
    elapsed = time.perf_counter() - start
    out = Path(args.output)
    make_parent("-o", out)
    try:
        out.write_text(text)
    except OSError as e:
        raise ConfigError(f"cannot write {out}: {e.strerror or e}") from None
    print(f"wrote {out} ({args.format}, {robot.links} links, {len(text)} bytes, "
          f"built in {elapsed * 1e3:.1f} ms)")
    return 0
