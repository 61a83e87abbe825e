"""`helisnake climb` (wrap the pole, climb to a height, hold) and `helisnake descend`
(down from the coil a hold left, then optionally unwrap), on the bridge --port names.

Exit status 0 only when the target height was reached and the robot was left
in hold; a fault ends in hold with exit status 1 and one line on stderr saying why.
Every way out goes through the climber's HOLD: signals and failed outputs are
reported to it (`_Stopper`), never raised at a random point of a frame write.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sys
import threading
import time
from pathlib import Path
from collections.abc import Callable
from contextlib import ExitStack
from dataclasses import dataclass, field
from typing import IO, TYPE_CHECKING, Any, TypeVar

from helisnake.cli.outputs import make_parent
from helisnake.cli.plan_cmd import add_grip_arguments, finite_float
from helisnake.cli.port_arg import add_port_argument, announce, port_of
from helisnake.controller.health import Fault, FaultKind, HealthLimits
from helisnake.controller.options import CHOICES, OPTIONS, Option, option, wrap_speed_range
from helisnake.controller.phases import PhaseName
from helisnake.controller.recorder import Recorder, height_line
from helisnake.errors import ConfigError, HelisnakeError, ServoRangeError
from helisnake.model.robot import Robot
from helisnake.planner import plan
from helisnake.protocol import spec
from helisnake.sim.capture import describe_bus_packet, describe_host_frame

if TYPE_CHECKING:
    from helisnake.controller.climber import ClimbPlan, ClimbResult
    from helisnake.controller.recorder import PlantView
    from helisnake.link import BridgeClient
    from helisnake.link.clock import Clock
    from helisnake.planner import GripPlan
    from helisnake.record.live import LiveView
    from helisnake.record.mcap_writer import McapRecorder
    from helisnake.sim.port import SimulatedPort


def register(subparsers: argparse._SubParsersAction) -> None:
    _register_climb(subparsers)
    _register_descend(subparsers)


def _register_descend(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "descend", help="get a robot down from where it holds on the pole (after a fault)",
        description="From the coil a climb left the robot in (a fault's hold, or the top): check the "
                    "joints are in that coil, drive down the given height, hold; with --unwrap, "
                    "then unwrap (only at the foot of the pole: unwrapping lets go of it). Every "
                    "way out ends in hold, as in climb.")
    _common_arguments(p, height_help="how far to go down")
    p.add_argument("--unwrap", dest="descend", action="store_true",
                   help="at the bottom, unwrap (release the grip, then straighten) and hold")
    p.set_defaults(func=run, mode="descend")
    # the climb's grip: the same analysis, so the same recommendation unless given
    add_grip_arguments(p, option("squeeze").cli_help("the grip the climb used",
                                                     default="the grip analysis' recommendation, as climb"))
    _add_grip_loop(p)


def _register_climb(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "climb", help="wrap the pole, climb to a height and hold",
        description="Run the climb: plan it and open every output (refused in one line when the "
                    "robot cannot follow it), connect, check every servo, wrap into the helix, "
                    "optionally grip, climb at the given speed to the given height, hold. Any servo "
                    "error, timeout, overload, link loss, output that can no longer be written, "
                    "Ctrl-C, SIGTERM or SIGHUP ends in hold (wheels 0, joints holding); torque is "
                    "never switched off. See docs/bring-up.md for a first climb on a real pole.")
    _common_arguments(p, height_help=option("height").help)
    add_grip_arguments(p, option("squeeze").cli_help(default="the grip analysis' recommendation"))
    _add_grip_loop(p)
    p.add_argument("--descend", action="store_true",
                   help="after holding at the top, descend to the start and unwrap")
    p.set_defaults(func=run, mode="climb")


# the options table's entries every climb and descend takes (squeeze: each its own way)
COMMON_OPTIONS = tuple(o for o in OPTIONS if o.name != "squeeze")


def _add_option(p: argparse.ArgumentParser, o: Option, text: str | None = None,
                default: float | None = None) -> None:
    """One table option as an argument, in the CLI's unit (`dest` is the field's name)."""
    if o.type is not float:
        raise TypeError(f"{o.name}: only float options are parsed")  # a new type needs its parser here
    p.add_argument(o.flag, dest=o.name, type=_number_or(o.word) if o.word else finite_float,
                   metavar=o.metavar + (f"|{o.word}" if o.word else ""),
                   default=o.default if default is None else default, required=o.required,
                   help=o.cli_help(text, None if default is None else f"{default:g}").replace("%", "%%"))


def _number_or(word: str) -> Callable[[str], float | str]:
    """An option's parser that takes a number or its word ("auto")."""
    def number(text: str) -> float | str:
        return text if text == word else finite_float(text)
    return number


