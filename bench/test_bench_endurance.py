"""Long runs on the twin, faster than real time: heat, charge and what the controller does.

- hold: the paper's climb to 0.1 m, then a hold asked for 30 minutes, the thermal guard on;
- alarm: the paper's robot climbing towards 3 m and holding there with the guard off (the
  squeeze loop on, as the climb's default), until a servo's alarm shuts it down: the
  measured time to the limit (ground truth, the twin's case node) against the planner's
  prediction and the observer's time left, within 15 %; the same for a hold at 0.1 m;
- climb: a climb asked for 3 m (more than the planner accepts: the Python API does not ask
  it), the guard on, at the fixed 1 m/min and at `--speed auto`.

Each prints each servo's case temperature over time (the hottest's curve), the observer's
error against the twin's winding, the battery voltage and the controller's actions, and
writes a figure (temperatures and voltage against time, limits drawn) to build/bench/.
"""

import math
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from helisnake.controller.climber import Climber, ClimbPlan
from helisnake.controller.health import HealthLimits
from helisnake.link import BridgeClient
from helisnake.model import thermal
from helisnake.model.grip import Surface
from helisnake.model.robot import default_robot
from helisnake.planner import endurance, plan, plan_grip
from helisnake.sim.port import simulated
from helisnake.viz.report import endurance_figure

from tests.endurance.limit_run import SPEED, forecast_at, run_to_the_limit

pytest.importorskip("mujoco")

PHI = math.radians(15.0)
OUT = Path("build/bench")
SAMPLE_S = 1.0  # s between the samples the report keeps


def fly(height, hold, guard=True, ambient=thermal.DEFAULT_AMBIENT_C, auto=False):
    robot = default_robot()
    g = plan_grip(robot, plan(robot, PHI, pole_diameter=0.145).helix, Surface())
    rows = []
    wall = time.perf_counter()
    with BridgeClient.open(f"sim://?plant=physics&ambient={ambient:g}", robot, connect=False) as link:
        twin = simulated(link.port).plant
        p = ClimbPlan(0.145, PHI, 1 / 60, height, squeeze=g.squeeze, compliance_slope=g.slope, hold_time=hold,
                      ambient=ambient, auto_speed=auto)
        # unguarded: no observer, and no health temperature limit to come down at either
        limits = None if guard else HealthLimits(max_temperature=thermal.TEMP_LIMIT_MAX)
        climber = Climber(link, robot, p, limits=limits, grip=g.analysis)
        if not guard:
            climber._on_the_way_up = lambda: False  # the observer watches but never acts
        last = [-math.inf]
        forecasts = []

        def observe(c):
            if c.t - last[0] < SAMPLE_S:
                return
            last[0] = c.t
            st = twin.state
            w, _ = climber.thermal.estimates(link.clock.now())
            if c.phase == "hold" and not forecasts:
                forecasts.append((c.t, climber.thermal.forecast(link.clock.now())))
            rows.append((c.t, c.phase, st.height, st.case_c, st.winding_c, w, st.supply_v, st.torque_off))
        climber.observer = observe
        result = climber.run()
        last[0] = -math.inf
        observe(SimpleNamespace(t=result.end, phase="end"))  # the state the run ended in
    wall = time.perf_counter() - wall
    fly.forecast = forecasts[0] if forecasts else None
    return robot, g, result, rows, wall


