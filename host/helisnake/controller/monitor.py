"""Notice when the world disagrees with the plan, from what real servos report.

Only Present Position, Present Speed, Present Load and the error bits are used
(link ServoState), and the odometry the climber integrates from the wheel
speeds, so every check runs on hardware as it does on the twin. The Climber
calls `check` every cycle; a Fault ends the run in hold.

Each check names the FaultKind it raises:

- Progress (`no_progress`, drive phases): over every `window` the odometry must advance in the
  commanded direction by at least `min_progress` of the commanded speed, and a
  drive phase must end before its deadline, distance / speed · factor + margin.
- Wheel sign (`wheel_sign`): Present Load is the servo's inferred output (ROBOTIS: "an inferred
  value based on the internal output value", with the direction bit), so a
  wheel holding the coil on the pole pushes its link up along its own +x while
  climbing, holding and descending alike: statics gives Σ τ = W r_w sin φ over
  the wheels. The host decodes load and speed with the robot file's sign, so
  with a wrong sign odometry still looks right (speed is decoded with the same
  wrong sign) but the load points down, −x: the wheel is braking a descent the
  host takes for a climb. Standing on the pole before the climb (`settle`, where
  the load is the weight's share alone: driving, wheels that scrub against the
  pole push each other either way), a wheel whose decoded load points down by
  more than half its share of W r_w sin φ on consecutive samples is a wrong sign.
- Slipping (`slipping`) and weight (`overweight`): the wheels together carry Σ τ ≈ W r_w sin φ while the coil grips;
  a coil sliding down the pole loads them far less (friction, not the wheels,
  then decides). Driving, each motor also turns its gearbox against its friction
  (the robot file's `wheel.holding_friction_nm`): Present Load is the motor's output,
  so the sum is W r_w sin φ + n·f_g climbing and W r_w sin φ − n·f_g descending (on the
  twin +1.79 and −1.03 N·m for 0.38 of weight: judged without the drag, every descent
  looked like a coil the pole does not hold, at −270 %). With the drag taken off, less
  than `carry_min` of W r_w sin φ, every sample through a whole window, means the pole
  is not holding the robot. Standing still before the
  climb (`settle`) the sum is the weight's share alone (rolling and scrubbing
  add to it while driving), so there a quarter-second below `carry_min` of it
  is a coil the pole does not hold, and above `carry_max` a robot heavier than
  the plan.
- Shape (`deforming`, drive and hold): with the goal standing still, a joint whose present
  position strays from its goal beyond the grip analysis' deforming threshold
  (the error at which the axis' torque reaches stall) on consecutive samples
  means the coil is deforming.
- Stall (`stall`): a wheel commanded to turn that turns at less than `min_progress` of it
  while loaded beyond `stall_load` of stall torque on consecutive samples.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from helisnake.controller.health import Fault, FaultKind
from helisnake.controller.phases import DRIVE_PHASES, PhaseName
from helisnake.link import ServoState
from helisnake.model.dynamics import G
from helisnake.model.grip import GripAnalysis
from helisnake.model.robot import Robot
from helisnake.servo.dxl import STALL_TORQUE_NM

@dataclass(frozen=True)
class MonitorLimits:
    window: float = 2.0  # s, the progress and slipping window
    min_progress: float = 0.5  # share of the commanded speed odometry (and a wheel) must reach
    deadline_factor: float = 1.5  # a drive phase may take this many times distance / speed ...
    deadline_margin: float = 3.0  # s ... plus this
    sign_share: float = 0.5  # a wheel's load down its link beyond this share of its weight share
    carry_min: float = 0.25  # share of W r_w sin φ the wheels must carry together
    stall_load: float = 0.5  # share of stall torque a stalled wheel is loaded beyond
    samples: int = 2  # consecutive samples of one servo a per-servo fault needs
    carry_max: float = 1.6  # standing still: share of W r_w sin φ above which the robot is too heavy
    standing_for: float = 0.25  # s a standing-still carry check must persist (a round of the wheels)


class Monitor:
    """The world-disagrees checks for one climb (see the module docstring)."""

    def __init__(self, robot: Robot, pitch: float, grip: GripAnalysis | None = None,
                 limits: MonitorLimits | None = None) -> None:
        self.robot = robot
        self.limits = limits or MonitorLimits()
        self.n_joints = robot.n_joint_servos
        mass = grip.mass if grip is not None else robot.links * robot.link_mass
        # Σ τ over the wheels when the pole holds the coil, and one wheel's share
        self.carry = mass * G * robot.wheel_radius * math.sin(pitch)
        self.share = self.carry / robot.links
        # N·m the wheel motors spend turning their gearboxes, whichever way they drive
        self.drag = len(robot.wheel_indices) * robot.wheel_holding_friction
        self.threshold = grip.deforming_threshold if grip is not None else None
        self._phase: PhaseName | None = None
        self._seen: dict[int, float] = {}
        self._strikes: dict[tuple[str, int], int] = {}
        self._odo: deque[tuple[float, float]] = deque()
        self._drive_start = 0.0  # set by start_drive before any read (its mutants are equivalent)
        self._deadline = math.inf
        self._speed = 0.0  # m/s commanded along the pole (+ up)
        self._wheel_speed = 0.0  # rad/s commanded (read only driving, after start_drive: equivalent)
        self._low_carry_since: float | None = None
        self._phase_start = 0.0  # set by the first check() before any read (ditto)
        self._odd_carry_since: float | None = None

    def start_drive(self, t: float, wheel_speed: float, speed: float, distance: float) -> None:
        """A drive phase begins at t: wheels at `wheel_speed` rad/s, the coil at `speed` m/s
        along the pole (negative descends), `distance` m to go."""
        lim = self.limits
        self._drive_start = t
        self._deadline = t + abs(distance / speed) * lim.deadline_factor + lim.deadline_margin
        self._speed, self._wheel_speed = speed, wheel_speed
        self._odo.clear()
        self._low_carry_since = None

    def stop_drive(self) -> None:
        self._speed = self._wheel_speed = 0.0
        self._deadline = math.inf
        self._odo.clear()

    def check(self, t: float, phase: PhaseName, servos: Mapping[int, ServoState], odometry: float,
              goal: np.ndarray) -> Fault | None:
        """The first disagreement seen at time t in `phase`, or None. `servos` is the latest
        telemetry by table index, `odometry` the climb so far (m), `goal` the joint goals (n-1, 3)."""
        if phase != self._phase:
            self._phase, self._phase_start = phase, t
            self._strikes.clear()
            self._odd_carry_since = None
        fresh = [(i, s) for i, s in servos.items() if self._seen.get(i) != s.time and s.answered]
        for i, s in fresh:
            self._seen[i] = s.time
        driving = phase in DRIVE_PHASES and self._speed != 0.0
        if driving:
            fault = self._progress(t, odometry)
            if fault is not None:
                return fault
        if phase in DRIVE_PHASES or phase == PhaseName.SETTLE or (phase == PhaseName.HOLD
                                                                   and self.threshold is not None):
            fault = self._per_servo(fresh, goal, driving)
            if fault is not None:
                return fault
        if driving:
            return self._slipping(t, servos)
        if phase == PhaseName.SETTLE:
            return self._standing(t, servos)
        return None

    # ------------------------------------------------------------ checks
    def _progress(self, t: float, odometry: float) -> Fault | None:
        lim = self.limits
        if t > self._deadline:
            return Fault(FaultKind.NO_PROGRESS, f"{self._phase}: not done by its deadline "
                         f"({self._deadline - self._drive_start:.1f} s for the distance at the "
                         f"commanded speed × {lim.deadline_factor:g} + {lim.deadline_margin:g} s); "
                         f"odometry at {odometry:.3f} m")
        self._odo.append((t, odometry))
        # (`> 2` is an equivalent mutant: with two samples the second is this one, at t)
        while len(self._odo) > 1 and self._odo[1][0] <= t - lim.window:
            self._odo.popleft()
        t0, odo0 = self._odo[0]
        # not a whole window of this drive yet (start_drive empties the window, so every sample
        # in it is this drive's: a bound on the drive's start here was redundant, an equivalent mutant)
        if t0 > t - lim.window:
            return None
        done = (odometry - odo0) / (t - t0)
        if done / self._speed < lim.min_progress:
            return Fault(FaultKind.NO_PROGRESS, f"{self._phase}: odometry advanced {done * 60:+.3f} m/min "
                         f"over the last {t - t0:.1f} s, {done / self._speed:.0%} of the commanded "
                         f"{self._speed * 60:+.3g} m/min (at least {lim.min_progress:.0%} needed)")
        return None

    def _strike(self, what: str, index: int, hit: bool) -> bool:
        """Count consecutive hits of one check on one servo; True once there are enough."""
        key = (what, index)
        self._strikes[key] = self._strikes.get(key, 0) + 1 if hit else 0
        return self._strikes[key] >= self.limits.samples

    def _per_servo(self, fresh: list[tuple[int, ServoState]], goal: np.ndarray,
                   driving: bool) -> Fault | None:
        lim = self.limits
        flat_goal = goal.ravel()
        for i, s in fresh:
            name, sid = self.robot.servo_name(i), self.robot.servo_ids[i]
            if i < self.n_joints:
                if self.threshold is None:
                    continue
                err = s.position - flat_goal[i]
                limit = float(self.threshold[i % 3])
                if self._strike("shape", i, abs(err) > limit):
                    return Fault(FaultKind.DEFORMING, f"{name} is {math.degrees(err):+.1f}° off its "
                                 f"goal, beyond the {math.degrees(limit):.1f}° at which it reaches stall "
                                 f"holding the grip: the coil is deforming", sid)
                continue
            # judged standing still, where a wheel's load is its weight share alone: driving,
            # wheels that scrub against the pole push each other either way
            if self._phase == PhaseName.SETTLE and self._strike("sign", i, s.torque < -lim.sign_share * self.share):
                sign = self.robot.wheel_signs[i - self.n_joints]
                return Fault(FaultKind.WHEEL_SIGN, f"{name} pushes its link down the pole "
                             f"({s.torque:+.3f} N·m along its x, where holding the coil takes about "
                             f"{self.share:+.3f}): its sign in the robot file ({sign:+.0f}) is likely "
                             f"wrong", sid)
            if driving:
                slow = s.speed / self._wheel_speed < lim.min_progress
                loaded = abs(s.torque) > lim.stall_load * STALL_TORQUE_NM
                if self._strike("stall", i, slow and loaded):
                    return Fault(FaultKind.STALL, f"{name} stalls: {s.speed:+.2f} rad/s of the "
                                 f"commanded {self._wheel_speed:+.2f} under {abs(s.torque):.2f} N·m "
                                 f"({abs(s.torque) / STALL_TORQUE_NM:.0%} of stall)", sid)
        return None

    def _standing(self, t: float, servos: Mapping[int, ServoState]) -> Fault | None:
        """Wheels at 0 on the pole: together they hold the weight's share, W r_w sin φ."""
        lim = self.limits
        wheels = [s for i, s in servos.items() if i >= self.n_joints and s.answered
                  and s.time >= self._phase_start]
        if len(wheels) < self.robot.links:
            return None  # not every wheel read while standing yet
        carried = sum(s.torque for s in wheels)
        share = carried / self.carry
        if lim.carry_min <= share <= lim.carry_max:
            self._odd_carry_since = None
            return None
        if self._odd_carry_since is None:
            self._odd_carry_since = t
        if t - self._odd_carry_since < lim.standing_for:
            return None
        if share < -lim.carry_min:
            signs = sorted({f"{x:+.0f}" for x in self.robot.wheel_signs})
            return Fault(FaultKind.WHEEL_SIGN, f"standing on the pole the wheels push the coil down it "
                         f"({carried:+.3f} N·m together, where holding it takes {self.carry:+.3f}): "
                         f"the wheel signs in the robot file ({', '.join(signs)}) are likely wrong")
        if share < lim.carry_min:
            return Fault(FaultKind.SLIPPING, f"standing on the pole the wheels carry {carried:+.3f} N·m together, "
                         f"{share:.0%} of the {self.carry:.3f} N·m that holds the coil (W r_w sin φ): "
                         f"the pole is not holding the robot")
        return Fault(FaultKind.OVERWEIGHT, f"standing on the pole the wheels carry {carried:+.3f} N·m together, "
                     f"{share:.1f} times the {self.carry:.3f} N·m the planned {self.carry / self.share:.0f} "
                     f"links' weight needs: the robot is heavier than planned")

    def _slipping(self, t: float, servos: Mapping[int, ServoState]) -> Fault | None:
        wheels = [s for i, s in servos.items() if i >= self.n_joints and s.answered]
        if len(wheels) < self.robot.links:
            return None  # not every wheel read yet
        # the weight's part: the gearboxes' drag opposes the wheels' turning
        carried = sum(s.torque for s in wheels) - math.copysign(self.drag, self._wheel_speed)
        if carried >= self.limits.carry_min * self.carry:
            self._low_carry_since = None
            return None
        if self._low_carry_since is None:
            self._low_carry_since = t
        if t - self._low_carry_since < self.limits.window:
            return None
        return Fault(FaultKind.SLIPPING, f"{self._phase}: the wheels carry {carried:+.3f} N·m together "
                     f"beyond their gearboxes' {self.drag:.2f} N·m of drag, {carried / self.carry:.0%} "
                     f"of the {self.carry:.3f} N·m that holds the coil (W r_w sin φ), for "
                     f"{t - self._low_carry_since:.1f} s: the pole is not holding the robot")