def _common_arguments(p: argparse.ArgumentParser, height_help: str) -> None:
    add_port_argument(p)
    for o in COMMON_OPTIONS:
        _add_option(p, o, height_help if o.name == "height" else None)
    for c in CHOICES:
        p.add_argument(c.flag, dest=c.name, choices=c.choices, default=c.default,
                       help=f"{c.help} (default {c.default})")
    p.add_argument("--robot", metavar="FILE.toml", help="robot description (default: the paper's robot)")
    p.add_argument("--log", metavar="FILE.csv", help="write telemetry and plant state, one row per cycle")
    p.add_argument("--capture", metavar="FILE",
                   help="write every host frame (and in simulation every bus packet) with timestamps")
    p.add_argument("--summary-json", metavar="FILE", help="write the climb summary as JSON")
    p.add_argument("--record", metavar="FILE.mcap",
                   help="record the climb as ROS 2 MCAP (joint states, transforms, pole, phase, faults, "
                        "summary; in simulation the plant's ground truth) for Foxglove or `ros2 bag`")
    p.add_argument("--foxglove", type=int, nargs="?", const=8765, metavar="PORT",  # Foxglove's default
                   help="serve the same topics live over the Foxglove WebSocket protocol on PORT "
                        "(default 8765; 0 picks a free one); lossy, never slows the control loop")
    p.add_argument("--foxglove-host", default="127.0.0.1", metavar="ADDR",
                   help="address the live view listens on (default 127.0.0.1, this machine only)")
    p.add_argument("--host-baud", type=int, default=spec.HOST_BAUD_DEFAULT, metavar="BPS",
                   help=f"host link rate to the bridge, bit/s (default {spec.HOST_BAUD_DEFAULT}, "
                        f"the firmware's default build)")


def _add_grip_loop(p: argparse.ArgumentParser) -> None:
    p.add_argument("--open-loop-grip", dest="grip_loop", action="store_false",
                   help="hold the commanded squeeze instead of regulating it on the force the servos "
                        "report (the closed-loop squeeze, controller/squeeze.py, is the default)")


def _check_args(args: argparse.Namespace) -> None:
    """Every table option within its range (the same check ClimbPlan makes, said as a flag)."""
    if not 0 < args.host_baud <= 4_000_000:
        raise ConfigError(f"--host-baud {args.host_baud} bit/s must be > 0 and <= 4000000")
    speed = option("speed")
    args.auto_speed = args.speed == speed.word
    if args.auto_speed:
        if args.mode != "climb":
            raise ConfigError(f"--speed {speed.word} chooses a climb's speed: a descent takes a number (m/min)")
        args.speed = speed.default  # the way down, and the plan's checks, at the default
    for o in OPTIONS:
        value = getattr(args, o.name)
        if value is not None and not o.robot_range:  # --squeeze: None asks for the recommendation
            o.check(o.from_cli(value), cli=True)


def _check_plan(args: argparse.Namespace, robot: Robot) -> None:
    """Everything the climb will command, planned before anything moves: the coil, the
    grip's tighter coil, the wheel speed, the joint speed and the bridge's servo table.
    A plan the robot cannot follow is refused here in one line, not mid-wrap."""
    if robot.n_joint_servos > spec.MAX_JOINTS or robot.links > spec.MAX_WHEELS:
        raise ConfigError(f"{robot.source}: {robot.links} links need {robot.n_joint_servos} joint and "
                          f"{robot.links} wheel servos; the bridge drives at most {spec.MAX_JOINTS} "
                          f"and {spec.MAX_WHEELS}")
    wrap = option("wrap_speed")
    wrap.check(wrap.from_cli(args.wrap_speed), cli=True,
               within=wrap_speed_range(robot.joint_max_speed, robot.joint_units_per_rpm))
    pitch = math.radians(args.pitch)
    try:
        coil = plan(robot, pitch, pole_diameter=args.pole_diameter, climb_speed=args.speed / 60.0)
    except ServoRangeError as e:  # the wheel command: the one value --speed sets
        raise ConfigError(f"--speed {args.speed:g} m/min: {e}") from None
    if args.squeeze:
        try:
            plan(robot, pitch, radius=coil.helix.radius - args.squeeze, pole_diameter=args.pole_diameter,
                 squeeze=args.squeeze)
        except HelisnakeError as e:
            raise ConfigError(f"--squeeze {args.squeeze:g} m (grip on a helix radius of "
                              f"{coil.helix.radius - args.squeeze:.4g} m): {e}") from None


