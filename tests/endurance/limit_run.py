"""A run to the temperature limit on the twin, for the predicted-against-measured times:
the paper's robot climbs towards `height` with the climb's default squeeze loop and holds
there with the thermal guard off, until a servo's alarm shuts it down. Ground truth is the
twin's own case and winding nodes (not the sensor's whole degrees); the predictions are the
planner's (before the run, from the regulated grip's torques) and the observer's forecasts
(during it, from the measured loads)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from helisnake.controller.climber import THERMAL_EVERY_S, Climber, ClimbPlan
from helisnake.controller.health import HealthLimits
from helisnake.link import BridgeClient
from helisnake.model import thermal
from helisnake.model.grip import Surface
from helisnake.model.robot import default_robot
from helisnake.planner import Endurance, endurance, plan, plan_grip
from helisnake.sim.port import simulated

PHI = math.radians(15.0)
POLE = 0.145
SPEED = 1.0 / 60.0


@dataclass
class LimitRun:
    planned: Endurance  # the planner's, for the climb's own squeeze loop
    climb_start: float  # s of the run
    case_s: float  # s from the climb's start until a plant case crossed the limit (the alarm's node)
    winding_s: float  # ... a plant winding
    hottest: int  # table index of the servo whose case crossed first
    forecasts: list[tuple[float, float, int]]  # (s from the climb's start, forecast alarm s from it, servo)
    faults: list[str]
    rows: list[tuple]  # (t, phase, height, case (n,), winding (n,), observer winding (n,), supply V, shut down)
    result: object


def run_to_the_limit(height: float, ambient: float, hold: float = 1800.0) -> LimitRun:
    robot = default_robot()
    helix = plan(robot, PHI, pole_diameter=POLE).helix
    g = plan_grip(robot, helix, Surface())
    planned = endurance(robot, g.strained, SPEED, height, ambient=ambient, radius=helix.radius, loop=True)
    rows, forecasts, crossed = [], [], {}
    with BridgeClient.open(f"sim://?plant=physics&ambient={ambient:g}", robot, connect=False) as link:
        twin = simulated(link.port).plant
        p = ClimbPlan(POLE, PHI, SPEED, height, squeeze=g.squeeze, compliance_slope=g.slope, hold_time=hold,
                      ambient=ambient)
        # unguarded: the observer watches and forecasts but never acts, and no health limit
        climber = Climber(link, robot, p, limits=HealthLimits(max_temperature=thermal.TEMP_LIMIT_MAX),
                          grip=g.analysis)
        climber._on_the_way_up = lambda: False
        last = [-math.inf]

        def observe(c):
            st = twin.state
            for node, temps in (("case", st.case_c), ("winding", st.winding_c)):
                if node not in crossed and np.max(temps) >= thermal.DEFAULT_TEMP_LIMIT_C:
                    crossed[node] = (c.t, int(np.argmax(temps)))
            if c.t - last[0] < THERMAL_EVERY_S:
                return
            last[0] = c.t
            now = link.clock.now()
            w, _ = climber.thermal.estimates(now)
            rows.append((c.t, c.phase, st.height, st.case_c.copy(), st.winding_c.copy(), w, st.supply_v, st.torque_off))
            if c.phase in ("climb", "hold") and "case" not in crossed:
                f = climber.thermal.forecast(now)
                forecasts.append((c.t, c.t + f.seconds, f.index))
        climber.observer = observe
        result = climber.run()
    start = next(ph.start_s for ph in result.phases if ph.name == "climb")
    case_t, hot = crossed.get("case", (math.inf, -1))
    return LimitRun(planned, start, case_t - start, crossed.get("winding", (math.inf, -1))[0] - start, hot,
                    [(t - start, a - start, i) for t, a, i in forecasts], [f.message for f in result.faults],
                    rows, result)


def forecast_at(run: LimitRun, share: float) -> tuple[float, float, int]:
    """The observer's forecast made when `share` of the measured time had passed."""
    return min(run.forecasts, key=lambda f: abs(f[0] - share * run.case_s))
