"""The pole measured by feel: the wrap closes until the joints feel the pole, and the coil
they are pressed into says its diameter.

A diameter typed in is a guess (a tape round a painted pole, the wrong pole of two); the
joints know better once they touch it. So the wrap does not drive straight to the coil of
the given diameter. It closes fast to a coil wider than any pole it may meet (the given
diameter plus half, or the widest the robot can coil plus its margin, whichever is less),
then slowly (FEEL_SPEED at the joints) down to the tightest coil the robot can hold, and
stops where the grip estimator (grip_sense.py) feels contact: the wheels' normal force
ΣN above CONTACT_SHARE of the robot's weight, or a joint past the squeeze loop's torque
share. With the goals standing there for a round of the servos, the joints' present
angles are fitted by a helix (model/grip_feel.py) and the pole's diameter is 2 (R − wheel
offset). Then:

- no contact down to the tightest coil: the pole is too thin for this robot (refused);
- contact on a coil the fit cannot call a coil round a pole, or wider than the robot
  can hold: too thick (refused, with the diameter where the closing coil touched it);
- a diameter given more than REACH + FEEL_ERROR off the measured one: refused, the measured value
  named (within it the climb goes on, planned on the measured diameter, and the squeeze
  loop follows what is left, and a taper);
- else the climb is planned again on the measured diameter (`replan`: the planner's
  checks and the grip analysis, as before any motion) and the grip starts from its coil.

Every refusal is a POLE fault before the wheels turn: hold, torque on, joints holding.

A descent without a diameter (PoleFeelingDescender) starts where a climb left the robot,
pressed round its pole: the check phase's readings are fitted, and the descent is planned
on that pole.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from functools import lru_cache

import numpy as np

from helisnake.controller.climber import CheckFailed, Climber, ClimbPlan, _Stop
from helisnake.controller.descend import Descender
from helisnake.controller.health import Fault, FaultKind
from helisnake.controller.phases import PhaseName
from helisnake.controller.schedule import beside_the_loop
from helisnake.controller.shape import ShapeTrajectory, helix_joint_angles, shape_trajectory
from helisnake.controller.squeeze import TORQUE_SHARE
from helisnake.errors import HelisnakeError
from helisnake.model import grip_feel
from helisnake.model.dynamics import G
from helisnake.model.grip import GripAnalysis
from helisnake.model.robot import Robot
from helisnake.planner import plan
from helisnake.servo.dxl import DEFAULT_SLOPE

# A given diameter this far off the felt one is the squeeze loop's to follow (the climb is
# planned on the felt one); further off, the robot is not on the pole the user means.
REACH = 0.10
FEEL_ERROR = 0.03  # the felt diameter's own error, at most (tests/pole: 1 % on the twin): a given one
# is refused beyond REACH + FEEL_ERROR off it
WIDE_MARGIN = 0.15  # the fast part stops this much wider than the widest pole the robot can coil ...
GIVEN_MARGIN = 0.35  # ... or than the given diameter: a pole given a quarter too thin is met slowly too
FEEL_SPEED = math.radians(2.0)  # rad/s at the joints while the pole may be touched
# the joints' compliance slope while feeling: the servos' power-up one, written in the check (a
# climb before may have left its grip's in their RAM), which the estimator's slope is. A given
# diameter's grip slope there (8 for 0.1595 m) made sim://'s plant feel nothing down to the
# thinnest pole, and on the twin the climb after it rose 36.2 of 40.2 mm (38.7 felt at this one).
FEEL_SLOPE = DEFAULT_SLOPE
CONTACT_SHARE = 0.15  # ΣN felt, of the robot's weight, that is contact (moving joints read ±1 N without)
CONTACT_READINGS = 2  # cycles in a row it must be felt (a single reading is not a pole)
STAND_S = 0.1  # s after a whole round of the servos with the goals still, before the fit
REFITS = 4  # fits of the coil after the first, at most
REFIT_TOLERANCE = 0.2e-3  # m: two fits this close are the pole
POLE_GRID = np.arange(0.02, 1.0, 0.0025)  # m, the diameters the robot's range is sought on


@lru_cache(maxsize=32)
def pole_range(robot: Robot, pitch: float) -> tuple[float, float]:
    """(thinnest, thickest) pole diameter (m) the planner lets this robot coil round at
    pitch φ: a whole turn, within the joint limits, bodies clear (planner.plan).
    HelisnakeError when it can coil none."""
    ok = []
    for d in POLE_GRID:
        try:
            plan(robot, pitch, pole_diameter=float(d))
        except HelisnakeError:
            continue
        ok.append(float(d))
    if not ok:
        raise HelisnakeError(f"{robot.source}: at a pitch of {math.degrees(pitch):g}° the robot coils round no pole "
                             f"from {POLE_GRID[0]:g} to {POLE_GRID[-1]:g} m")
    return ok[0], ok[-1]


def curvature(robot: Robot, diameter: float) -> float:
    """1/m: the coil's centre-line curvature on a pole of this diameter."""
    return 1.0 / (0.5 * diameter + robot.wheel_offset)