class _Capture:
    """Capture file: one line per host frame or bus packet: time, direction, decoded, bytes.

    Called from inside the link's frame writes and reads (and from simavr's thread), so
    it never raises: a failed write stops the capture and sets `fault`, which the climb
    asks for every cycle and answers with HOLD."""

    def __init__(self, f: IO[str], name: str) -> None:
        self.f = f
        self.name = name
        self.fault: Fault | None = None
        # The link clock at the start of the run: host frames count from there. Bus packets
        # come timed by the simulated board, whose clock starts at its power-on (the open).
        self.t0 = 0.0
        f.write("# helisnake climb capture: time_s  tx|rx (host frame) or bus_tx|bus_rx (bus packet)"
                "  decoded  | bytes\n")
        f.flush()  # a full disk or a dead pipe shows here, before any motion

    def __call__(self, t: float, kind: str, data: bytes) -> None:
        if self.fault is not None:
            return
        if kind.startswith("bus_"):
            text = describe_bus_packet(data, status=kind == "bus_rx")
        else:
            text = describe_host_frame(data)
            t -= self.t0
        try:
            self.f.write(f"{t:.6f} {kind:<6} {text}  | {data.hex(' ')}\n")
        except (OSError, ValueError) as e:
            self.fault = output_fault("--capture", self.name, e)


def output_fault(option: str, name: str, e: Exception) -> Fault:
    why = e.strerror if isinstance(e, OSError) and e.strerror else str(e)
    return Fault(FaultKind.OUTPUT, f"cannot write {option} {name}: {why}")


def open_output(option: str, name: str, newline: str | None = None) -> IO[str]:
    """Open an output file for writing before any motion, or refuse it in one line."""
    if not name:
        raise ConfigError(f"{option}: empty file name")
    make_parent(option, name)
    try:
        return open(name, "w", newline=newline)  # noqa: SIM115 - closed by the caller's ExitStack
    except OSError as e:
        raise ConfigError(f"cannot write {option} {name}: {e.strerror or e}") from None


# Signals that would otherwise end the process with the robot mid-motion. Each is
# caught, and the climb ends in HOLD; a second one raises KeyboardInterrupt, which the
# climb also answers with HOLD, so a stuck run can still be broken.
STOP_SIGNALS = [getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP", "SIGQUIT", "SIGUSR1",
                                             "SIGUSR2", "SIGALRM", "SIGVTALRM", "SIGPROF", "SIGXCPU",
                                             "SIGPWR", "SIGBREAK") if hasattr(signal, n)]


GIL_SWITCH_S = 0.0005  # s, the interpreter's switch interval while observer threads run
CTRL_C_EXIT = 128 + signal.SIGINT  # the shell's status for a command Ctrl-C ended
STUCK_S = 2.0  # s after a first stop signal when a second one breaks the run


class _Stopper:
    """What the climb asks every cycle: a signal or a failed output means stop and hold."""

    def __init__(self, recorder: Recorder, capture: _Capture | None,
                 recording: McapRecorder | None) -> None:
        self.recorder = recorder
        self.capture = capture
        self.recording = recording
        self.signal: Fault | None = None
        self.signum: int | None = None  # the first stop signal
        self._first = 0.0
        self._old: dict[int, Any] = {}

    def __call__(self) -> Fault | None:
        return (self.signal or self.recorder.fault or (self.capture.fault if self.capture else None)
                or (self.recording.fault if self.recording else None))

    def _handle(self, signum: int, frame: object) -> None:
        if self.signal is not None:
            # A second signal breaks a run that is stuck, but not one that is busy sending
            # its HOLD (an impatient double Ctrl-C must not cut that short).
            if time.monotonic() - self._first >= STUCK_S:
                raise KeyboardInterrupt
            return
        self._first = time.monotonic()
        self.signum = signum
        name = signal.Signals(signum).name
        why = " (Ctrl-C)" if signum == signal.SIGINT else " (terminal closed)" if name == "SIGHUP" else ""
        self.signal = Fault(FaultKind.INTERRUPTED, f"stopped by {name}{why}")

    def __enter__(self) -> _Stopper:
        if threading.current_thread() is threading.main_thread():
            for sig in STOP_SIGNALS:
                try:
                    self._old[sig] = signal.signal(sig, self._handle)
                except (OSError, ValueError):  # not catchable on this platform
                    pass
        return self

    def __exit__(self, *exc: object) -> None:
        for sig, old in self._old.items():
            signal.signal(sig, old)


