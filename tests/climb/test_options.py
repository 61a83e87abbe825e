"""The climb options' table (controller/options.py) against its consumers: the CLI's
parser and --help, ClimbPlan/HealthLimits, and the README's tables. Each test names the
drift it catches: a default written twice (ClimbPlan.wrap_speed was 1.0 rad/s while the
CLI said 60 °/s), a range checked in one door only, a README row nobody updated."""
from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import pytest

from helisnake.cli import Parser, climb_cmd
from helisnake.controller.climber import Climber, ClimbPlan
from helisnake.controller.health import FaultKind, HealthLimits
from helisnake.controller.options import OPTIONS, OptionError, option, readme_table
from helisnake.model.robot import default_robot

README = Path(__file__).resolve().parents[2] / "README.md"
OWNERS = {"ClimbPlan": ClimbPlan, "HealthLimits": HealthLimits}


def parse(*argv: str):
    p = Parser(prog="helisnake")
    climb_cmd.register(p.add_subparsers(dest="command", required=True))
    return p, p.parse_args(list(argv))


def block(name: str) -> str:
    text = README.read_text()
    m = re.search(rf"<!-- {name}:[^\n]*-->\n(.*?)\n<!-- /{name} -->", text, re.S)
    assert m, f"README has no {name} block"
    return m.group(1)


def test_the_readme_options_table_is_the_table():
    assert block("climb-options") == readme_table(), "paste readme_table() into README.md"


def test_the_readme_fault_table_is_every_kind():
    rows = block("fault-kinds").splitlines()[2:]
    assert rows == [f"| `{k}` | {k.source} | {k.doc} |" for k in FaultKind]


def test_the_readme_table_states_the_values_it_claims():
    """Independent of readme_table(): the figures the README has always given."""
    rows = {r.split("|")[1].strip(): [c.strip() for c in r.split("|")[2:-1]]
            for r in block("climb-options").splitlines()[2:]}
    assert rows["`--wrap-speed DEG_PER_S`"][2] == "60"
    assert rows["`--max-load PERCENT`"][1:3] == ["> 0 and <= 100", "80"]
    assert rows["`--rate HZ`"][1:3] == [">= 10 and <= 2000", "100"]
    assert rows["`--height M`"][2] == "required"


@pytest.mark.parametrize("command", ["climb", "descend"])
def test_every_option_is_an_argument_with_the_tables_default_and_help(command):
    p, args = parse(command, "--height", "1")
    for o in OPTIONS:
        got = getattr(args, o.name)
        if o.required:
            assert got == 1.0  # required: the value given
        elif o.optional:
            assert got is None  # left out: measured (the pole by feel, controller/pole_feel.py)
        elif o.name == "squeeze":
            assert got is None  # the grip analysis' recommendation, climb and descend alike
        else:
            assert got == o.default, o.name
    sub = p._subparsers._group_actions[0].choices[command]  # noqa: SLF001 - argparse keeps them here
    helps = {a.option_strings[0]: " ".join(a.help.split()) for a in sub._actions if a.option_strings}
    for o in OPTIONS:
        assert o.flag in helps
        assert o.range.text(o.unit) in helps[o.flag].replace("%%", "%"), o.flag


def test_the_python_api_takes_the_tables_defaults_in_si():
    for o in OPTIONS:
        f = {x.name: x for x in dataclasses.fields(OWNERS[o.owner])}[o.name]
        if o.default is None or f.default is dataclasses.MISSING:
            continue  # the CLI's paper defaults; the API asks for a pole, a pitch and a speed
        assert f.default == pytest.approx(o.si_default), o.name
    # the drift this table mends: the CLI's 60 °/s, not 1 rad/s
    assert ClimbPlan(0.145, math.radians(15), 1 / 60, 0.3).wrap_speed == pytest.approx(math.radians(60))
    assert HealthLimits().max_load == 0.8


def _outside(o):
    r = o.range
    return r.low if r.low_open else r.low - 1.0


@pytest.mark.parametrize("o", OPTIONS, ids=[o.name for o in OPTIONS])
def test_a_value_out_of_range_is_one_error_class_by_either_door(o, monkeypatch, capsys):
    bad_si = _outside(o)
    base = dict(pole_diameter=0.145, pitch=math.radians(15), speed=1 / 60, height=0.3)
    with pytest.raises(OptionError, match=re.escape(f"{o.owner}.{o.name} = ")):
        if o.owner == "ClimbPlan":
            plan = {**base, o.name: bad_si}
            Climber(None, default_robot(), ClimbPlan(**plan))
        else:
            HealthLimits(**{o.name: bad_si})
    _, args = parse("climb", "--height", "0.1", o.flag, repr(o.unit.from_si(bad_si)))
    from helisnake.link import client
    monkeypatch.setattr(client.BridgeClient, "open", classmethod(lambda *a, **k: pytest.fail("port opened")))
    with pytest.raises(OptionError, match=re.escape(f"{o.flag} ")):
        args.func(args)


def test_the_robot_narrows_the_wrap_speed_by_either_door():
    too_fast = math.radians(600)  # above the DX-117's no-load 510 °/s
    with pytest.raises(OptionError, match=r"ClimbPlan.wrap_speed = 10.47 rad/s must be >= .* and <= 8.9"):
        Climber(None, default_robot(), ClimbPlan(0.145, math.radians(15), 1 / 60, 0.3, wrap_speed=too_fast))
    _, args = parse("climb", "--height", "0.1", "--wrap-speed", "600")
    with pytest.raises(OptionError, match="--wrap-speed 600 °/s must be >= 0.666 °/s .* <= 510 °/s"):
        args.func(args)


def test_the_cli_converts_to_si_as_it_always_did():
    """m/min ÷ 60, ° → rad, % ÷ 100: the plan a climb runs, from its flags."""
    assert option("speed").from_cli(2.0) == 2.0 / 60.0
    assert option("pitch").from_cli(15.0) == math.radians(15.0)
    assert option("wrap_speed").from_cli(60.0) == math.radians(60.0)
    assert option("max_load").from_cli(80.0) == 0.8