def diameter_of(robot: Robot, kappa: float) -> float:
    """m: the pole a coil of curvature κ would hold."""
    return 2.0 * (1.0 / kappa - robot.wheel_offset)


def judge(measured: float, given: float | None, thinnest: float, thickest: float) -> str | None:
    """The refusal of a felt pole, in one line; None when the climb may go on."""
    if measured > thickest:
        return (f"pole measured: {measured:.4g} m, thicker than the {thickest:.4g} m this robot can coil "
                f"round at this pitch")
    if measured < thinnest:
        return f"pole measured: {measured:.4g} m, thinner than the {thinnest:.4g} m this robot can close on"
    if given is not None and abs(given / measured - 1.0) > REACH + FEEL_ERROR:
        return (f"pole measured: {measured:.4g} m, but --pole-diameter says {given:.4g} m "
                f"({100 * (given / measured - 1):+.0f} %, more than the ±{100 * REACH:.0f} % the squeeze "
                f"loop follows): check the pole, or leave --pole-diameter out to climb the one measured")
    return None


Replan = Callable[[float], tuple[ClimbPlan, GripAnalysis | None]]


class PoleFeelingClimber(Climber):
    """A Climber whose wrap closes by feel (see the module). `given`: the diameter the user
    gave (m), or None; `replan(d)` plans the climb on the measured diameter d, or raises
    HelisnakeError (its message is the refusal). The plan it is built with is provisional:
    only its pitch, speeds and rates count before the pole is felt; a given diameter's grip
    (its compliance slope, its analysis) waits for the measured pole's."""

    def __init__(self, *args, given: float | None, replan: Replan, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        # the wrap feels at FEEL_SLOPE, written in the check: not the given diameter's grip slope
        self._set_plan(dataclasses.replace(self.plan, compliance_slope=FEEL_SLOPE), None)
        self.given, self.replan = given, replan
        r, pitch = self.robot, self.plan.pitch
        self.thinnest, self.thickest = pole_range(r, pitch)
        wide = self.thickest * (1.0 + WIDE_MARGIN)
        if given is not None:
            wide = min(wide, given * (1.0 + GIVEN_MARGIN))
        self.widest_felt = wide
        speed = self.plan.wrap_speed
        k_wide, k_tight = curvature(r, wide), curvature(r, self.thinnest)
        self.approach = shape_trajectory(r, pitch, 0.0, k_wide, speed, what="wrap")
        self.closing = shape_trajectory(r, pitch, k_wide, k_tight, min(speed, FEEL_SPEED), what="wrap")
        # each trajectory's curvature is linear in its path parameter: (trajectory, κ from, κ to)
        self._families = ((self.approach, 0.0, k_wide), (self.closing, k_wide, k_tight))
        self.measured = math.nan  # m, the pole felt
        self.weight = (r.links * r.link_mass) * G  # N
        self._felt = 0

    def _connect_and_check(self, goals: list[np.ndarray]) -> None:
        super()._connect_and_check(goals + [self.closing.final])

    def _touching(self) -> bool:
        # while feeling, only the joints are read (a round of 18, not 25: the feel lags less)
        if self._next_read >= self.n_joints:
            self._next_read = 0
        f = self.feel
        if f is None:
            return False
        hard = f.torque_share > TORQUE_SHARE
        self._felt = self._felt + 1 if f.normal_force >= CONTACT_SHARE * self.weight else 0
        return hard or self._felt >= CONTACT_READINGS

    def _wrap(self) -> None:
        touched = self._shape(PhaseName.WRAP, self.approach, until=self._touching)
        touched = touched or self._shape(PhaseName.WRAP, self.closing, until=self._touching)
        if not touched:
            raise _Stop(Fault(FaultKind.POLE, f"no contact down to {self.thinnest:.4g} m: the pole is thinner "
                                              f"than this robot can close on (or it is not in the coil)"))
        contact_goal = self.goal.copy()
        self._stand()
        d = self._fit(contact_goal)
        # The goals that felt the pole overshoot it (the feel lags by up to a round of the
        # servos) and press the coil into it: the fit read 1–2 mm thin. Standing on the last
        # fit's coil the joints press less, and the next fit reads nearer the pole (on the twin
        # −1.3 %, −0.8 %, −0.5 %): until two fits agree within REFIT_TOLERANCE.
        for _ in range(REFITS):
            if not self.thinnest <= d <= self.thickest:
                break
            self._move_to(curvature(self.robot, d))
            self._stand()
            d, last = self._fit(self.goal), d
            if abs(d - last) < REFIT_TOLERANCE:
                break
        self.measured = d
        why = judge(d, self.given, self.thinnest, self.thickest)
        if why is None:
            try:
                self._replan(d)
            except HelisnakeError as e:
                why = f"pole measured: {d:.4g} m: {e}"
        if why is not None:
            raise _Stop(Fault(FaultKind.POLE, why))
        # to the measured pole's coil at the servos' own soft slope; only then the grip's slope
        # (written on goals that overshoot the pole it would press a joint to stall)
        self._move_to(curvature(self.robot, d))
        if self.plan.compliance_slope is not None:
            problems = self._set_compliance(self.plan.compliance_slope)
            if problems:
                raise _Stop(Fault(FaultKind.SERVO_ERROR, "; ".join(problems)))

    def _replan(self, d: float) -> None:
        """The climb planned again on the pole measured, d m, and the coil and the loop set on
        it: 0.1–0.2 s of planning, so beside the loop, the link kept alive (schedule.py), the
        goals standing where the wrap stopped."""
        def standing(period: float) -> None:  # the goals where the wrap stopped, every cycle
            self.link.update(self.goal, 0.0)
            self.link.sleep(period)

        beside_the_loop(self.link.clock, lambda: self._set_plan(*self.replan(d)), standing,
                        1.0 / self.plan.shape_rate)

    def _move_to(self, kappa: float) -> None:
        """From the goals now to the wrap's coil of curvature κ, at the feeling speed."""
        to = helix_joint_angles(self.robot, self.plan.pitch, kappa)
        step = float(np.max(np.abs(to - self.goal)))
        duration = max(0.5, 1.02 * 15.0 / 8.0 * step / FEEL_SPEED)
        self._shape(PhaseName.WRAP, ShapeTrajectory(np.array([0.0, 1.0]), np.stack([self.goal, to]),
                                                    duration, 15.0 / 8.0 * step / duration))

    def _stand(self) -> None:
        """The goals still where the pole was felt, for a round of every servo and STAND_S."""
        t_end = self._now() + self.n_servos / self.plan.shape_rate + STAND_S
        while self._now() < t_end:
            self.link.update(self.goal, 0.0)
            self._cycle(1.0 / self.plan.shape_rate)

    def _fit(self, contact_goal: np.ndarray) -> float:
        """m: the pole the standing joints are pressed round; where no coil round a pole
        fits them (less than a turn: a pole too thick), the pole the goals touched."""
        present = self._present()
        kappa = self._curvature_of(contact_goal)
        try:
            radius, _ = grip_feel.held_coil(self.robot, present, 1.0 / kappa, self.plan.pitch)
        except HelisnakeError:
            return diameter_of(self.robot, kappa)
        return grip_feel.pole_diameter(self.robot, radius)

    def _curvature_of(self, goal: np.ndarray) -> float:
        """1/m: the curvature of the closing's coil nearest these goals."""
        best, kappa = math.inf, math.nan
        for traj, k0, k1 in self._families:
            off = np.max(np.abs(traj.q_grid - goal), axis=(1, 2))
            i = int(np.argmin(off))
            if off[i] < best:
                best, kappa = float(off[i]), k0 + float(traj.s_grid[i]) * (k1 - k0)
        return kappa


class PoleFeelingDescender(Descender):
    """A Descender that measures the pole it is coiled round (with no diameter given): after
    the check, the joints' readings are fitted, and `replan(d)` plans the descent on it; a
    coil that is round no pole the robot can hold is refused as the check."""

    def __init__(self, *args, replan: Replan, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.replan = replan
        self.measured = math.nan

    def _connect_and_check(self, goals: list[np.ndarray]) -> None:
        super()._connect_and_check(goals)
        present = self._present()

        def replanned() -> None:  # 0.1–0.2 s of planning: beside the loop, the link kept alive
            radius, _ = grip_feel.held_coil(self.robot, present, self.helix.radius, self.plan.pitch)
            self.measured = d = grip_feel.pole_diameter(self.robot, radius)
            self._set_plan(*self.replan(d))

        try:
            beside_the_loop(self.link.clock, replanned, self.link.sleep, 1.0 / self.plan.rate)
        except HelisnakeError as e:
            raise CheckFailed(f"check failed: the joints hold no coil round a pole this robot can descend: {e}") from None
        if self.plan.compliance_slope is not None:
            problems = self._set_compliance(self.plan.compliance_slope)
            if problems:
                raise CheckFailed("check failed:\n  " + "\n  ".join(problems))