T = TypeVar("T")


def _close_quietly(f: IO[str]) -> None:
    """Close an output whose failure has already been reported (closing flushes again)."""
    try:
        f.close()
    except OSError:
        pass


def _early(option: str, name: str, make: Callable[..., T], stack: ExitStack | None = None,
           newline: str | None = None) -> T:
    """Open an output (when `stack` is given) and make what writes it, before any motion:
    a path that cannot be written, a full disk or a dead pipe is refused in one line."""
    try:
        if stack is None:
            return make()
        f = open_output(option, name, newline)
        stack.callback(_close_quietly, f)
        return make(f)
    except OSError as e:
        raise ConfigError(f"cannot write {option} {name}: {e.strerror or e}") from None


class _Summary:
    """--summary-json: opened before any motion with a placeholder, so a bad path is refused
    before the robot moves and a killed run leaves `"finished": false` behind."""

    def __init__(self, f: IO[str], name: str) -> None:
        self.f, self.name = f, name
        self._write({"finished": False}, first=True)

    def _write(self, data: dict[str, Any], first: bool = False) -> None:
        if not first and self.f.seekable():  # a pipe or a device takes the second write after the first
            self.f.seek(0)
            self.f.truncate()
        json.dump(data, self.f, indent=2)
        self.f.write("\n")
        self.f.flush()

    def write(self, summary: dict[str, Any]) -> None:
        self._write({"finished": True, **summary})


def _ros_observers(args: argparse.Namespace, stack: ExitStack, robot: Robot, plan: ClimbPlan,
                   link: BridgeClient, origin: float, sim: SimulatedPort | None,
                   hook: PlantView | None, felt: bool) -> tuple[McapRecorder | None, list[McapRecorder | LiveView]]:
    """The MCAP recorder and the live view, each opened before any motion so a bad path or a
    busy port is refused first: the recorder (None without --record, its `fault` is asked every
    cycle) and every observer. Each is closed with the summary; the stack closes it without
    one on an early error. `felt`: the plan's pole is provisional, drawn once measured
    (`_fill_outputs`). Their stamps start at the stamp of `origin`, the link clock's
    reading the run's cycle times count from (Unix time on a wall-clock port)."""
    from helisnake.link.clock import RealClock, stamp_origin
    from helisnake.record.live import LiveView
    from helisnake.record.mcap_writer import McapRecorder
    from helisnake.sim.truth_frames import plant_frames

    stamp0 = stamp_origin(link.clock, origin)

    def truth():
        with sim.lock:
            return hook.state, plant_frames(hook)

    if args.record or args.foxglove is not None:
        # Their writer threads share the interpreter with the control loop: hand it over
        # at least this often, so a cycle waking from its sleep does not wait up to the
        # default 5 ms for an encoder to let go (--record alone cost a third of 100 Hz).
        sys.setswitchinterval(GIL_SWITCH_S)
    out: list[McapRecorder | LiveView] = []
    rec = None
    simulated_time = not isinstance(link.clock, RealClock)  # then /clock carries it
    if args.record:
        make_parent("--record", args.record)
        rec = McapRecorder(args.record, robot, plan, link, stamp0, truth if hook else None, simulated_time, felt)
        stack.callback(rec.close)
        out.append(rec)
    if args.foxglove is not None:
        if not 0 <= args.foxglove <= 65535:
            raise ConfigError(f"--foxglove {args.foxglove}: a port is 0-65535")
        live = LiveView(args.foxglove, robot, plan, link, stamp0, truth if hook else None,
                        args.foxglove_host, simulated_time, felt)
        stack.callback(live.close)
        out.append(live)
        print(f"foxglove: live view on {live.url} (open it in Foxglove: Open connection)", flush=True)
    return rec, out


