"""The climb as phases: connect → check → wrap → grip → settle → climb → hold (→ descend → hold → release → unwrap → hold).

Every phase runs the same fixed-rate cycle on the link's clock: send this
cycle's command (streamed, so it also feeds the bridge's watchdog), ask for one
servo's telemetry in round robin (its reply lands during the sleep, so the
host link carries command and telemetry at once), check what arrived, sleep.

- wrap / grip / release (the grip undone) / unwrap stream UPDATE frames along a ShapeTrajectory (shape.py:
  a family of helices, min-jerk time scaling, joint limits checked at every
  sample, joint rates at or below the wrap speed limit), wheels at 0; the joint
  servos' Moving Speed is set to the same limit, so they cannot exceed it
  either. They end when every joint is within `settle_tolerance` of its goal.
- climb / descend send only DRIVE, the one-dimensional input, and stop when
  odometry (measured wheel speeds · r_w · sin φ, integrated, with φ the pitch of
  the coil the servos hold at whole position units) reaches the target:
  the host never sees the plant, so the same code climbs a real pole. The wheel
  speed is ramped in and out over `wheel_ramp` (a raised cosine; the ramp out starts
  where odometry would end it on the target): a step in Moving Speed puts every RX-28
  at stall for ~10 ms, and at the stop its braking dropped the twin's coil 1–4 mm.
- Grip: with `compliance_slope` set, the check phase writes it to every joint
  servo's CW/CCW Compliance Slope (28/29) before anything moves.
- Safety: a servo error bit, a servo that did not answer, a load above the
  threshold, supply or temperature out of range, a bridge failsafe, a lost link,
  Ctrl-C (KeyboardInterrupt), a stop the caller asks for (`stop`: a signal, an
  output that failed), or any unexpected error end the run in `hold`: HOLD
  (wheels 0, joints keep their goals), the reason recorded in `faults`. Torque
  is never switched off. So does a disagreement the Monitor (monitor.py) sees
  between the plan and what the servos report: no progress, a wrong wheel sign,
  a slipping or deforming coil, a stalled wheel.
- Heat (thermal.py): an observer estimates every winding from Present Temperature and
  Present Load; on the pole, before a servo's case would reach its Temperature Limit, the
  climber lowers the squeeze to the grip's need with the wheels stopped, then descends while
  it still can (`thermal_actions` says why). A servo over the health temperature limit on
  the pole descends too: holding there would only heat it on to its alarm. With
  `auto_speed` the climb runs at thermal.AutoSpeed's choice, re-chosen as it climbs.
- Time: `Cycle.t`, the phases and `ClimbResult.start/end` count seconds from the
  start of the run, whatever the link's clock counts from (the wall clock's
  origin is the machine's boot).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from helisnake.controller.check import check_servos
from helisnake.controller.health import Fault, FaultKind, HealthLimits, servo_fault
from helisnake.controller.grip_sense import GripFeel, GripSense
from helisnake.controller.link_port import ClimbLink
from helisnake.controller.monitor import Monitor, MonitorLimits
from helisnake.controller.height import HeightEstimator, HeightSource, check_sensor
from helisnake.controller.options import check_fields, choice_option, option, wrap_speed_range
from helisnake.controller.phases import PhaseName
from helisnake.controller.schedule import CycleSchedule, LoopPriority, wall_clock_section
from helisnake.controller.shape import ShapeTrajectory, min_jerk, shape_trajectory
from helisnake.controller.squeeze import AVERAGE_S, TORQUE_SHARE, SqueezeLoop
from helisnake.controller.supply import SupplyTrend, supply_floor
from helisnake.controller.thermal import AutoSpeed, Forecast, SpeedChoice, ThermalObserver
from helisnake.errors import HelisnakeError
from helisnake.link import LinkLost
from helisnake.model.grip import GripAnalysis, squeeze_profile
from helisnake.model.regulated_grip import LOOP_MARGIN
from helisnake.model.thermal import format_duration
from helisnake.model.helix import make_helix
from helisnake.model.robot import Robot
from helisnake.model.velocity import climb_velocity
from helisnake.planner import RELAX_STEP, check_coil, needed_squeeze, realised_rise_sine
from helisnake.servo.dxl import CW_SLOPE, ERROR_BITS, READ, STALL_TORQUE_NM, TEMP_LIMIT, WRITE, error_names
from helisnake.servo.mapping import goal_positions, joint_speed_command

# the status bits that report the servo's state, not the instruction's: a read still answered
ERR_ALARMS = sum(bit for bit, name in ERROR_BITS.items() if name in ("input voltage", "overheating", "overload"))


LOOP_PHASES = (PhaseName.GRIP, PhaseName.SETTLE, PhaseName.CLIMB, PhaseName.DESCEND)  # the squeeze loop's
GRIP_BAND = 0.1  # the grip is felt and sufficient once ΣN is this close to its target ...
GRIP_STEADY_S = 0.5  # s ... for this long (two rounds of the servos)
GRIP_TIMEOUT_S = 15.0  # s the closing grip may take
LET_GO_S = 1.0  # s a person told the grip holds takes to let go (the twin's hands: 0.5 s)
SHAPE_PHASES = (PhaseName.WRAP, PhaseName.GRIP, PhaseName.RELEASE, PhaseName.UNWRAP)  # goals moving
FELT_SHARE = 0.1  # of the target: less felt at the planned squeeze is no grip to regulate
MAX_PITCH_CORRECTION = 0.15  # the most the held coil's pitch may change the wheel speed by
PITCH_DEADBAND = 0.01  # a held pitch this close to the goals' is the goals' (0.29° position units)
# Thermal guard: the robot turns back down while the servo nearest its temperature limit has
# THERMAL_FACTOR times the time the way down takes, plus THERMAL_RESERVE_S for the stop and
# the hold at the foot (the way down loads the joints as the way up does). Before that, with
# RELAX_FACTOR times it or RELAX_HORIZON_S left, it lowers the squeeze to the grip's need.
THERMAL_FACTOR = 1.5
THERMAL_RESERVE_S = 15.0
RELAX_FACTOR = 3.0
RELAX_HORIZON_S = 120.0
RELAX_MIN_S = 2.0  # s the squeeze takes to come down, at least
THERMAL_EVERY_S = 0.5  # s between forecasts
THERMAL_MIN_HEIGHT = 0.01  # m: below this the robot is at the foot, nothing to come down from
AUTO_STEP = 0.05  # --speed auto: a new choice this much off the running speed changes it (ramped)


def grip_end_force(felt: Sequence[tuple[float, float]]) -> float:
    """N, the force a grip ends with, from its (t s, ΣN_est N) series: the median over its last
    round of the servos (AVERAGE_S). That round is the first window in which every joint has
    been read at the squeeze the loop holds now, so an overshoot the loop has since let go (the
    joints at their torque share, the squeeze loosened) is not in it, as it was in a 1 s mean.
    The median, not the mean or the least: ΣN_est moves by 5–15 N from one cycle to the next
    as each joint's reading comes in (the twin's 0.17 m pole, tests/pole/test_pole_feel_twin.py),
    and the median of the round's ~12 cycles ignores up to 5 such readings either way, where
    the mean moves with each and the least would fault a grip on one low reading. NaN with no
    series."""
    if not felt:
        return math.nan
    t_end = felt[-1][0]
    return float(np.median([n for t, n in felt if t >= t_end - AVERAGE_S]))


def _ramp(t: float, duration: float) -> float:
    """0 → 1 over `duration` s, a raised cosine (no step in the wheels' acceleration's sign)."""
    if t >= duration:
        return 1.0
    return 0.5 - 0.5 * math.cos(math.pi * max(t, 0.0) / duration)


class CheckFailed(HelisnakeError):
    """The check phase found servos unfit to climb; the message lists every problem."""


@dataclass(frozen=True)
class ClimbPlan:
    """What to do. SI units: m, rad, m/s, rad/s, Hz. The fields the CLI sets take their
    defaults and ranges from the options table (options.py) and are refused outside
    them (OptionError)."""

    pole_diameter: float
    pitch: float
    speed: float  # climb speed
    height: float  # target rise
    squeeze: float = option("squeeze").si_default  # m: grip with the helix radius this much below nominal; 0 skips grip
    compliance_slope: int | None = None  # DX-117 compliance slope to set; None leaves the servos' own
    descend: bool = False  # after the top: descend back, then unwrap
    wrap_speed: float = option("wrap_speed").si_default  # rad/s, joint rate limit for wrap, grip and unwrap
    rate: float = option("rate").si_default  # Hz, control cycle during climb and descend
    ambient: float = option("ambient").si_default  # °C around the servos, for the thermal observer
    shape_rate: float = 50.0  # Hz, control cycle while the joints move (UPDATE frames are long)
    hold_time: float = 0.5  # s spent checking telemetry in each hold
    settle_time: float = 1.0  # s standing on the pole, wheels at 0, before the climb: the
    # monitor checks the coil is held and every wheel holds it the right way round
    settle_tolerance: float = math.radians(1.0)  # rad, joints' goal error that ends a shape phase
    settle_timeout: float = 3.0  # s after a shape trajectory ends before it is a fault
    on_sensor_loss: str = choice_option("on_sensor_loss").default  # "hold" or "odometry"
    given_pole: str = choice_option("given_pole").default  # "trust" or "feel" (the CLI's; pole_feel.py)
    wheel_ramp: float = 0.6  # s over which a drive ramps the wheels in and out (0: steps)
    grip_loop: bool = True  # after the grip, regulate the squeeze on the felt force (squeeze.py);
    # False: hold the commanded squeeze (open loop). Needs the grip analysis.
    auto_speed: bool = False  # climb at the thermally constrained speed (thermal.AutoSpeed), re-chosen
    # as it climbs within the options table's range; `speed` is then the way down's

    def __post_init__(self) -> None:
        check_fields(self)


@dataclass(frozen=True)
class Cycle:
    """One control cycle, for the display and the log."""

    t: float  # s on the link's clock
    phase: PhaseName
    wheel_cmd: float  # rad/s commanded
    wheel_meas: float  # rad/s, mean wheel speed as odometry counts it (see Climber._wheel_meas)
    odometry: float  # m climbed by odometry
    odometry_speed: float  # m/s climbed by odometry: wheel_meas · r_w · sin φ
    joint_goal: np.ndarray  # (n-1, 3) rad commanded
    joint_present: np.ndarray  # (n-1, 3) rad, latest telemetry (NaN until read)
    joint_error: np.ndarray  # (n-1, 3) rad, latest telemetry minus the goal when it was asked for
    load_max: float  # fraction of stall, latest telemetry
    voltage_min: float
    temp_max: float
    fault: Fault | None
    height: float = math.nan  # m, the climb's height: fused with the height sensor, else odometry
    height_sigma: float = math.nan  # m, its standard deviation (NaN: odometry, unknown)
    height_source: HeightSource = HeightSource.ODOMETRY
    range_height: float = math.nan  # m, the latest height sensor reading as a height (NaN: none, or failed)
    grip: GripFeel | None = None  # the grip the servos report (grip_sense.py); None before the wrap
    squeeze: float = math.nan  # m commanded: the squeeze loop's, else the plan's once gripping


@dataclass
class Phase:
    """One phase of the run on the link's clock; `end_s` is None while it runs."""

    name: PhaseName
    start_s: float
    end_s: float | None = None


