"""The pole measured by feel, on the twin (sim://?plant=physics): `helisnake climb` as a user
types it, the world's pole a world option the controller is never told. The reference is
always the world's diameter (the URL's), never the controller's estimate.

- left out, the pole is measured within 1.5 % and said before the wheels turn;
- given 10 % high or low, it is measured and not refused, and the climb holds;
- given 25 % high, it is refused in one line naming the measured value, the wheels never turned;
- too thin or too thick for the robot: refused in one line, the joints holding, torque on;
- the twin's hands let the weight go only once the grip phase said the grip holds.
"""
import json
import math
from contextlib import ExitStack

import numpy as np
import pytest

from helisnake.cli import build_parser, climb_cmd
from helisnake.controller.climber import LET_GO_S
from helisnake.controller.squeeze import AVERAGE_S
from helisnake.model.grip import FRICTION_USE
from helisnake.model.robot import default_robot
from helisnake.sim.physics.mjcf import GRAVITY
from helisnake.servo.dxl import TORQUE_ENABLE

ROBOT = default_robot()
HEIGHT = 0.04  # m
WORLD = "sim://?plant=physics&battery=20&pole_diameter={}"  # a 20 A·h pack barely sags (test_twin_grip)


class _Watch:
    """Every cycle: time, phase, the plant's height, its gravity, the wheel command, the weight
    share felt and carried by the wheels, and the plant's wheel-to-pole normal force."""

    def __init__(self, twin):
        self.twin, self.rows = twin, []

    def __call__(self, c):
        st = self.twin.state
        carried = (float(np.sum(st.wheel_torque)) / (GRAVITY * ROBOT.wheel_radius * math.sin(math.radians(15.0)))
                   if st.released and c.grip is not None else math.nan)
        self.rows.append((c.t, str(c.phase), st.height if st.released else math.nan,
                          float(self.twin.model.opt.gravity[2]), c.wheel_cmd,
                          c.grip.carried_mass if c.grip is not None else math.nan, carried, st.normal_force))

    def close(self, summary):
        pass


def climb(capsys, tmp_path, pole, *extra):
    """Run the climb command's own steps on a world whose pole is `pole` m; what it said and the
    twin saw. Cached per arguments: each run is a whole climb."""
    key = (pole, extra)
    if key in _RUNS:
        return _RUNS[key]
    summary = tmp_path / "summary.json"
    args = build_parser().parse_args(["climb", "--port", WORLD.format(pole), "--height", str(HEIGHT),
                                      "--summary-json", str(summary), *extra])
    job = climb_cmd._plan(args)  # noqa: SLF001 - the command's steps, to watch the twin beside them
    with ExitStack() as stack:
        climb_cmd._open_outputs(args, stack, job)  # noqa: SLF001
        link = climb_cmd._open_link(args, stack, job)  # noqa: SLF001
        twin = job.hook
        watch = _Watch(twin)
        job.ros.append(watch)
        result = climb_cmd._climb(args, link, job)  # noqa: SLF001
        rc = climb_cmd._summarise(args, job, result)  # noqa: SLF001
        torque_on = [s.get(TORQUE_ENABLE) for s in twin.joint_servos + twin.wheel_servos]
    out = capsys.readouterr()
    run = {"rc": rc, "out": out.out, "err": out.err, "summary": json.loads(summary.read_text()),
           "rows": watch.rows, "speed": job.recorder.measured_speed, "result": result,
           "torque_on": torque_on, "mass": twin.mass, "mu": twin.pole.mu}
    _RUNS[key] = run
    return run


_RUNS: dict = {}


def plant_slide(run):
    """m, the most the plant came down from its highest point once on the pole."""
    peak, slide = -math.inf, 0.0
    for r in run["rows"]:
        if math.isfinite(r[2]):
            peak = max(peak, r[2])
            slide = max(slide, peak - r[2])
    return slide


def wheels_turned(run):
    return any(r[4] != 0.0 for r in run["rows"])


