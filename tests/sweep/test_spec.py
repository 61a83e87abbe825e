"""The spec's cases: grids and sequences, the URL and the climb command a case becomes, keys."""
from __future__ import annotations

import itertools
import json
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import qmc

from helisnake.cli import build_parser
from helisnake.cli.sweep.case import case_key, climb_argv, world_url
from helisnake.cli.sweep.spec import load_spec, told_diameter
from helisnake.errors import ConfigError
from helisnake.model.robot import robot_from_dict
from helisnake.sim.physics.twin import PLACE_HEIGHT

REPO = Path(__file__).resolve().parents[2]


def spec(tmp_path: Path, text: str):
    f = tmp_path / "s.toml"
    f.write_text(text)
    return load_spec(f)


def test_grid_is_every_combination_once(tmp_path):
    s = spec(tmp_path, """
[world]
mu = [0.3, 0.9]
pole_diameter = { min = 0.1, max = 0.2, steps = 5 }
[controller]
pitch = [15.0, 25.0]
height = 0.05
""")
    cases = s.cases()
    got = [(c["mu"], c["pole_diameter"], c["pitch"]) for c in cases]
    want = list(itertools.product([0.3, 0.9], np.linspace(0.1, 0.2, 5), [15.0, 25.0]))
    assert len(got) == len(set(got)) == 20
    assert np.allclose(sorted(got), sorted(want))
    assert s.swept == ["mu", "pole_diameter", "pitch"]
    assert all(c["height"] == 0.05 for c in cases)


def test_sequence_is_scipys_seeded_sobol_scaled_to_the_ranges(tmp_path):
    text = """
[sampler]
kind = "sobol"
n = 8
seed = {seed}
[world]
mu = {{ min = 0.2, max = 1.0 }}
taper = [-0.02, 0.0, 0.02]
[controller]
height = 0.05
"""
    s = spec(tmp_path, text.format(seed=7))
    u = qmc.Sobol(2, scramble=True, seed=7).random(8)  # the reference: scipy itself
    cases = s.cases()
    assert [c["mu"] for c in cases] == pytest.approx(0.2 + 0.8 * u[:, 0], rel=1e-5)
    assert [c["taper"] for c in cases] == [[-0.02, 0.0, 0.02][int(x * 3)] for x in u[:, 1]]
    assert s.cases() == cases  # seeded: the same cases every time
    assert spec(tmp_path, text.format(seed=8)).cases() != cases
    assert spec(tmp_path, text.format(seed=8)).digest != s.digest


def test_a_case_is_its_url_and_the_climb_a_user_types(tmp_path):
    from helisnake.sim.urlhandler.options import parse_query
    from helisnake.sim.world import OPTIONS, world_from

    s = spec(tmp_path, """
[world]
pole_diameter = 0.16
mu = 0.45
taper = -0.01
mass = 1.5
diameter_error = 0.004
[controller]
pitch = 20.0
speed = 0.8
height = 0.07
squeeze = 0.002
compliance_slope = 8
""")
    (case,) = s.cases()
    robot = tmp_path / "robot.toml"
    robot.write_text(case["robot_toml"])
    url = world_url(case, str(robot))
    world = world_from(parse_query(url.split("?", 1)[1], OPTIONS))  # the simulator's own reading
    assert (world.plant, world.pole.diameter, world.pole.mu, world.pole.taper, world.mass) == \
        ("physics", 0.16, 0.45, -0.01, 1.5)
    args = build_parser().parse_args(climb_argv(case, url, str(robot)))
    # the user measured the pole where the robot goes on it, 4 mm off
    assert args.pole_diameter == pytest.approx(0.16 - 0.01 * PLACE_HEIGHT + 0.004)
    assert told_diameter(case) == pytest.approx(args.pole_diameter)
    assert (args.pitch, args.speed, args.height, args.squeeze, args.compliance_slope, args.mu, args.taper) == \
        (20.0, 0.8, 0.07, 0.002, 8, 0.45, -0.01)
    assert args.port == url and args.robot == str(robot)
    # the user weighed the robot the world made 1.5 times heavier (7 modules of 0.43 kg)
    assert args.mass == pytest.approx(1.5 * 7 * 0.43)
    assert args.grip_loop  # the closed-loop squeeze unless the spec opens it