@dataclass
class ClimbResult:
    phases: list[Phase] = field(default_factory=list)
    faults: list[Fault] = field(default_factory=list)
    reached: bool = False  # the target height was reached (by `height_source`)
    in_hold: bool = False  # the last thing the bridge acknowledged was HOLD
    odometry: float = 0.0
    climb_time: float = 0.0  # s spent in the climb phase
    thermal_actions: list[str] = field(default_factory=list)  # what the thermal guard did, and why
    forecast: Forecast | None = None  # at the end: the servo nearest its limit, holding as left
    hottest: str = ""  # that servo's name
    speed_chosen: float = math.nan  # m/s: with auto_speed, the climb speed chosen last
    start: float = 0.0
    end: float = 0.0
    height: float = 0.0  # m at the end: measured (fused) or odometry, as `height_source` says
    height_sigma: float = math.nan  # m, its standard deviation when measured
    height_source: HeightSource = HeightSource.ODOMETRY
    height_notes: list[str] = field(default_factory=list)  # a sensor lost and fallen back from
    sensor_dropouts: int = 0  # height sensor readings that failed without losing it

    @property
    def ok(self) -> bool:
        return self.reached and self.in_hold and not self.faults


class _Stop(Exception):
    """A fault ended the phase; carries it to the hold."""

    def __init__(self, fault: Fault) -> None:
        super().__init__(fault.message)
        self.fault = fault