# The paper's pole, left out or given 10 % off either way, climbs on its measured diameter. (Given
# 10 % thick it rose 36.2 of 40.2 mm (plant): the check wrote the given diameter's grip slope, 8,
# and the wrap felt at it; felt at the servos' power-up slope it rises 38.7 mm; the wheels
# ramp over 0.6 s, letting the wound coil go more gently.) The 0.17 m pole
# left out does not: measured 0.1692 m, it is planned at slope 4 and 3.0 mm (given 0.17 m, slope 8
# and 5.5 mm, which climbs: the recommendation switches between the two), and at slope 4 the
# joints reach the loop's torque share before its force. One position unit at slope 4 is ~0.25 of
# stall, so the loop cycles about a second between a joint at 0.72-0.78 of stall (46-56 N felt)
# and 0.39 (30-34 N), until it stands held back at 0.68 with 45 N felt (est; 48 N plant) over the
# 44 N need. The grip used to be judged done while the loop still loosened, on a 1 s mean with
# the overshoot in it: let go at 33-35 N (plant) it slid 77 mm. Judged on the force it ends with,
# it is let go at 45 N, and as the weight comes on the stiff joints chatter (10-55 N, plant): it
# slides 16 mm before the loop tightens to 2.9 mm, and climbs at -9.7 % (plant). Told
# --compliance-slope 8, the same felt climb slides 7.1 mm at the let-go and climbs at -1.0 %:
# the planner's choice of slope is what is left (planner.plan_grip).
SLIDES = pytest.mark.xfail(strict=True, reason=(
    "0.17 m left out: planned at slope 4 on the measured 0.1692 m, the squeeze loop cycles on one "
    "position unit's torque, stands held back at 45 N felt over the 44 N need, and let go the "
    "plant slides 16 mm (plant) before the loop tightens; given 0.17 m (slope 8) it climbs"))


@pytest.mark.parametrize("pole", [0.145, 0.17])
def test_left_out_the_pole_is_measured_and_said_before_the_wheels_turn(capsys, tmp_path, pole):
    run = climb(capsys, tmp_path, pole)
    assert not any(f["kind"] in ("pole", "grip") for f in run["summary"]["faults"]), run["err"]
    measured = run["summary"]["pole"]["measured_m"]
    assert measured == pytest.approx(pole, rel=0.015)  # the world's pole (plant), not an estimate
    assert run["summary"]["pole"]["given_m"] is None
    assert f"pole measured: {measured:.4f} m" in run["out"]
    # measured in the wrap, before the wheels turn: they turn in no phase before the climb
    assert all(r[1] in ("climb", "descend") for r in run["rows"] if r[4] != 0.0)


@pytest.mark.parametrize("pole", [0.145, pytest.param(0.17, marks=SLIDES)])
def test_left_out_the_pole_is_climbed(capsys, tmp_path, pole):
    run = climb(capsys, tmp_path, pole)
    assert run["rc"] == 0, run["err"]
    assert plant_slide(run) <= 0.01
    assert run["speed"] * 60 == pytest.approx(1.0, rel=0.12)  # plant


def test_left_out_the_thicker_pole_is_let_go_only_on_a_grip_that_holds_it(capsys, tmp_path):
    """The 0.17 m pole left out, where the joints reach their torque share before the force: the
    grip is let go only on the force it ends with, so the plant moves less than 2 cm (it slid
    77 mm when an overshoot counted); if that force is short of the need, it is a grip fault and
    the robot stays in the hands, in hold."""
    run = climb(capsys, tmp_path, 0.17)
    assert plant_slide(run) < 0.02  # plant
    kinds = [f["kind"] for f in run["summary"]["faults"]]
    if "grip: felt and sufficient" in run["out"]:
        assert run["rc"] == 0 and not kinds, run["err"]
        words = run["out"].split("grip: felt and sufficient, ")[1].split(" N pressed where ")
        felt, need = float(words[0]), float(words[1].split(" N hold")[0])
        assert felt >= need
        # the plant's own force at the word, over the round of the servos before it, holds the
        # robot: its weight over μ times the use the grip analysis allows (the need, plant)
        told = next(r[0] for r in run["rows"] if r[3] != 0.0)
        plant = np.median([r[7] for r in run["rows"] if told - AVERAGE_S <= r[0] < told])
        assert plant >= run["mass"] * GRAVITY / (run["mu"] * FRICTION_USE)
    else:
        assert run["rc"] == 1 and kinds == ["grip"], run["err"]
        assert "not let go" in run["err"] and run["result"].in_hold
        assert all(r[3] == 0.0 for r in run["rows"])  # the hands never let the weight go
        assert all(run["torque_on"])


GIVEN = [0.145 * 1.1, 0.145 * 0.9]