def test_a_diameter_error_share_and_an_open_loop_spec(tmp_path):
    s = spec(tmp_path, """
[sweep]
open_loop_grip = true
[world]
pole_diameter = 0.2
diameter_error_share = [-0.1, 0.05]
[controller]
height = 0.05
""")
    robot = tmp_path / "robot.toml"
    told = []
    for case in s.cases():
        robot.write_text(case["robot_toml"])
        args = build_parser().parse_args(climb_argv(case, world_url(case, str(robot)), str(robot)))
        assert not args.grip_loop and "mass" not in case and args.mass is None
        told.append(args.pole_diameter)
    assert told == pytest.approx([0.18, 0.21])
    with pytest.raises(ConfigError, match="diameter_error_share = -1.5"):
        spec(tmp_path, "[world]\ndiameter_error_share = -1.5\n[controller]\nheight = 0.05")


def test_a_word_option_of_the_climb_is_its_flag_and_a_wrong_word_is_refused(tmp_path):
    s = spec(tmp_path, """
[world]
pole_diameter = 0.15
[controller]
height = 0.05
given_pole = ["trust", "feel"]
""")
    robot = tmp_path / "robot.toml"
    chosen = []
    for case in s.cases():
        robot.write_text(case["robot_toml"])
        chosen.append(build_parser().parse_args(climb_argv(case, "sim://", str(robot))).given_pole)
    assert chosen == ["trust", "feel"]
    assert s.swept == ["given_pole"]
    # a word the climb does not know: one line naming the key and the words it takes
    with pytest.raises(ConfigError, match=r"controller.given_pole = 'feal' must be one of trust, feel"):
        spec(tmp_path, "[controller]\nheight = 0.05\ngiven_pole = \"feal\"")
    with pytest.raises(ConfigError, match="given_pole: a value is listed twice"):
        spec(tmp_path, "[controller]\nheight = 0.05\ngiven_pole = [\"feel\", \"feel\"]")


def test_a_felt_pole_is_judged_on_the_diameter_the_wrap_measured(tmp_path):
    """With --given-pole feel the climb plans again on the pole it felt: the verdict there is
    the planner's on that diameter, whatever was told (here a pole that holds told 10 % thin
    and refused: μ 0.3 cannot hold the robot felt on a 0.2 m pole)."""
    from helisnake.cli.sweep.case import NOT_RUN, _planner, felt_verdict

    s = spec(tmp_path, """
[world]
pole_diameter = 0.145
mu = [0.9, 0.3]
diameter_error_share = -0.1
[controller]
height = 0.05
given_pole = "feel"
""")
    robot = tmp_path / "robot.toml"
    good, slippery = s.cases()
    robot.write_text(good["robot_toml"])
    truth = dict(NOT_RUN, outcome="climbed")
    assert felt_verdict(good, str(robot), truth | {"measured_pole_m": 0.145}) == {}
    assert felt_verdict(good, str(robot), truth) == {}  # nothing measured: the up-front verdict stands
    refused = felt_verdict(slippery, str(robot), truth | {"measured_pole_m": 0.2})
    assert refused["planner_go"] is False and "friction 0.3 cannot hold" in refused["refusal"]
    assert refused == _planner(slippery, str(robot), 0.2)
    # the pole itself refused by the wrap (a POLE fault): that is the verdict, in its words
    fault = [{"t_s": 9.0, "kind": "pole", "message": "pole measured: 0.19 m, but --pole-diameter says 0.145 m"}]
    pole = felt_verdict(good, str(robot), truth | {"first_fault": "pole", "faults_json": json.dumps(fault)})
    assert pole == {"planner_go": False, "refusal": fault[0]["message"]}


def test_robot_changes_make_the_robot_file_the_case_runs(tmp_path):
    s = spec(tmp_path, """
[robot]
links = [5, 6]
wheel_radius = 0.04
[controller]
height = 0.05
""")
    robots = [robot_from_dict(tomllib.loads(c["robot_toml"])) for c in s.cases()]
    assert [r.links for r in robots] == [5, 6]
    assert all(r.wheel_radius == 0.04 for r in robots)
    assert robots[0].n_joint_servos == 12


def test_case_key_is_stable_across_processes_and_names_parameters_and_code(tmp_path):
    (case,) = spec(tmp_path, "[controller]\nheight = 0.05").cases()
    key = case_key(case, "1.0+abc")
    other = subprocess.run([sys.executable, "-c", "import json,sys; from helisnake.cli.sweep.case import case_key; "
                            "print(case_key(json.loads(sys.stdin.read()), '1.0+abc'))"],
                           input=json.dumps(case), capture_output=True, text=True, check=True).stdout.strip()
    assert other == key
    assert case_key(case, "1.0+abd") != key
    assert case_key({**case, "height": 0.050001}, "1.0+abc") != key