def _grip_line(grip: GripPlan) -> str:
    """The grip the climb applies, in one line (`helisnake plan --mu` prints the whole analysis)."""
    a, t = grip.analysis, grip.strained
    how = "recommended" if grip.recommended else "as given"
    return (f"grip: squeeze {grip.squeeze * 1e3:.1f} mm, compliance slope {grip.slope} ({how}); "
            f"grip margin {a.grip_margin:.2f}, joint torque margin {t.joint_stall_margin:.2f} against stall")


@dataclass
class _Job:
    """What one run is made of, job by job: the plan, then the outputs, then the link."""

    robot: Robot
    plan: ClimbPlan
    limits: HealthLimits
    grip: GripPlan | None
    summary_file: _Summary | None = None
    capture: _Capture | None = None
    recorder: Recorder | None = None
    recording: McapRecorder | None = None
    ros: list[McapRecorder | LiveView] = field(default_factory=list)
    hook: PlantView | None = None
    origin: float = 0.0  # the link clock's reading the run's times (and stamps) count from
    signum: int | None = None  # the signal that stopped the run
    given: float | None = None  # m, --pole-diameter as given (None: left to the feel)
    replan: Callable[[float], tuple[ClimbPlan, Any]] | None = None  # the climb on the pole felt
    measured: float = math.nan  # m, the pole the wrap felt
    felt: bool = False  # the plan is provisional until the wrap has measured the pole (`replan`)
    views: list[McapRecorder | LiveView] = field(default_factory=list)  # what draws the pole and coil
    clock: Clock | None = None  # the link's


def run(args: argparse.Namespace) -> int:
    port_of(args, args.mode)
    job = _plan(args)
    with ExitStack() as stack:
        _open_outputs(args, stack, job)
        link = _open_link(args, stack, job)
        result = _climb(args, link, job)
        if isinstance(result, int):
            return result
        return _summarise(args, job, result)


def _plan(args: argparse.Namespace, refuse: bool = True) -> _Job:
    """Parse and plan: every option in range, the robot, the grip, the ClimbPlan; nothing opened yet.
    refuse=False plans a grip the analysis refuses anyway (`helisnake sweep` asks the twin about it).
    With no --pole-diameter a climb plans what it can before the pole is felt (a pole the robot
    can coil at this pitch, the speed) and the rest once it is (`_Job.replan`)."""
    from helisnake.controller.pole_feel import pole_range
    from helisnake.model.robot import default_robot, load_robot

    _check_args(args)
    robot = load_robot(args.robot) if args.robot is not None else default_robot()
    given, squeeze = args.pole_diameter, args.squeeze
    if given is None:
        try:
            thinnest, thickest = pole_range(robot, math.radians(args.pitch))
        except HelisnakeError as e:
            raise ConfigError(f"--pitch {args.pitch:g}°: {e}") from None
        args.pole_diameter = thickest  # provisional: the pitch, speeds and rates are checked on it
        _check_plan(args, robot)
        plan, limits, _ = _plan_pole(args, robot, refuse, analyse=False)
        args.pole_diameter = None
        job = _Job(robot, plan, limits, None)
    else:
        job = _Job(robot, *_plan_pole(args, robot, refuse))

    def replan(diameter: float) -> tuple[ClimbPlan, Any]:
        """The climb planned again on the pole the wrap felt, said before the wheels turn."""
        print(f"pole measured: {diameter:.4f} m", flush=True)
        args.pole_diameter, args.squeeze = diameter, squeeze
        try:
            job.plan, job.limits, job.grip = _plan_pole(args, robot, refuse)
        finally:
            args.pole_diameter = given
        job.measured = diameter
        if job.grip is not None:
            print(_grip_line(job.grip), flush=True)
        if job.recorder is not None:
            _fill_outputs(args, job)
        return job.plan, job.grip.analysis if job.grip is not None else None

    job.given, job.replan = given, replan
    # the pole is measured by the wrap (and the plan made again on it) when left out, or when a
    # climb is told to feel the one given
    job.felt = given is None or (args.mode == "climb" and args.given_pole == "feel")
    return job


