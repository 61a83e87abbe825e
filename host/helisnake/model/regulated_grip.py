"""The grip the closed-loop squeeze holds: its normal-force target, and the torques it costs.

The climb's squeeze loop (controller/squeeze.py) drives the commanded squeeze until the
felt normal force is N* = LOOP_MARGIN · W / (μ · FRICTION_USE) (model/grip.py's need,
with a margin): the joints then hold what that force costs, whatever squeeze the plan
started from. So a forecast of the climb's heat (the planner's endurance) must take the
torques of the grip at N*, not at the planned squeeze: on the paper's pole the plan's
2.5 mm at slope 4 presses 89 N, twice N* (52 N), and its worst joint sits at 0.90 of stall
where the regulated grip holds 0.59 (model figures).

The grip analysis' normal force is linear in the squeeze beyond the surface's give and
the coil's straddle (grip.analyse: ΣN = k C s_eff), so two analyses a millimetre apart
give the line, and the squeeze for any force.
"""

from __future__ import annotations

from helisnake.model import grip
from helisnake.model.robot import Robot

# on the need W/(μ·use): the margin the squeeze loop holds (at 1.2 the twin's coil slid 10 mm
# settling on a 0.12 m pole and climbed at half speed)
LOOP_MARGIN = 1.2
_PROBE = 1e-3  # m, the second analysis' extra squeeze


def loop_target(analysis: grip.GripAnalysis) -> float:
    """N: the normal force the squeeze loop regulates the grip to."""
    return LOOP_MARGIN * analysis.normal_required


def squeeze_for(robot: Robot, radius: float, analysis: grip.GripAnalysis, normal: float) -> float:
    """m: the squeeze at which the grip of `analysis` (coil radius `radius`, m) presses
    `normal` N, by the analysis' linear law (never below 0)."""
    more = grip.analyse(robot, analysis.pitch, radius, grip.Surface(analysis.mu), analysis.squeeze + _PROBE,
                        analysis.stiffness, analysis.mass, grip.squeeze_profile(robot.links - 1))
    per_m = (more.normal_available - analysis.normal_available) / _PROBE
    if per_m <= 0:
        return analysis.squeeze
    return max(0.0, analysis.squeeze - (analysis.normal_available - normal) / per_m)


def regulated(robot: Robot, radius: float, analysis: grip.GripAnalysis) -> grip.GripAnalysis:
    """The grip analysis at the squeeze the loop settles on (its normal force loop_target),
    so its joint torques are the ones the regulated grip holds."""
    s = squeeze_for(robot, radius, analysis, loop_target(analysis))
    return grip.analyse(robot, analysis.pitch, radius, grip.Surface(analysis.mu), s, analysis.stiffness,
                        analysis.mass, grip.squeeze_profile(robot.links - 1))