@pytest.mark.parametrize("given", GIVEN)
def test_a_diameter_10_percent_off_is_measured_and_not_refused(capsys, tmp_path, given):
    run = climb(capsys, tmp_path, 0.145, "--pole-diameter", f"{given:.4f}", "--given-pole", "feel")
    assert not any(f["kind"] in ("pole", "grip") for f in run["summary"]["faults"]), run["err"]
    assert run["summary"]["pole"]["measured_m"] == pytest.approx(0.145, rel=0.015), (run["err"], run["out"][-2000:])
    assert run["summary"]["pole"]["given_m"] == pytest.approx(given, abs=1e-4)


@pytest.mark.parametrize("given", GIVEN)
def test_a_diameter_10_percent_off_still_climbs(capsys, tmp_path, given):
    run = climb(capsys, tmp_path, 0.145, "--pole-diameter", f"{given:.4f}", "--given-pole", "feel")
    assert run["rc"] == 0, run["err"]
    assert run["summary"]["climbed_m"] == pytest.approx(HEIGHT, abs=0.005)
    assert plant_slide(run) <= 0.01  # plant
    assert run["speed"] * 60 == pytest.approx(1.0, rel=0.12)  # plant


def test_a_diameter_25_percent_off_is_refused_naming_the_measured_one(capsys, tmp_path):
    run = climb(capsys, tmp_path, 0.145, "--pole-diameter", f"{0.145 * 1.25:.4f}", "--given-pole", "feel")
    assert run["rc"] == 1
    err = run["err"].strip().splitlines()
    assert len(err) == 1 and "--pole-diameter says 0.1812 m" in err[0] and "left in hold" in err[0]
    measured = float(err[0].split("pole measured: ")[1].split(" m")[0])
    assert measured == pytest.approx(0.145, rel=0.015)  # the value named is the world's pole
    assert run["summary"]["faults"][0]["kind"] == "pole"
    assert not wheels_turned(run)
    assert all(run["torque_on"])  # the joints hold: torque never switched off


@pytest.mark.parametrize("pole, words", [(0.06, "no contact down to 0.075 m"),
                                         (0.30, "thicker than the 0.27 m this robot can coil")])
def test_a_pole_the_robot_cannot_hold_is_refused_before_the_wheels_turn(capsys, tmp_path, pole, words):
    run = climb(capsys, tmp_path, pole)
    assert run["rc"] == 1
    err = run["err"].strip().splitlines()
    assert len(err) == 1 and words in err[0] and "left in hold" in err[0], err
    assert run["result"].in_hold and not wheels_turned(run)
    assert all(run["torque_on"])
    # the hands were never told to let go: the robot hangs in them, it did not fall
    assert all(r[3] == 0.0 for r in run["rows"])


def test_the_hands_let_go_once_the_grip_is_felt_and_sufficient(capsys, tmp_path):
    """Not at first contact: through the wrap (which touches the pole) and the grip the twin's
    gravity stays off, and it is on (ramped in) once the settle begins to judge."""
    run = climb(capsys, tmp_path, 0.145)
    assert run["rc"] == 0, run["err"]
    assert "grip: felt and sufficient" in run["out"]
    rows = run["rows"]
    touched = [r for r in rows if r[1] == "wrap" and math.isfinite(r[2])]
    assert touched  # the wrap touched the pole (the twin placed the coil on it) ...
    # the grip's last LET_GO_S is the pause after the word, in which the hands let go
    told = max(r[0] for r in rows if r[1] == "grip") - LET_GO_S
    assert all(r[3] == 0.0 for r in rows if r[1] in ("wrap", "grip") and r[0] < told - 0.05)
    settle = [r for r in rows if r[1] == "settle"]
    assert settle and settle[0][3] == pytest.approx(-GRAVITY)  # ... the weight on by the settle


def test_standing_the_wheels_carry_what_their_motors_hold(capsys, tmp_path):
    """The weight share from the wheel loads standing still (logged as grip_mass_kg) against the
    twin's wheel motor torques (plant) read the same way: Σ τ_w / (g r_w sin φ). Both are less
    than the robot's mass by what the gearboxes' static friction holds."""
    run = climb(capsys, tmp_path, 0.145)
    rows = [r for r in run["rows"] if r[1] == "settle" and math.isfinite(r[5])]
    rows = rows[len(rows) // 2:]  # the second half: every wheel read since the weight came on
    est = np.median([r[5] for r in rows])
    plant = np.median([r[6] for r in rows])
    assert est == pytest.approx(plant, rel=0.15)
    assert 0.3 * run["mass"] < est <= 1.05 * run["mass"]