def _plan_pole(args: argparse.Namespace, robot: Robot, refuse: bool,
               analyse: bool = True) -> tuple[ClimbPlan, HealthLimits, GripPlan | None]:
    """The ClimbPlan, limits and grip on args.pole_diameter (`analyse` False: no grip analysis yet)."""
    from helisnake.cli.plan_cmd import endurance_from_args, grip_from_args
    from helisnake.controller.climber import ClimbPlan
    from helisnake.planner import plan as plan_helix

    _check_plan(args, robot)
    grip = None
    if analyse:
        # Grip analysis before the wheels turn: a plan that cannot hold is refused here (unless a
        # sweep probes it), and the recommended squeeze and compliance are what the climb (and a
        # descent: the same grip) applies unless they were given.
        planned = plan_helix(robot, math.radians(args.pitch), pole_diameter=args.pole_diameter)
        grip = grip_from_args(args, planned)
        if refuse:
            grip.check()
        if args.mode == "climb" and refuse:
            # the servos' temperature limits: a climb they cannot come back down from is refused here
            reason = endurance_from_args(args, robot, grip, option("speed").from_cli(args.speed),
                                         planned.helix.radius).refusal()
            if reason is not None:
                raise ConfigError(f"--height {args.height:g} m: {reason}")
        if args.squeeze is None:
            args.squeeze = grip.squeeze
            _check_plan(args, robot)
    given = {o.name: o.from_cli(getattr(args, o.name)) for o in OPTIONS if getattr(args, o.name) is not None}
    plan = ClimbPlan(**{o.name: given[o.name] for o in OPTIONS if o.owner == "ClimbPlan" and o.name in given},
                     **{c.name: getattr(args, c.name) for c in CHOICES if c.owner == "ClimbPlan"},
                     compliance_slope=grip.slope if grip is not None else None, descend=args.descend,
                     grip_loop=args.grip_loop, auto_speed=args.auto_speed)
    limits = HealthLimits(**{o.name: given[o.name] for o in OPTIONS if o.owner == "HealthLimits"})
    return plan, limits, grip


def _open_outputs(args: argparse.Namespace, stack: ExitStack, job: _Job) -> None:
    """Every output opened (and written to once) before the port, so a path that cannot be
    written is refused before anything moves."""
    _distinct_outputs(args)
    log = None
    if args.summary_json is not None:
        job.summary_file = _early("--summary-json", args.summary_json,
                                  lambda f: _Summary(f, args.summary_json), stack)
    if args.log is not None:
        log = _early("--log", args.log, lambda f: f, stack, newline="")
    if args.capture is not None:
        job.capture = _early("--capture", args.capture, lambda f: _Capture(f, args.capture), stack)
    job.recorder = _early("--log", args.log or "", lambda: Recorder(
        None, None, log, sys.stdout, sys.stdout.isatty(), job.plan.speed, log_name=args.log or ""))


def _distinct_outputs(args: argparse.Namespace) -> None:
    """Refuse two outputs named as one file: `--log X --summary-json X` overwrote the log."""
    named = [(flag, getattr(args, attr)) for flag, attr in (
        ("--log", "log"), ("--summary-json", "summary_json"), ("--capture", "capture"), ("--record", "record"))
        if getattr(args, attr, None)]
    for i, (flag_a, a) in enumerate(named):
        for flag_b, b in named[i + 1:]:
            if Path(a).resolve() == Path(b).resolve() and not Path(a).is_char_device():
                raise ConfigError(f"{flag_a} and {flag_b} both name {a}: each output needs a file of its own")


