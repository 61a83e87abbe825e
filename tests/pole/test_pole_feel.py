"""The pole by feel without the twin: the robot's range of poles against the planner, the
refusals' thresholds and words, the option left out, the kinematic plant's press."""
import math

import numpy as np
import pytest

from helisnake.cli import Parser, climb_cmd
from helisnake.controller import pole_feel
from helisnake.controller.options import option
from helisnake.errors import HelisnakeError
from helisnake.model import grip_feel
from helisnake.model.robot import default_robot
from helisnake.planner import plan
from helisnake.sim.plant import Plant
from helisnake.sim.plant_hook import PlantHook
from helisnake.sim.bus import default_bus

ROBOT = default_robot()
PHI = math.radians(15.0)


def test_the_range_of_poles_is_where_the_planner_says_yes():
    thin, thick = pole_feel.pole_range(ROBOT, PHI)
    for d, ok in ((thin, True), (thick, True), (thin - 0.0025, False), (thick + 0.0025, False)):
        try:
            plan(ROBOT, PHI, pole_diameter=d)
            assert ok, d
        except HelisnakeError:
            assert not ok, d
    # the paper's robot: a whole turn needs 7 · 0.19 m cos 15° ≥ π (d + 2 · 0.055)
    assert thick <= 7 * 0.19 * math.cos(PHI) / math.pi - 2 * ROBOT.wheel_offset


@pytest.mark.parametrize("given, refused", [(0.145 * 1.1, False), (0.145 * 0.9, False), (0.145 * 1.25, True),
                                            (0.145 * 0.75, True), (None, False)])
def test_a_given_diameter_is_refused_only_beyond_the_loops_reach(given, refused):
    why = pole_feel.judge(0.145, given, 0.075, 0.27)
    assert (why is not None) == refused
    if refused:
        assert why.startswith("pole measured: 0.145 m") and "\n" not in why


def test_a_pole_outside_the_robots_range_is_refused_with_the_measured_value():
    assert "0.3 m, thicker than the 0.27 m" in pole_feel.judge(0.3, None, 0.075, 0.27)
    assert "0.07 m, thinner than the 0.075 m" in pole_feel.judge(0.07, None, 0.075, 0.27)


def test_the_climb_may_leave_the_pole_out():
    assert option("pole_diameter").optional and not option("pole_diameter").required
    p = Parser(prog="helisnake")
    climb_cmd.register(p.add_subparsers(dest="command", required=True))
    job = climb_cmd._plan(p.parse_args(["climb", "--height", "0.3"]))  # noqa: SLF001
    assert job.given is None and job.grip is None  # the grip is planned once the pole is felt
    assert job.plan.compliance_slope is None  # the servos' own soft slope while feeling
    plan_, grip = job.replan(0.16)
    assert plan_.pole_diameter == 0.16 and grip is not None and plan_.squeeze > 0
    assert job.measured == 0.16


@pytest.mark.parametrize("press", [0.5e-3, 2e-3])
def test_the_kinematic_plant_is_felt_as_the_grip_analysis_says(press):
    """A coil pressed δ into the pole loads the joints so the estimator's ΣN = K |a|² δ."""
    bus = default_bus()
    pole = 0.145
    hook = PlantHook(Plant(ROBOT, pole / 2), bus)
    r_pressed = pole / 2 + ROBOT.wheel_offset - press
    q = grip_feel.coil_angles(ROBOT, r_pressed, PHI)
    hook.plant.set_joint_angles(np.tile(q, (ROBOT.links - 1, 1)))
    assert hook.plant.press == pytest.approx(press, rel=0.05)
    hook._press_joints()  # noqa: SLF001
    load = np.array([s.external_load for s in hook._joints]).reshape(-1, 3)  # noqa: SLF001
    tau = load * ROBOT.joint_stall_torque * ROBOT.joint_signs
    a = grip_feel.radial_mode(ROBOT, pole / 2 + ROBOT.wheel_offset, PHI)
    k = ROBOT.joint_stall_torque / (32 * math.radians(300 / 1024))  # stall over slope 32's 32 units of 0.29°
    # model/grip.py's C for the paper's coil, 1770 m⁻² (tests/grip/test_feel.py)
    assert grip_feel.normal_force(tau, a) == pytest.approx(k * 1770 * press, rel=0.03)


@pytest.mark.parametrize("given", [0.145 * 1.1, 0.145 * 0.9])
def test_a_given_diameter_is_felt_at_the_servos_power_up_slope(tmp_path, capsys, given):
    """--given-pole feel: the wrap feels at the servos' power-up compliance slope, not at the given
    diameter's grip slope (8 for 0.1595 m, 4 for 0.1305 m), which the check wrote before: sim://'s
    plant feels a press only at the power-up slope (sim/plant_hook.py), so the wrap found
    "no contact down to 0.075 m" on its 0.145 m pole."""
    import json

    from helisnake.cli import main

    summary = tmp_path / "s.json"
    rc = main(["climb", "--port", "sim://", "--pole-diameter", f"{given:.4f}", "--given-pole", "feel",
               "--height", "0.005", "--summary-json", str(summary)])
    out, err = capsys.readouterr()
    assert rc == 0, err
    s = json.loads(summary.read_text())
    assert s["pole"]["measured_m"] == pytest.approx(0.145, rel=0.02)  # sim://'s pole
    assert s["inputs"]["squeeze_m"] is not None
    # the grip line printed after the measure is the measured pole's (the given one's came first)
    after = out.split("pole measured:")[1]
    assert "grip: squeeze" in after