class Climber:
    """Runs a ClimbPlan over a connected-or-not BridgeClient."""

    rises = True  # the run goes plan.height up the pole (the height sensor's cone must see the floor there)

    def __init__(self, link: ClimbLink, robot: Robot, plan: ClimbPlan, limits: HealthLimits | None = None,
                 observer: Callable[[Cycle], None] | None = None, port_name: str = "PORT",
                 stop: Callable[[], Fault | None] | None = None, grip: GripAnalysis | None = None,
                 monitor_limits: MonitorLimits | None = None,
                 let_go: Callable[[str], None] | None = None) -> None:
        """`stop` is asked once per cycle; a Fault it returns ends the run in hold
        (the CLI's signal handlers and failed outputs report through it, so neither
        has to raise at an arbitrary point of a frame write). `grip` is the analysis of
        the plan's squeeze and slope (planner.plan_grip): the monitor takes the coil's
        weight and the deforming thresholds from it; without it the shape check is off.
        `let_go` is told (in words) once the grip is felt and sufficient, before the settle:
        whoever holds the robot on the pole may let go then (the twin's hands, sim/physics);
        a grip the loop could not bring to its need is never said to be."""
        option("wrap_speed").check(plan.wrap_speed, within=wrap_speed_range(robot.joint_max_speed,
                                                                            robot.joint_units_per_rpm))
        self.link = link
        self.robot = robot
        self.plan = plan
        self.limits = limits or HealthLimits()
        self.observer = observer
        self.port_name = port_name
        self.stop = stop
        self.let_go = let_go
        sensor = robot.height_sensor
        self.height = HeightEstimator(sensor) if sensor is not None else None
        self.feel: GripFeel | None = None
        self._monitor_limits = monitor_limits
        self._set_plan(plan, grip)
        self._sent_goal: np.ndarray | None = None  # goal units the last UPDATE carried
        self._loop_live = False  # the squeeze loop sets the goals (from within the grip on)
        n_j = self.n_joints = robot.n_joint_servos
        self.n_servos = robot.n_servos
        self.result = ClimbResult()
        self.goal = np.zeros((robot.links - 1, 3))
        self.wheel_cmd = 0.0
        self._wheel_cmd_at = -math.inf  # link clock when the wheel command last changed
        self._asked_at: dict[int, float] = {}  # link clock of the last telemetry request per index
        self.odometry = 0.0
        self._rise_sine = math.sin(plan.pitch)  # climb per metre rolled; the held coil's once driving
        self._phase = PhaseName.CONNECT
        self._next_read = 0
        self._seen: dict[int, float] = {}  # table index -> time of the telemetry already checked
        self._over: set[int] = set()  # table indices whose last reading was above the load threshold
        self._failsafes = 0
        self._last_t = 0.0
        self._origin = 0.0  # the link clock's reading at the start of the run
        self.schedule = CycleSchedule()  # the cycles' deadlines and lateness (_cycle)
        self.priority: LoopPriority | None = None  # the loop thread's on the wall clock
        self._goal_at_read = np.full(n_j, np.nan)  # goal when each joint's telemetry was asked for
        # the forecasts end at each servo's Temperature Limit (read in the check phase), where its
        # alarm would switch torque off; the health limit below it is the last line (_heat_way_down)
        self.thermal = ThermalObserver(robot, plan.ambient)
        self.auto = (AutoSpeed(robot, self.thermal, plan.pitch, plan.height, plan.speed,
                               option("speed").word_range.high,
                               0.0 if grip is None else grip.wheel_torque / grip.wheel_stall_torque)
                     if plan.auto_speed else None)
        self.supply = SupplyTrend()  # the bus voltage's trend: a sagging pack brings the robot down too
        self._thermal_fed: dict[int, float] = {}
        self._next_forecast = 0.0
        self._turn_back: str | None = None  # why the thermal guard wants the robot down
        self._relax: str | None = None  # why it wants the squeeze lowered (once: then None again)
        self._squeeze: float | None = None  # m, the squeeze the joints hold once lowered
        self._noted: set[tuple[FaultKind, int | None]] = set()
        self._felt_end = math.nan  # N felt at the grip's end (grip_end_force)

    def _set_plan(self, plan: ClimbPlan, grip: GripAnalysis | None) -> None:
        """Everything the pole's diameter decides: the coil, its wrap and grip, the wheel speed,
        the monitor's, the estimator's and the squeeze loop's coil (again once the pole is
        measured by feel: pole_feel.py)."""
        robot = self.robot
        self.plan = plan
        self.helix = make_helix(plan.pitch, robot.links, robot.link_length,
                                pole_diameter=plan.pole_diameter, wheel_offset=robot.wheel_offset)
        check_coil(self.helix, robot)  # a coil the robot cannot hang on is refused before the port
        self._supply_floor = self.limits.min_voltage if grip is None else supply_floor(
            robot, self.helix.radius, grip, self.limits.min_voltage, self.limits.max_load)
        self.velocity = climb_velocity(plan.speed, plan.pitch, self.helix.pole_radius, robot.wheel_radius)
        kappa = 1.0 / self.helix.radius
        self.wrap = shape_trajectory(robot, plan.pitch, 0.0, kappa, plan.wrap_speed, what="wrap")
        self.grip = None
        if plan.squeeze > 0:
            # the ends ramped (grip.squeeze_profile): a squeezed end joint levers its neighbour
            # off the pole, and the climb then winds the leading links up to stall
            self.grip = shape_trajectory(robot, plan.pitch, kappa, 1.0 / (self.helix.radius - plan.squeeze),
                                         plan.wrap_speed, what="grip",
                                         profile=squeeze_profile(robot.links - 1))
        self.monitor = Monitor(robot, plan.pitch, grip, self._monitor_limits)
        self.sense = GripSense(robot, self.helix.radius, plan.pitch, plan.compliance_slope)
        self.loop = (SqueezeLoop(robot, self.helix.radius, plan.pitch, self.wrap.final,
                                 squeeze_profile(robot.links - 1), grip, plan.squeeze)
                     if plan.grip_loop and self.grip is not None and grip is not None else None)
        # Gripping, the pole stops the joints short of their goals by what the squeeze
        # presses: the grip phase settles within that of its goal, not within 1°.
        self._grip_allowance = (np.zeros(3) if grip is None or plan.squeeze <= 0
                                else grip.expected_error)
        self._relaxed = grip is None or plan.squeeze <= 0  # nothing (more) to lower
        self._analysis = grip

    # ---------------------------------------------------------------- public
    def run(self, origin: float | None = None) -> ClimbResult:
        """`origin`: the link clock's reading the run's times count from (default: now); the
        CLI passes the one its recordings' stamps start at."""
        res = self.result
        try:
            self._origin = self.link.clock.now() if origin is None else origin
            with wall_clock_section(self.link.clock) as self.priority:
                self._sequence()
        except _Stop as stop:
            self._fault_hold(stop.fault)
        except KeyboardInterrupt:
            self._fault_hold(Fault(FaultKind.INTERRUPTED, f"interrupted (Ctrl-C) during {self._phase}"))
        except CheckFailed:
            self._close_phase()
            raise
        except LinkLost as e:
            self._fault_hold(Fault(FaultKind.LINK_LOST, f"link lost during {self._phase}: {e}"))
        except HelisnakeError as e:
            self._fault_hold(Fault(FaultKind.ERROR, f"{self._phase}: {e}"))
        except Exception as e:  # noqa: BLE001 - whatever broke, the robot on the pole gets HOLD first
            self._fault_hold(Fault(FaultKind.ERROR, f"{self._phase}: {type(e).__name__}: {e}"))
        self._close_phase()
        res.odometry = self.odometry
        res.end = self._now()
        res.height = self._height()
        if self.height is not None:
            res.height_source, res.height_sigma = self.height.source, self.height.sigma
            res.sensor_dropouts = self.height.dropouts
        try:
            res.forecast = self.thermal.forecast(self.link.clock.now())
        except Exception:  # noqa: BLE001 - a dead port: no forecast
            res.forecast = None
        if res.forecast is not None and res.forecast.index >= 0:
            res.hottest = self.robot.servo_name(res.forecast.index)
        return res

    # ---------------------------------------------------------------- phases
    def _sequence(self) -> None:
        """The phases of the climb, in order; run() owns every way out of them."""
        res = self.result
        coil = self.grip.final if self.grip else self.wrap.final
        self._connect_and_check([self.goal, self.wrap.final, coil])
        self._wrap()
        felt = None  # the grip as planned, open loop
        if self.loop is not None:
            felt = self._grip_closing()
        elif self.grip:
            self._shape(PhaseName.GRIP, self.grip)
        if felt is False and self.let_go is not None:
            assert self.loop is not None
            held_back = ", the joints at their torque share" if self.loop.state.limited else ""
            raise _Stop(Fault(FaultKind.GRIP, f"grip: {self._felt_end:.0f} N felt at its end{held_back}, "
                              f"below the {self.loop.target / LOOP_MARGIN:.0f} N that hold the robot: not let go"))
        if felt is not False and self.let_go is not None:
            self._hands_off()
        self._settle()
        self._drive(PhaseName.CLIMB, self.velocity.wheel_speed, self.plan.height)
        if self._relax is not None:  # paused, wheels stopped, to lower the squeeze; then on up
            self._lower_squeeze()
            self._drive(PhaseName.CLIMB, self.velocity.wheel_speed, self.plan.height)
        res.reached = self._turn_back is None
        t_end = self._now() + self.plan.hold_time
        self._hold(t_end)
        if self._relax is not None:
            self._lower_squeeze()
            self._hold(t_end)
        if self.plan.descend or self._turn_back is not None:
            self._come_down()
        if self.plan.descend:
            self._unwrap()

    def _wrap(self) -> None:
        """Straight to the planned coil (pole_feel.py's climber closes it by feel instead)."""
        self._shape(PhaseName.WRAP, self.wrap)

    def _hands_off(self) -> None:
        """Tell whoever holds the robot that the grip holds it, and give them LET_GO_S to let go
        (the squeeze loop holding on) before the settle judges the coil standing on its own."""
        assert self.let_go is not None
        self.let_go(self._grip_words())
        t_end = self._now() + LET_GO_S
        while self._now() < t_end:
            self._send_drive()
            self._cycle(1.0 / self.plan.rate)

    def _grip_sufficient(self, felt: list[tuple[float, float]]) -> bool:
        """The force the grip ends with (grip_end_force) at least the need, W / (μ · use):
        the squeeze loop's target less its margin."""
        assert self.loop is not None
        self._felt_end = grip_end_force(felt)
        return bool(self._felt_end >= self.loop.target / LOOP_MARGIN)

    def _grip_words(self) -> str:
        """What the grip phase reports: the force felt against the need, or the grip as planned."""
        if self.loop is not None and self._loop_live and math.isfinite(self._felt_end):
            return (f"felt and sufficient, {self._felt_end:.0f} N pressed where "
                    f"{self.loop.target / LOOP_MARGIN:.0f} N hold the robot; it may be let go")
        return "done as planned (open loop, not felt); the robot may be let go"

    def _come_down(self) -> None:
        """Come down to where the climb started, then hold: the way out when a servo nears its
        limit (the message says which and when), or the planned descent."""
        if self._turn_back is not None:
            self.result.thermal_actions.append(self._turn_back)
        self._drive(PhaseName.DESCEND, -self.velocity.wheel_speed, 0.0)
        self._hold()

    def _lower_squeeze(self) -> None:
        """Wheels stopped, the joints move the coil to the squeeze the grip needs and no more
        (planner.needed_squeeze: the recommendation's grip margin), which cuts the heat the
        joints make; the grip's release later starts from this coil."""
        assert self._analysis is not None and self.grip is not None
        self._relaxed = True
        reason, self._relax = self._relax, None
        r = self.helix.radius
        now = self.plan.squeeze if self._squeeze is None else self._squeeze
        need = max(0.0, needed_squeeze(self.robot, r, self._analysis))
        if now - need < RELAX_STEP:
            return
        relaxed = shape_trajectory(self.robot, self.plan.pitch, 1.0 / r, 1.0 / (r - need), self.plan.wrap_speed,
                                   what="grip", profile=squeeze_profile(self.robot.links - 1))
        # straight from the coil held to the relaxed one (both the wrap plus the ramped squeeze),
        # min-jerk and slow: the coil carries the robot meanwhile
        step = float(np.max(np.abs(relaxed.final - self.grip.final)))
        duration = max(RELAX_MIN_S, 1.02 * 15.0 / 8.0 * step / self.plan.wrap_speed)
        self._shape(PhaseName.GRIP, ShapeTrajectory(np.array([0.0, 1.0]), np.stack([self.grip.final, relaxed.final]),
                                                    duration, 15.0 / 8.0 * step / duration))
        self.grip = relaxed
        self._grip_allowance = self._grip_allowance * need / now
        self._squeeze = need
        self.result.thermal_actions.append(f"{reason}: squeeze lowered from {now * 1e3:.1f} to {need * 1e3:.1f} mm, "
                                           f"what the grip needs, wheels stopped")

    def _connect_and_check(self, goals: list[np.ndarray]) -> None:
        """connect and check; `goals` are the joint configurations the run will command."""
        self._enter(PhaseName.CONNECT)
        self.result.start = self._last_t = self._now()
        self.link.connect()
        self.link.configure(joint_speed=joint_speed_command(self.robot, self.plan.wrap_speed))
        self._failsafes = self.link.failsafe_events
        self._enter(PhaseName.CHECK)
        problems = check_servos(self.link, self.robot, self.limits, goals, self.port_name)
        if self.robot.height_sensor is not None:
            problems += check_sensor(self.link, self.robot.height_sensor, self.plan.height if self.rises else 0.0)
        if not problems and self.plan.compliance_slope is not None:
            problems = self._set_compliance(self.plan.compliance_slope)
        if not problems:
            self._read_temperature_limits()
        if problems:
            raise CheckFailed("check failed:\n  " + "\n  ".join(problems))
        self._check_stop()

    def _unwrap(self) -> None:
        """From the (gripped) coil back to straight, then hold: only at the foot of the pole."""
        if self.grip:
            self._shape(PhaseName.RELEASE, self.grip.reversed())
        self._shape(PhaseName.UNWRAP, self.wrap.reversed())
        self._hold()

    def _enter(self, name: PhaseName) -> None:
        self._close_phase()
        self._phase = name
        self.result.phases.append(Phase(name, self._now()))

    def _close_phase(self) -> None:
        if self.result.phases and self.result.phases[-1].end_s is None:
            self.result.phases[-1].end_s = self._now()

    def _now(self) -> float:
        """Seconds since the start of the run."""
        try:
            return self.link.clock.now() - self._origin
        except Exception:  # a dead port: keep the last known time
            return self._last_t

    def _check_stop(self) -> None:
        fault = self.stop() if self.stop is not None else None
        if fault is not None:
            raise _Stop(fault)

    def _shape(self, name: PhaseName, traj: ShapeTrajectory, until: Callable[[], bool] | None = None) -> bool:
        """Stream the trajectory, then wait for the joints to settle on its end; `until`, asked
        every cycle, ends it early where it stands (True: ended so). A shape after one of its own
        name goes on in its phase (the wrap by feel is several)."""
        if self._phase != name:
            self._enter(name)
        period = 1.0 / self.plan.shape_rate
        t0 = self._now()
        end = t0 + traj.duration
        deadline = end + self.plan.settle_timeout
        self._command_wheels(0.0)
        while True:
            now = self._now()
            self.goal = traj.at(now - t0)
            self.link.update(self.goal, 0.0)
            self._cycle(period)
            if until is not None and until():
                return True
            if now >= end and self._settled(self._grip_allowance if traj is self.grip else 0.0):
                return False
            if now > deadline:
                worst = np.nanmax(np.abs(self._present() - self.goal))
                raise _Stop(Fault(FaultKind.SERVO_ERROR, f"{name}: joints did not reach the coil within "
                                  f"{self.plan.settle_timeout:g} s (worst error "
                                  f"{math.degrees(worst):.1f}°)"))

    def _read_temperature_limits(self) -> None:
        """Each servo's Temperature Limit (register 11), where the observer's forecasts end: a
        servo that does not say keeps the factory 80 °C."""
        for index, sid in enumerate(self.robot.servo_ids):
            try:
                st = self.link.passthrough(sid, READ, bytes([TEMP_LIMIT, 1]))
            except HelisnakeError:
                continue
            if st is not None and not st.error & ~ERR_ALARMS and len(st.params) == 1:
                self.thermal.limit[index] = st.params[0]

    def _set_compliance(self, slope: int) -> list[str]:
        """Write the compliance slope (CW and CCW) to every joint servo; the problems met."""
        problems = []
        for index in range(self.n_joints):
            sid = self.robot.servo_ids[index]
            try:
                st = self.link.passthrough(sid, WRITE, bytes([CW_SLOPE, slope, slope]))
            except HelisnakeError as e:
                problems.append(f"{self.robot.servo_labels[index]}: compliance slope not set: {e}")
                continue
            if st is not None and st.error:
                problems.append(f"{self.robot.servo_name(index)}: compliance slope {slope} refused, "
                                f"error 0x{st.error:02X}: {error_names(st.error)}")
        return problems

    def _drive(self, name: PhaseName, wheel_speed: float, target: float) -> None:
        """Only the wheel speed changes: drive until odometry reaches `target` (m)."""
        self._enter(name)
        period = 1.0 / self.plan.rate
        # odometry, and the wheel speed, on the coil the joints hold: its goals in whole
        # position units, or better what they report once the coil stands under its weight
        self._rise_sine = self._held_rise_sine()
        wheel_speed *= math.sin(self.plan.pitch) / self._rise_sine
        self._next_read = self.n_joints  # measure the wheels first: odometry starts from them
        t0 = self._now()
        up = wheel_speed > 0
        speed = math.copysign(self.plan.speed, wheel_speed)
        auto = self.auto if name == PhaseName.CLIMB and up else None
        start_ws, next_auto = wheel_speed, math.inf  # --speed auto: the wheel speed ramped from, next choice
        if auto is not None:
            speed = self._auto_speed(auto)
            wheel_speed = start_ws = wheel_speed * speed / self.plan.speed
            next_auto = t0 + THERMAL_EVERY_S
        self.monitor.start_drive(t0, wheel_speed, speed, target - self.odometry)
        ramp = ramp_out = self.plan.wheel_ramp
        if auto is not None:  # the grip's step at a time down as up (climb_speed.grip_ceiling)
            ramp_out = ramp * max(1.0, speed / self.plan.speed)
        # a raised-cosine ramp out covers half the distance full speed would over its time
        braking = 0.5 * ramp_out * abs(wheel_speed) * self.robot.wheel_radius * self._rise_sine
        stop_at: float | None = None  # when the ramp out began
        h0, t_path, changed_at = self._height(), t0, t0
        while True:
            now = self._now()
            height = self._height()  # measured with a height sensor, else odometry
            if auto is not None and now >= next_auto and stop_at is None:
                # regulated online: a new choice ramps the wheels over to it, and the monitor and
                # the planned path start again from here at the new speed
                next_auto = now + THERMAL_EVERY_S
                choice = auto.choose(self.link.clock.now(), height, speed)
                if abs(choice.speed / speed - 1.0) > AUTO_STEP:
                    start_ws = self._ramped(start_ws, wheel_speed, now - changed_at, ramp)
                    wheel_speed *= choice.speed / speed
                    speed = self._auto_speed(auto, choice)
                    self.monitor.start_drive(now, wheel_speed, speed, target - height)
                    ramp_out = ramp * max(1.0, speed / self.plan.speed)
                    braking = 0.5 * ramp_out * abs(wheel_speed) * self.robot.wheel_radius * self._rise_sine
                    h0, t_path, changed_at = height, now, now
            to_go = (target - height) if up else (height - target)
            # the thermal guard wants the squeeze lowered or the robot down: ramp out, never step
            if stop_at is None and (to_go <= braking or (up and (self._turn_back is not None
                                                                  or self._relax is not None))):
                stop_at = now
            if stop_at is not None and now - stop_at >= ramp_out:
                break
            share = _ramp(now - t0, ramp) * (1.0 if stop_at is None else 1.0 - _ramp(now - stop_at, ramp_out))
            # at full speed the measured height closes on the plan (the ramp in lags it by half its time)
            closing = self._closing(h0 + speed * (now - t_path - 0.5 * ramp), speed) if share == 1.0 else 1.0
            running = self._ramped(start_ws, wheel_speed, now - changed_at, ramp)
            self._command_wheels(running * share * closing, trim=share == 1.0 and running == wheel_speed)
            self._send_drive()
            self._cycle(period)
        self._command_wheels(0.0)
        self.link.drive(0.0)
        self.monitor.stop_drive()
        if name == PhaseName.CLIMB:
            self.result.climb_time = self._now() - t0

    @staticmethod
    def _ramped(start: float, end: float, t: float, ramp: float) -> float:
        """The wheel speed t s into a ramp from `start` to `end` (raised cosine)."""
        return end if start == end or t >= ramp else start + (end - start) * _ramp(t, ramp)

    def _auto_speed(self, auto: AutoSpeed, choice: SpeedChoice | None = None) -> float:
        """--speed auto: the speed chosen now (or `choice`), said in the thermal actions."""
        choice = choice or auto.choose(self.link.clock.now(), self._height())
        self.result.speed_chosen = choice.speed
        self.result.thermal_actions.append(
            f"{choice.text(self.robot, float(np.min(self.thermal.limit)))}, at {self._now():.0f} s")
        return choice.speed

    def _height(self) -> float:
        """m climbed: fused with the height sensor when one is fitted, else odometry."""
        return self.height.height(self.odometry) if self.height is not None else self.odometry

    def _closing(self, planned: float, speed: float) -> float:
        """The wheel speed's factor that closes the measured height on the planned one
        (1 without a measured height), bounded like the pitch correction."""
        h = self.height
        if h is None or not h.started or h.source != HeightSource.MEASURED:
            return 1.0
        trim = h.limits.speed_gain * (planned - h.height(self.odometry)) / abs(speed)
        return 1.0 + min(max(trim, -MAX_PITCH_CORRECTION), MAX_PITCH_CORRECTION)

    def _height_check(self, now: float) -> Fault | None:
        """Take the height sensor's readings that arrived: a slide or a lost sensor is a fault,
        or with --on-sensor-loss odometry the loss is said and the climb goes on."""
        h = self.height
        if h is None:
            return None
        h.odometry(now, self.odometry)
        fault = None
        while self.link.ranges and fault is None:
            r = self.link.ranges.popleft()
            if self._zeroing_height() or h.started:
                fault = h.reading(r, r.time - self._origin, self.odometry)
        if fault is None:
            fault = h.check_loss(now)
        if fault is not None and fault.kind == FaultKind.SENSOR_LOST and self.plan.on_sensor_loss == "odometry":
            h.fall_back(now, self.odometry, fault)
            self.result.height_notes.append(f"{fault.message}; the height is odometry from then on")
            return None
        return fault

    def _held_rise_sine(self) -> float:
        """sin of the pitch of the coil the joints hold. After the settle every joint has
        reported where its load has put it: under the coil's weight the loaded joints give
        and the links' pitch drops (13–14.6° for 15° on the twin), and the wheels must turn
        that much faster for the planned climb speed. Bounded to ±MAX_PITCH_CORRECTION of the
        goals' pitch, so a coil that is deforming is the monitor's to judge, not the speed's."""
        goal = realised_rise_sine(self.robot, self.goal)
        present = self._present()
        if not np.all(np.isfinite(present)):
            return goal
        try:
            held = realised_rise_sine(self.robot, present)
        except HelisnakeError:
            return goal
        if abs(held / goal - 1) < PITCH_DEADBAND:  # within what whole position units can tell
            return goal
        return min(max(held, goal / (1 + MAX_PITCH_CORRECTION)), goal * (1 + MAX_PITCH_CORRECTION))

    def _grip_closing(self) -> bool | None:
        """The grip, closed by feel: the planned squeeze's trajectory is followed until a joint
        reaches its torque share (judged once every servo has been read since the grip began),
        or it ends with the joints standing and a force felt; then the squeeze loop takes over
        from the squeeze reached, until the loop has stood for GRIP_STEADY_S with the felt force
        within GRIP_BAND of its target, or held back by the joints' torque and no longer
        loosening, or GRIP_TIMEOUT_S has passed. True when the force it ends with is then at
        least the need (_grip_sufficient), False when not (a grip fault: not let go); None when
        nothing was felt at all (the planned squeeze stands, open loop)."""
        self._enter(PhaseName.GRIP)
        loop, traj = self.loop, self.grip
        assert loop is not None and traj is not None
        period = 1.0 / self.plan.shape_rate
        self._command_wheels(0.0)
        t0 = self._now()
        cycles = 0
        steady_since: float | None = None
        felt: list[tuple[float, float]] = []  # (t, ΣN) while the loop runs, for _grip_sufficient
        while True:
            now = self._now()
            if not self._loop_live:
                share = float(min_jerk((now - t0) / traj.duration))
                self.goal = traj.at(now - t0)
                # moving joints lag their goals, which reads as force: the force is judged once
                # the trajectory has ended and the joints stand; a joint's torque at once
                read = self.feel is not None and cycles >= self.n_servos
                limited = read and self.feel.torque_share > TORQUE_SHARE
                standing = share >= 1.0 and self._settled(self._grip_allowance)
                if limited or standing and self.feel.normal_force >= FELT_SHARE * loop.target:
                    loop.squeeze, self._loop_live = share * self.plan.squeeze, True
                elif standing:
                    # nothing felt (servos that report no load, or a pole the coil does not reach):
                    # the planned squeeze stands, open loop, and the settle judges the grip
                    self.loop = None
                    return None
                elif now - t0 > traj.duration + self.plan.settle_timeout:
                    worst = np.nanmax(np.abs(self._present() - self.goal))
                    raise _Stop(Fault(FaultKind.SERVO_ERROR, f"grip: joints did not reach the coil within "
                                      f"{self.plan.settle_timeout:g} s (worst error {math.degrees(worst):.1f}°)"))
            if self._loop_live:
                self.goal = loop.goals()
            self.link.update(self.goal, 0.0)
            self._cycle(period)
            cycles += 1
            if self._loop_live and self.feel is not None:
                felt.append((now, self.feel.normal_force))
            if self._loop_live:
                st = loop.state
                # a loop still loosening (a joint above its torque share) is not done: the
                # force it ends with is yet to fall; held back from tightening, it is
                loosening = st.share > TORQUE_SHARE
                done = not loosening and (st.limited or abs(st.normal - st.target) <= GRIP_BAND * st.target)
                steady_since = (steady_since or now) if done else None
            if steady_since is not None and now - steady_since >= GRIP_STEADY_S or now - t0 > GRIP_TIMEOUT_S:
                self._loop_live = True
                self._sent_goal = goal_positions(self.robot, self.goal)
                return self._grip_sufficient(felt)

    def _send_drive(self) -> None:
        """This cycle's wheel command; with the joints' goals too (UPDATE) when the squeeze loop
        has moved them by a position unit since they were last sent."""
        units = goal_positions(self.robot, self.goal)
        if self.loop is not None and self._sent_goal is not None and not np.array_equal(units, self._sent_goal):
            self.link.update(self.goal, self.wheel_cmd)
            self._sent_goal = units
        else:
            self.link.drive(self.wheel_cmd)

    def _settle(self) -> None:
        """Stand on the pole with the wheels at 0 for `settle_time`, the monitor watching."""
        self._enter(PhaseName.SETTLE)
        self._command_wheels(0.0)
        t_end = self._now() + self.plan.settle_time
        if self.height is not None:
            self.link.ranges.clear()  # what the sensor saw while the coil formed is not height 0
        while self._now() < t_end:
            self._send_drive()
            self._cycle(1.0 / self.plan.rate)
        self._start_height()

    def _zeroing_height(self) -> bool:
        """The robot stands where the height sensor's readings are height 0 (before start())."""
        return self._phase == PhaseName.SETTLE

    def _start_height(self) -> None:
        """Height 0 is the range read standing; with none, the sensor is lost (held, or odometry)."""
        if self.height is not None and not self.height.started:
            fault = self.height.start(self._now(), self.odometry)
            if fault is not None and self.plan.on_sensor_loss == "odometry":
                self.height.fall_back(self._now(), self.odometry, fault)
                self.result.height_notes.append(f"{fault.message}; the height is odometry")
            elif fault is not None:
                raise _Stop(fault)

    def _hold(self, t_end: float | None = None) -> None:
        """HOLD until `t_end` (s of the run; default hold_time from now), or until the thermal
        guard wants the squeeze lowered or the robot down."""
        self._enter(PhaseName.HOLD)
        self._command_wheels(0.0)
        self.link.hold()
        self.result.in_hold = True
        t_end = self._now() + self.plan.hold_time if t_end is None else t_end
        while self._now() < t_end and self._turn_back is None and self._relax is None:
            self._cycle(1.0 / self.plan.rate, send=False)

    def _fault_hold(self, fault: Fault) -> None:
        """Record the fault and put the robot in hold (never torque off)."""
        self.result.faults.append(fault)
        if self._phase != PhaseName.HOLD:
            self._enter(PhaseName.HOLD)
        self._command_wheels(0.0)
        self.result.in_hold = False
        if fault.kind == FaultKind.LINK_LOST:
            # nothing reaches the bridge; its failsafe stops the wheels on its own
            self._report(fault, final=True)
            return
        try:
            self.link.hold()
            self.result.in_hold = True
        except Exception as e:  # noqa: BLE001 - recorded; the bridge's failsafe is the fallback
            self.result.faults.append(Fault(FaultKind.LINK_LOST, f"HOLD not acknowledged: {e}; the bridge's "
                                                         f"failsafe stops the wheels"))
        self._report(fault, final=True)

    # ---------------------------------------------------------------- the cycle
    def _cycle(self, period: float, send: bool = True) -> None:
        """One servo's telemetry asked for, then sleep to the cycle's deadline (schedule.py:
        one period after the last one's, so the rate does not drift), what arrived checked."""
        deadline = self.schedule.next(self._now(), period)
        if self._next_read < self.n_joints:
            self._goal_at_read[self._next_read] = self.goal.flat[self._next_read]
        self.link.request_telemetry([self._next_read])
        self._asked_at[self._next_read] = self.link.clock.now()
        self._next_read = (self._next_read + 1) % self.n_servos
        self.link.sleep(max(0.0, deadline - self._now()))
        now = self._now()
        self.schedule.started(now)
        self.odometry += self._odometry_speed() * (now - self._last_t)
        self._last_t = now
        fault = self._check_arrivals()
        if self._phase not in (PhaseName.CONNECT, PhaseName.CHECK):
            self.feel = self.sense.feel(now, self.link.servos, self.goal, self._rise_sine,
                                        moving=self._phase in SHAPE_PHASES and not self._loop_live)
            if self.loop is not None and self._phase in LOOP_PHASES and self._loop_live:
                if self._sent_goal is None:  # the goals the bridge holds: the last ones sent
                    self._sent_goal = goal_positions(self.robot, self.goal)
                self.loop.step(now, self.feel)
                self.goal = self.loop.goals()
        self._thermal_watch()
        if fault is not None and self._heat_way_down(fault):
            fault = None
        if fault is None:
            fault = self.monitor.check(now, self._phase, self.link.servos, self.odometry, self.goal)
            if fault is not None and fault.kind in (FaultKind.DEFORMING, FaultKind.SLIPPING) and \
                    self._coming_down_for_heat():
                self._note(fault)  # holding would heat it on to the alarm
                fault = None
        height_fault = self._height_check(now)
        fault = fault or height_fault
        self._report(fault)
        if fault is not None:
            raise _Stop(fault)
        self._check_stop()

    def _check_arrivals(self) -> Fault | None:
        if self.link.failsafe_events > self._failsafes:
            self._failsafes = self.link.failsafe_events
            return Fault(FaultKind.FAILSAFE, f"bridge failsafe tripped during {self._phase}: it heard "
                                     f"nothing from the host for its watchdog time and stopped the wheels")
        for index, state in list(self.link.servos.items()):
            if self._seen.get(index) == state.time:
                continue
            self._seen[index] = state.time
            fault = servo_fault(state, self.limits, self.robot.servo_name(index), self.robot.servo_ids[index])
            if fault is not None and fault.kind == FaultKind.OVERLOAD and not state.error and \
                    self._coming_down_for_heat():
                continue  # coming down for the heat (see _heat_way_down)
            if fault is not None and fault.kind == FaultKind.OVERLOAD and not state.error:
                # A load above the threshold must hold over two readings of the servo: a
                # wheel starting from rest saturates its motor for a few ms (93 % for one
                # reading on the twin), a coil that is really overloaded stays so.
                if index not in self._over:
                    self._over.add(index)
                    continue
            else:
                self._over.discard(index)
            if fault is not None:
                return fault
        return None

    def _thermal_watch(self) -> None:
        """Feed the observer what arrived; on a pole, while climbing up or holding, decide
        whether the servo nearest its limit still leaves time to come down (then
        `_turn_back` says why not, and the climb or hold ends there)."""
        for index, state in list(self.link.servos.items()):
            if state.answered and self._thermal_fed.get(index) != state.time:
                self._thermal_fed[index] = state.time
                self.thermal.update(index, state.time, state.temperature,
                                    state.torque / STALL_TORQUE_NM, state.voltage)
                self.supply.update(state.time, state.voltage)
        now = self.link.clock.now()
        if now < self._next_forecast or self._turn_back is not None:
            return
        self._next_forecast = now + THERMAL_EVERY_S
        if not self._on_the_way_up():
            return
        f = self.thermal.forecast(now)
        down = self.odometry / self.plan.speed
        need = THERMAL_FACTOR * down + THERMAL_RESERVE_S
        if not self._relaxed and self._relax is None and f.seconds < max(RELAX_FACTOR * need, RELAX_HORIZON_S):
            reason = (f"{self.robot.servo_name(f.index)} would reach its {self.thermal.limit[f.index]:g} °C limit in "
                      f"{format_duration(f.seconds)} (case {f.case:.0f} °C, winding ~{f.winding:.0f} °C), at "
                      f"{self._now():.0f} s")
            if self.loop is not None and self._loop_live:
                # the squeeze loop already holds the grip at its need (ΣN on 1.2 · W / (μ · use)): nothing
                # to lower, and a shape of the guard's own would fight it; no pause of the wheels for it
                self._relaxed = True
                self.result.thermal_actions.append(f"{reason}: the squeeze loop already holds "
                                                   f"{self.loop.squeeze * 1e3:.1f} mm, what the grip needs")
                return
            self._relax = reason
            return
        why = None
        if f.seconds < need:
            why = (f"{self.robot.servo_name(f.index)} would reach its {self.thermal.limit[f.index]:g} °C limit in "
                   f"{format_duration(f.seconds)} (case {f.case:.0f} °C, winding ~{f.winding:.0f} °C)")
        elif (v := self.supply.forecast(now, self._supply_floor)).seconds < need:
            why = v.text()  # held below it, the robot could not come down any more
        if why is not None:
            self._turn_back = (f"{why}; coming down {self.odometry:.2f} m takes {format_duration(down)}: "
                               f"descending now, at {self._now():.0f} s")

    def _on_the_way_up(self) -> bool:
        """Climbing, or holding where the climb reached, on the pole above its foot."""
        up = self._phase == PhaseName.CLIMB or (self._phase == PhaseName.HOLD and self.result.reached
                                                 and not self.result.faults)
        return up and self.odometry >= THERMAL_MIN_HEIGHT

    def _coming_down_for_heat(self) -> bool:
        """Descending because a servo runs hot: a load above the threshold (without a servo
        error), a deforming coil or wheels that carry less than the weight (the wound-up coil
        drags on the pole as the wheels drive it down) do not stop it, since holding would heat
        it on to its alarm; the descent winds the coil up as the climb does
        (sim/physics/README.md). A slide the height sensor measures still stops it."""
        return self._phase == PhaseName.DESCEND and self._turn_back is not None

    def _note(self, fault: Fault) -> None:
        """A fault the descent for the heat goes on through: said once per kind and servo."""
        key = (fault.kind, fault.servo_id)
        if key not in self._noted:
            self._noted.add(key)
            self.result.thermal_actions.append(f"{fault.message}: still descending")

    def _heat_way_down(self, fault: Fault) -> bool:
        """A servo hotter than the health limit on the pole: holding there only heats it on to
        its alarm (torque off: a fall), so the robot comes down instead (and see
        _coming_down_for_heat). True when the fault is taken so."""
        if fault.kind != FaultKind.TEMPERATURE:
            return False
        if self._phase == PhaseName.DESCEND and self.odometry >= THERMAL_MIN_HEIGHT:
            self._note(fault)
            return True
        if self._on_the_way_up():
            if self._turn_back is None:
                self._turn_back = f"{fault.message}: descending now, at {self._now():.0f} s"
            return True
        return False

    def _present(self) -> np.ndarray:
        q = np.full(self.n_joints, np.nan)
        for index, state in self.link.servos.items():
            if index < self.n_joints:
                q[index] = state.position
        return q.reshape(-1, 3)

    def _settled(self, allowance: np.ndarray | float = 0.0) -> bool:
        """Every joint within the settle tolerance (plus `allowance` rad per axis) of its goal."""
        err = np.abs(self._present() - self.goal)
        return bool(np.all(err <= self.plan.settle_tolerance + allowance))

    def _command_wheels(self, speed: float, trim: bool = False) -> None:
        """`trim`: a small correction of a running speed (the height's closing), after which the
        wheels' samples stay fresh: only a new speed makes older samples count as commanded."""
        if (speed != self.wheel_cmd and not trim) or self._wheel_cmd_at == -math.inf:
            try:
                self._wheel_cmd_at = self.link.clock.now()
            except Exception:  # a dead port: the command time is unknown, and nothing is measured
                self._wheel_cmd_at = math.inf
        self.wheel_cmd = speed

    def _wheel_meas(self) -> float:
        """Mean wheel speed, rad/s. Round-robin telemetry reaches each wheel only every
        n_servos cycles, so a wheel whose latest sample was asked for before the wheel
        command last changed counts at the commanded speed (the RX-28 reaches it in a
        few ms): its stale sample would make the odometry lag the robot when it starts
        (the climb overshot by 5 mm) and run on after a hold."""
        speeds = []
        for i in self.robot.wheel_indices:
            state = self.link.servos.get(i)
            asked = self._asked_at.get(i, -math.inf)
            fresh = state is not None and asked >= self._wheel_cmd_at and state.time >= asked
            speeds.append(state.speed if fresh else self.wheel_cmd)
        return float(np.mean(speeds)) if speeds else 0.0

    def _odometry_speed(self) -> float:
        return self._wheel_meas() * self.robot.wheel_radius * self._rise_sine

    def _report(self, fault: Fault | None, *, final: bool = False) -> None:
        """Hand the cycle to the observer. In a fault hold (`final`) the robot is already
        held: an observer that fails there is recorded, not raised."""
        if self.observer is None:
            return
        if final:
            try:
                self._report(fault)
            except Exception as e:  # noqa: BLE001 - the hold is sent; record why output stopped
                self.observer = None
                self.result.faults.append(Fault(FaultKind.OUTPUT, f"output failed in hold: {type(e).__name__}: {e}"))
            return
        states = list(self.link.servos.values())
        self.observer(Cycle(
            t=self._now(), phase=self._phase, wheel_cmd=self.wheel_cmd,
            wheel_meas=self._wheel_meas(), odometry=self.odometry,
            odometry_speed=self._odometry_speed(), joint_goal=self.goal.copy(),
            joint_present=self._present(),
            joint_error=self._present() - self._goal_at_read.reshape(-1, 3),
            load_max=max((abs(s.torque) / STALL_TORQUE_NM for s in states), default=math.nan),
            voltage_min=min((s.voltage for s in states), default=math.nan),
            temp_max=max((s.temperature for s in states), default=math.nan),
            fault=fault, grip=self.feel, squeeze=self._squeeze_now(),
            height=self._height(),
            height_sigma=self.height.sigma if self.height is not None else math.nan,
            height_source=self.height.source if self.height is not None else HeightSource.ODOMETRY,
            range_height=self.height.measured if self.height is not None else math.nan,
        ))

    def _squeeze_now(self) -> float:
        if self.loop is not None and self._loop_live:
            return self.loop.squeeze
        return self.plan.squeeze if self._phase not in (PhaseName.CONNECT, PhaseName.CHECK,
                                                         PhaseName.WRAP) else math.nan