def _open_link(args: argparse.Namespace, stack: ExitStack, job: _Job) -> BridgeClient:
    """The port (not connected yet), the simulator's plant and capture, the ROS observers."""
    from helisnake.link import BridgeClient
    from helisnake.sim.port import simulated

    capture, recorder = job.capture, job.recorder
    assert recorder is not None
    link = BridgeClient.open(args.port, job.robot, baudrate=args.host_baud, connect=False, capture=capture)
    stack.callback(link.close)
    # the first lines, before any motion (a dead stdout is refused here): a simulator says so
    _early("stdout", "(the simulation notice)", lambda: announce(link.port, args.port))
    if job.grip is not None:
        grip = job.grip
        _early("stdout", "(the grip analysis)", lambda: print(_grip_line(grip), flush=True))
    if capture is not None:
        capture.t0 = link.clock.now()
    if link.warning:
        print(f"warning: {link.warning}", file=sys.stderr)
    sim = simulated(link.port)
    if capture is not None and sim is not None:
        sim.capture_bus(capture)
    _fill_outputs(args, job)
    # the world's own plant: its robot and pole come from the port's URL, never from these args
    job.hook = sim.plant if sim is not None else None
    if sim is not None and job.hook is not None:
        recorder.attach(job.hook, sim.lock)
    job.origin = link.clock.now()
    job.clock = link.clock
    job.recording, job.ros = _ros_observers(args, stack, job.robot, job.plan, link, job.origin, sim,
                                            job.hook, job.felt)
    job.views = list(job.ros)
    return link


def _fill_outputs(args: argparse.Namespace, job: _Job) -> None:
    """The one place the outputs take what the plan decides: the summary's inputs (with the
    squeeze the grip analysis chose) and, once the wrap has measured the pole (`_Job.replan`),
    the pole and coil the recording and the live view draw. Filled as the outputs open, and
    again after the re-plan on the measured pole: with the pole felt, the plan before it is
    the wrap's provisional one (the thickest pole, no grip)."""
    assert job.recorder is not None
    job.recorder.inputs = {
        "command": args.mode, "port": args.port, "robot": args.robot,
        "pole_diameter_m": args.pole_diameter, "pitch_deg": args.pitch,
        "speed_m_per_min": args.speed, "height_m": args.height, "squeeze_m": args.squeeze,
        "unwrap" if args.mode == "descend" else "descend": args.descend,
        "wrap_speed_deg_per_s": args.wrap_speed, "rate_hz": args.rate, "max_load_percent": args.max_load,
    }
    if math.isfinite(job.measured) and job.clock is not None:
        t = job.clock.now() - job.origin
        for view in job.views:
            view.planned(job.plan, t)


def _climb(args: argparse.Namespace, link: BridgeClient, job: _Job) -> ClimbResult | int:
    """Run the climber; an exit status instead when a second signal broke the run."""
    from helisnake.controller.climber import CheckFailed, Climber, Cycle
    from helisnake.controller.descend import Descender
    from helisnake.controller.pole_feel import PoleFeelingClimber, PoleFeelingDescender

    recorder = job.recorder
    assert recorder is not None

    def observe(c: Cycle) -> None:
        recorder(c)
        for o in job.ros:
            o(c)

    stopper = _Stopper(recorder, job.capture, job.recording)
    hands = job.hook if hasattr(job.hook, "let_go") else None  # the twin's: told as a person would be

    def let_go(words: str) -> None:
        print(f"grip: {words}", flush=True)
        if hands is not None:
            hands.let_go()

    if hands is not None and args.mode == "climb":
        hands.await_word()
    common = dict(stop=stopper, grip=job.grip.analysis if job.grip is not None else None)
    if args.mode == "descend" and job.felt:
        # from the coil a climb left, the pole it is pressed round measured
        climber = PoleFeelingDescender(link, job.robot, job.plan, job.limits, observe, args.port,
                                       replan=job.replan, **common)
    elif args.mode == "descend":
        climber = Descender(link, job.robot, job.plan, job.limits, observe, args.port, **common)
    elif not job.felt:
        climber = Climber(link, job.robot, job.plan, job.limits, observe, args.port, let_go=let_go, **common)
    else:
        # the wrap closes until it feels the pole, and the climb is planned on the pole it measured
        climber = PoleFeelingClimber(link, job.robot, job.plan, job.limits, observe, args.port, let_go=let_go,
                                     given=job.given, replan=job.replan, **common)
    try:
        with stopper:
            try:
                result = climber.run(origin=job.origin)
            finally:
                job.signum = stopper.signum
        _loop_line(climber)
        return result
    except CheckFailed:
        # refused before any motion: the summary still says what happened
        if job.summary_file is not None:
            job.summary_file.write(recorder.summary(climber.result))
        raise
    except KeyboardInterrupt:
        # a second signal broke a run stuck past its first one: say it, do not hide it
        phase = climber.result.phases[-1].name if climber.result.phases else PhaseName.CONNECT
        print(f"helisnake: error: stopped twice during {phase}; HOLD was "
              f"{'acknowledged' if climber.result.in_hold else 'NOT confirmed'}", file=sys.stderr)
        return CTRL_C_EXIT


