"""The climb with the height sensor on sim:// (the firmware core, the world's VL53L1X model,
the kinematic plant): the issue's targets, measured against the plant's ground truth."""
import math

import pytest

from helisnake.controller.climber import CheckFailed, ClimbPlan
from helisnake.controller.health import FaultKind
from helisnake.controller.height import HeightSource
from helisnake.controller.recorder import height_line
from helisnake.errors import ConfigError
from helisnake.sim import world
from helisnake.sim.urlhandler.options import parse_query

from .conftest import fitted

TOF = "sim://?sensor=tof"


def slide_figures(run):
    """(s from the truth sliding 1 cm to the hold, m the truth went down after the hold)."""
    peak, passed = -math.inf, None
    for i, h in enumerate(run.truth):
        peak = max(peak, h)
        if passed is None and h < peak - 0.01:
            passed = i
    held = run.first_fault(FaultKind.SLIDING)
    assert passed is not None and held is not None
    return run.cycles[held].t - run.cycles[passed].t, run.truth[held] - min(run.truth[held:])


def test_the_papers_climb_measures_its_height_to_5_mm_at_the_commanded_speed(run_climb):
    run = run_climb(TOF, 0.3, fitted())
    r = run.result
    assert r.ok, r.faults
    assert r.height_source == HeightSource.MEASURED
    truth_end = run.truth[-1]
    assert abs(r.height - truth_end) <= 0.005
    assert abs(truth_end - 0.3) <= 0.005  # "reached" is the measured height, and it is the plant's
    # the fused height against the plant through the whole climb
    errors = [abs(c.height - h) for c, h in zip(run.cycles, run.truth) if c.phase == "climb"]
    assert max(errors) <= 0.005
    climb = [(c.t, h) for c, h in zip(run.cycles, run.truth) if c.phase == "climb"]
    # at cruise, between the wheels' ramps (over 0.6 s each, half of it lost at each end: 3 %)
    ramp = ClimbPlan.wheel_ramp
    climb = [(t, h) for t, h in climb if climb[0][0] + ramp <= t <= climb[-1][0] - ramp]
    speed = (climb[-1][1] - climb[0][1]) / (climb[-1][0] - climb[0][0])
    assert speed == pytest.approx(1.0 / 60.0, rel=0.02)
    assert "measured" in height_line(r) and "odometry" not in height_line(r).split("(")[0]


def test_without_the_sensor_the_height_is_odometry_and_called_so(run_climb):
    run = run_climb("sim://", 0.1)
    r = run.result
    assert r.ok, r.faults
    assert r.height_source == HeightSource.ODOMETRY and r.height == r.odometry
    assert height_line(r).startswith(f"height {r.height:.3f} m by odometry")
    assert all(math.isnan(c.range_height) for c in run.cycles)


def test_an_injected_slide_while_climbing_ends_in_hold_within_0_3_s(run_climb):
    run = run_climb(TOF + "&slide_at=8&slide=0.08", 0.3, fitted())
    r = run.result
    assert [f.kind for f in r.faults] == [FaultKind.SLIDING], r.faults
    assert r.in_hold and not r.reached
    latency, after = slide_figures(run)
    assert latency <= 0.3
    assert after <= 0.02
    # the height it reports is the measured one, after the slide
    assert abs(r.height - run.truth[-1]) <= 0.015


def test_the_same_slide_without_the_sensor_goes_unseen(run_climb):
    run = run_climb("sim://?slide_at=8&slide=0.03", 0.2)
    assert run.result.reached and not run.result.faults
    assert run.result.odometry - run.truth[-1] >= 0.025  # odometry lies by the slide


def test_a_robot_file_that_fits_a_sensor_no_bridge_reports_is_refused_at_check(run_climb):
    with pytest.raises(CheckFailed) as e:
        run_climb("sim://", 0.1, fitted())
    problems = str(e.value).splitlines()[1:]
    assert len(problems) == 1
    assert problems[0].strip().startswith("height sensor: the robot file fits a VL53L1X, but the bridge reported")


@pytest.mark.parametrize("fault, words", [("unplugged", "does not answer"), ("garbage", "not as a VL53L1X")])
def test_a_sensor_unplugged_or_answering_garbage_is_refused_at_check(run_climb, fault, words):
    with pytest.raises(CheckFailed, match=words):
        run_climb(f"{TOF}&sensor_fault={fault}", 0.1, fitted())


def test_a_climb_past_the_cone_is_refused_at_check(run_climb):
    with pytest.raises(CheckFailed, match="cone meets the pole"):
        run_climb(TOF, 0.5, fitted(reach=0.1))


def test_a_sensor_lost_mid_climb_holds_by_default(run_climb):
    run = run_climb(f"{TOF}&sensor_fault=unplugged&sensor_fault_at=10", 0.3, fitted())
    r = run.result
    assert [f.kind for f in r.faults] == [FaultKind.SENSOR_LOST] and r.in_hold and not r.reached
    assert "does not answer on the TWI" in r.faults[0].message
    lost = run.first_fault(FaultKind.SENSOR_LOST)
    assert 10.0 <= run.cycles[lost].t <= 10.4


def test_a_sensor_lost_mid_climb_falls_back_to_odometry_when_asked_and_says_so(run_climb):
    run = run_climb(f"{TOF}&sensor_fault=dark&sensor_fault_at=10", 0.3, fitted(), on_sensor_loss="odometry")
    r = run.result
    assert r.ok, r.faults
    assert r.height_source == HeightSource.ODOMETRY
    assert len(r.height_notes) == 1 and "too weak" in r.height_notes[0] and "odometry" in r.height_notes[0]
    assert "by odometry" in height_line(r) and "height sensor lost" in height_line(r)
    assert abs(run.truth[-1] - 0.3) <= 0.01


def test_dropouts_are_counted_not_faults(run_climb):
    run = run_climb(f"{TOF}&sensor_dropout=0.2", 0.1, fitted())
    assert run.result.ok, run.result.faults
    assert run.result.sensor_dropouts >= 5
    assert abs(run.result.height - run.truth[-1]) <= 0.005


@pytest.mark.parametrize("query, words", [
    ("sensor_noise=0.01", "sensor_noise= needs sensor=tof"),
    ("sensor=tof&sensor_fault=wet", "sensor_fault='wet': use none, unplugged, garbage, dark"),
    ("sensor=laser", "sensor='laser': use none, tof"),
    ("slide=0.1", "slide=0.1 without slide_at"),
])
def test_bad_world_options_are_one_line(query, words):
    with pytest.raises(ConfigError) as e:
        parse_query(query, world.OPTIONS)
    assert words in str(e.value) and "\n" not in str(e.value)