def report(name, robot, result, rows, wall, limit=thermal.DEFAULT_TEMP_LIMIT_C):
    t = np.array([r[0] for r in rows])
    case = np.array([r[3] for r in rows])
    wind = np.array([r[4] for r in rows])
    obs = np.array([r[5] for r in rows])
    volts = np.array([r[6] for r in rows])
    err = np.abs(obs - wind) if np.isfinite(obs).any() else np.full_like(wind, np.nan)
    holding = np.array([r[1] == "hold" and r[2] > 0.05 for r in rows])
    hot = int(np.argmax(np.max(wind, axis=0)))
    print(f"\nbench-endurance {name}: {t[-1]:.0f} s simulated in {wall:.0f} s wall "
          f"({t[-1] / wall:.1f}× real time); phases "
          + ", ".join(f"{p.name} {p.start_s:.0f} s" for p in result.phases))
    print(f"  hottest {robot.servo_name(hot)}: case " + " ".join(f"{x:.0f}" for x in case[::max(1, len(t) // 12), hot])
          + f" °C every {t[-1] / 12:.0f} s; peak case {case.max():.1f} °C, winding {wind.max():.1f} °C")
    if np.isfinite(err).any():
        print(f"  observer error against the twin's winding: max {np.nanmax(err):.2f} °C over the run, "
              f"{np.nanmax(err[holding]) if holding.any() else math.nan:.2f} °C holding on the pole")
    print(f"  battery {volts.max():.2f} → {volts[-1]:.2f} V (min {volts.min():.2f} V)")
    print(f"  alarm shutdowns: {sorted({i for r in rows for i in r[7]}) or 'none'}")
    for a in result.thermal_actions:
        print(f"  controller: {a}")
    for f in result.faults:
        print(f"  fault: {f.message}")
    OUT.mkdir(parents=True, exist_ok=True)
    events = [(p.start_s, p.name) for p in result.phases if p.name in ("grip", "descend", "hold")]
    fig = endurance_figure(t, case, wind, obs if np.isfinite(obs).any() else wind, volts, limit, list(robot.servo_labels), events,
                           f"helisnake bench-endurance: {name}")
    fig.savefig(OUT / f"endurance-{name}.png", dpi=80)
    return t, case, wind, err, holding


def test_bench_hold_30_minutes():
    robot, g, result, rows, wall = fly(0.1, 1800.0)
    t, case, wind, err, holding = report("hold", robot, result, rows, wall)
    assert not any(r[7] for r in rows), "no alarm shutdown in a run the planner accepted"
    assert np.nanmax(err[holding]) <= 3.0


@pytest.mark.parametrize("height", [3.0, 0.1], ids=["3 m", "0.1 m"])
def test_bench_time_to_the_limit_predicted_and_measured(height):
    wall = time.perf_counter()
    run = run_to_the_limit(height, thermal.DEFAULT_AMBIENT_C)
    wall = time.perf_counter() - wall
    robot = default_robot()
    t = np.array([r[0] for r in run.rows])
    report(f"alarm-{height:g}m", robot, run.result, run.rows, wall)
    e = run.planned
    assert np.isfinite(run.case_s), "the unguarded run should reach the alarm"
    where = "climbing" if run.case_s < height / SPEED else f"holding at {height:g} m"
    print(f"  time to the limit from the climb's start, towards {height:g} m at 1 m/min: measured {run.case_s:.1f} s "
          f"(plant case node, {robot.servo_name(run.hottest)}, {where}; the plant winding {run.winding_s:.1f} s); "
          f"planner {e.limit_time:.1f} s ({e.limit_time / run.case_s - 1:+.1%}, the squeeze loop's grip: "
          f"{robot.servo_labels[e.climb_servo]} at {e.hold_load[e.climb_servo]:.0%} of stall)")
    errors = []
    for share in (0.25, 0.5, 0.75):
        tf, alarm, i = forecast_at(run, share)
        errors.append(alarm / run.case_s - 1)
        print(f"  observer's time left at {tf:.0f} s: alarm at {alarm:.1f} s ({errors[-1]:+.1%}, {robot.servo_labels[i]})")
    assert max(abs(x) for x in errors) <= 0.15
    if height == 3.0:  # the case: the planner's
        assert abs(e.limit_time / run.case_s - 1) <= 0.15
    assert t[-1] > 0


def test_bench_climb_3_m():
    for auto in (False, True):
        robot, g, result, rows, wall = fly(3.0, 0.5, auto=auto)
        name = "climb-auto" if auto else "climb"
        report(name, robot, result, rows, wall)
        climbs = [p for p in result.phases if p.name == "climb"]
        top = max(r[2] for r in rows)
        print(f"  {'--speed auto' if auto else '1 m/min'}: climbed to {top:.2f} m of the 3 m asked in "
              f"{climbs[-1].end_s - climbs[0].start_s:.0f} s ({'reached' if result.reached else 'turned back'}); "
              f"the planner's reach at 1 m/min {endurance(robot, g.strained, 1 / 60, 3.0, radius=plan(robot, PHI, pole_diameter=0.145).helix.radius, loop=True).reach:.2f} m")
        assert not any(r[7] for r in rows)
        if auto:
            assert result.reached and top > 2.5