def _loop_line(climber: Any) -> None:
    """On the wall clock: how late the cycles started (controller/schedule.py), and at what priority."""
    late, priority = climber.schedule.late, climber.priority
    if priority is None or not late.n:
        return
    print(f"loop: {late.n} cycles started p99 {late.quantile(0.99) * 1e3:.2f} ms, at most "
          f"{late.max_s * 1e3:.2f} ms after their deadlines, at {priority.detail}")


def _summarise(args: argparse.Namespace, job: _Job, result: ClimbResult) -> int:
    """The robot is in hold (or the bridge's failsafe has it): now the outputs, and the exit status."""
    recorder, summary_file, capture = job.recorder, job.summary_file, job.capture
    assert recorder is not None
    summary = recorder.summary(result)
    # the pole as given and as the wrap felt it (the climb's plan is the felt one's)
    summary["pole"] = {"given_m": job.given, "measured_m": job.measured if math.isfinite(job.measured) else None}
    errors = [f.message for f in result.faults if f.kind == FaultKind.OUTPUT]
    if summary_file is not None:
        try:
            summary_file.write(summary)
        except (OSError, ValueError) as e:
            errors.append(output_fault("--summary-json", summary_file.name, e).message)
    try:
        recorder.close_log()
    except OSError as e:
        errors.append(output_fault("--log", args.log, e).message)
    for o in job.ros:
        try:
            o.close({"finished": True, **summary})
        except HelisnakeError as e:  # the recording's writer failed: said, never raised past the hold
            if str(e) not in errors:
                errors.append(str(e))
    if capture is not None:
        try:
            capture.f.flush()
        except OSError as e:
            errors.append(output_fault("--capture", args.capture, e).message)
    try:
        _print_result(recorder, result, summary, job.plan, job.hook is not None, args.mode)
    except OSError as e:
        # stdout is gone (a closed pipe or terminal): say so where it can still be read
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - keeps the exit flush quiet
        if not any("stdout" in m for m in errors):
            errors.append(f"cannot write stdout: {e.strerror or e}")
    why = errors[0] if errors else result.faults[0].message if result.faults else None
    if why is not None:
        # one line where it can be read even when stdout is gone
        state = "left in hold" if result.in_hold else "NOT confirmed in hold"
        print(f"helisnake: error: {why}; the robot was {state}", file=sys.stderr)
    if job.signum == signal.SIGINT:
        return CTRL_C_EXIT
    return 0 if result.ok and not errors else 1


def _print_result(recorder: Recorder, result: ClimbResult, summary: dict[str, Any], plan: ClimbPlan,
                  simulated: bool, mode: str) -> None:
    recorder.finish_display()
    for fault in result.faults:
        print(f"fault: {fault.message}")
    for line in summary["thermal"]["lines"]:
        print(f"thermal: {line}")
    state = "hold" if result.in_hold else "NOT confirmed in hold"
    if mode == "descend":
        print(f"descended {_m(-result.odometry)} m (odometry) in {summary['duration_s']:.1f} s; left in {state}")
    else:
        back = (f", back down to {_m(summary['final_height_m'])} m" if plan.descend and result.reached else "")
        print(f"climbed {_m(summary['climbed_m'])} m{back} in {summary['duration_s']:.1f} s; left in {state}")
    print(height_line(result))
    if simulated and math.isfinite(recorder.measured_speed):
        v = recorder.measured_speed * 60.0
        commanded = (result.speed_chosen if plan.auto_speed else plan.speed) * 60.0
        err = (v / commanded - 1.0) * 100.0
        print(f"climb speed measured in the plant: {v:.4f} m/min (commanded "
              f"{'auto, last ' if plan.auto_speed else ''}{commanded:g} m/min, {err:+.2f}%), max slip "
              f"{recorder.max_slip:.2e} m/s ({100.0 * recorder.max_slip_ratio:.3g} % of the rolling speed)")
    sys.stdout.flush()


def _m(x: float) -> str:
    """Metres to the millimetre, without the "-0.000" a rounding error below 0.5 mm prints."""
    text = f"{x:.3f}"
    return "0.000" if text == "-0.000" else text
