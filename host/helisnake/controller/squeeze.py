"""The closed-loop squeeze: the commanded coil radius driven so the felt normal force
tracks what the climb needs, within the joints' torque.

Open loop, the grip commanded a coil a few millimetres inside the pole and hoped the
compliance pressed hard enough; the force that gave depends on the deadband, punch and
placement (on the twin 0.3–0.7 of what model/grip.py predicts off its calibration
point). Here the squeeze s (the goals are the helix of radius R − s, each joint its
share of it, model.grip.squeeze_profile) is an integrator on the force error:

    ds/dt = (N* − ΣN_est) / (dN/ds) / TIME_CONSTANT,   |ds/dt| ≤ MAX_RATE,
    N* = LOOP_MARGIN · W / (μ · FRICTION_USE)        (model/regulated_grip.py's target),

with dN/ds the grip analysis' k C, ΣN_est from grip_sense.py (below half the target it
tightens at twice MAX_RATE). Telemetry reaches each joint once per round of the servos
(0.25 s at 100 Hz), so the loop is slow (TIME_CONSTANT 0.5 s), and the force and the
torque it judges are their means over that round.

The estimate is good to ~15 % while driving (the ΣN target of issue 16), so an error inside
BAND is no error: the loop acts once the force leaves BAND and until it is back within
SETTLE_BAND, and otherwise holds the squeeze. A loop that chased the estimate's noise moved
the goals a position unit at a time while the wheels drove; on the twin the squeeze then
sagged to 2.2–2.4 mm (the joints' peaks held it back), the plant's ΣN to 1.05 of the need,
and the wheels, pressed that little, skidded sideways under the coil's weight: the paper's
climb ran at −14.5 % (plant) where the same squeeze held still climbed at −4.2 % (both over
its first 0.08 m; over 0.3 m the wound coil costs the held squeeze −10.9 % too).

The joints come first. Driving winds the coil up: its two most pressed links (2 and 4 on the
paper's pole, half a turn apart) roll on helices ~1° apart, and the joints between them take
the difference (a roll joint from 1.0 to 2.6 N·m within a second on the twin) until the
wheels skid sideways and let it go. While the most loaded joint's duty is above TORQUE_SHARE
the squeeze loosens at MAX_RATE; it tightens again only once that duty is below
TORQUE_SHARE − SHARE_SPAN, so that it does not press the joints it just relieved back up to
the monitor's 0.8.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from helisnake.controller.grip_sense import GripFeel
from helisnake.controller.shape import helix_joint_angles
from helisnake.model.grip import GripAnalysis, coil_compliance
from helisnake.model.regulated_grip import loop_target
from helisnake.model.robot import Robot
from helisnake.planner import SQUEEZE_MAX

# of stall: the most the loop lets a joint hold. The monitor trips at 0.8; driving winds the
# leading joints up by 0.1–0.2 of stall within a round of the servos (at 0.7 the paper's climb
# left a pitch at 0.81 on the twin).
TORQUE_SHARE = 0.7
TIME_CONSTANT = 0.5  # s, the force error's integration time (k C overrates dN/ds: 0.3–0.7 on the twin)
MAX_RATE = 1.0e-3  # m/s, the squeeze's fastest change
AVERAGE_S = 0.25  # s, the estimate's running mean (a round of the servos)
BAND = 0.15  # of the target: the estimate's accuracy; the force is left alone inside it ...
SETTLE_BAND = 0.05  # ... and, once the loop acts, brought back within this
SHARE_SPAN = 0.1  # of stall: below TORQUE_SHARE by this, the joints have room to tighten


@dataclass(frozen=True)
class SqueezeState:
    squeeze: float  # m commanded
    target: float  # N, N*
    normal: float  # N, the running mean of ΣN_est
    limited: bool  # the joints' torque is what holds the squeeze back
    share: float = math.nan  # the most loaded joint's duty, a share of its stall


class SqueezeLoop:
    """For one coil: `radius` (m, the pole's coil), `pitch` (rad), the coil's goals at that
    radius, the grip analysis (its need and its k C) and the squeeze to start from."""

    def __init__(self, robot: Robot, radius: float, pitch: float, coil: np.ndarray,
                 profile: np.ndarray, grip: GripAnalysis, squeeze: float) -> None:
        self.robot, self.radius, self.pitch = robot, radius, pitch
        self.coil, self.profile = coil, np.asarray(profile, dtype=float)[:, None]
        self.target = loop_target(grip)
        # N per m of squeeze: the analysis' k C
        self.gain = grip.stiffness * coil_compliance(robot, pitch, radius, profile).normal_per_stiffness
        self.squeeze = squeeze
        # the loop corrects the plan, it does not replace it: at most twice its squeeze (+0.5 mm)
        self.max_squeeze = min(SQUEEZE_MAX, 2.0 * squeeze + 0.5e-3)
        self._seen: deque[tuple[float, float]] = deque()
        self._last_t: float | None = None
        self._acting = True  # the force is being brought back into SETTLE_BAND (not just inside BAND)
        self.state = SqueezeState(squeeze, self.target, math.nan, False)

    def goals(self) -> np.ndarray:
        """(n-1, 3) rad: the coil squeezed by the current squeeze."""
        tight = helix_joint_angles(self.robot, self.pitch, 1.0 / (self.radius - self.squeeze))
        return self.coil + self.profile * (tight - self.coil)

    def hold_from(self, goals: np.ndarray) -> float:
        """Start from the coil the joints already hold (`goals`, (n-1, 3) rad): the squeeze whose
        goals are nearest them (least squares, a few Newton steps), within the loop's range."""
        goals = np.asarray(goals, dtype=float)
        s, h = self.squeeze, 1e-4
        for _ in range(3):
            self.squeeze = s
            g0 = self.goals()
            self.squeeze = s + h
            slope = (self.goals() - g0) / h
            s = float(np.clip(s + np.sum((goals - g0) * slope) / np.sum(slope * slope), 0.0, self.max_squeeze))
        self.squeeze = s
        self.state = SqueezeState(s, self.target, math.nan, False)
        return s

    def step(self, t: float, feel: GripFeel) -> float:
        """Advance the loop to time t with the latest feel; the squeeze to command (m)."""
        dt = 0.0 if self._last_t is None else max(0.0, t - self._last_t)
        self._last_t = t
        self._seen.append((t, feel.normal_force))
        while self._seen and self._seen[0][0] < t - AVERAGE_S:
            self._seen.popleft()
        normal = float(np.mean([n for _, n in self._seen]))
        share = feel.torque_share  # a peak counts at once: the monitor trips on two readings over 0.8
        error = self.target - normal
        if abs(error) > BAND * self.target:
            self._acting = True
        elif abs(error) <= SETTLE_BAND * self.target:
            self._acting = False
        rate = 0.0
        if share > TORQUE_SHARE:
            rate = -MAX_RATE
        elif self._acting:
            fastest = MAX_RATE * (2.0 if normal < 0.5 * self.target else 1.0)  # far from it: close faster
            rate = float(np.clip(error / self.gain / TIME_CONSTANT, -fastest, fastest))
        # no tighter while the joints have no headroom left
        limited = share > TORQUE_SHARE or (rate > 0 and share > TORQUE_SHARE - SHARE_SPAN)
        if limited:
            rate = min(rate, 0.0)
        self.squeeze = float(np.clip(self.squeeze + rate * dt, 0.0, self.max_squeeze))
        self.state = SqueezeState(self.squeeze, self.target, normal, limited, share)
        return self.squeeze
