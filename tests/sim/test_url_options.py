"""The sim:// and simavr:// option tables against their consumers: the parser, the error
lines, the docstrings, README's "Ports" section and the world they build."""
from __future__ import annotations

import math
import re
from pathlib import Path

import pytest
import serial

import helisnake  # noqa: F401  (registers the URL handlers)
from helisnake.errors import ConfigError
from helisnake.link.clock import RealClock
from helisnake.sim import world
from helisnake.sim.urlhandler import options, protocol_sim, protocol_simavr
from helisnake.sim.urlhandler.options import Choice, Number, parse_query
from helisnake.sim.urlhandler.protocol_sim import PACE_S

README = Path(__file__).resolve().parents[2] / "README.md"
HANDLERS = {"sim://": protocol_sim, "simavr://": protocol_simavr}
TABLES = {"sim://": protocol_sim.OWN_OPTIONS, "simavr://": protocol_simavr.OWN_OPTIONS,
          "world": world.OPTIONS}
ALL = [(table, o) for table, opts in TABLES.items() for o in opts]
IDS = [f"{table}:{o.name}" for table, o in ALL]


def readme_table(marker: str) -> str:
    text = README.read_text()
    start = text.index(f"<!-- {marker} -->\n") + len(f"<!-- {marker} -->\n")
    return text[start:text.index("\n\n", start)]


@pytest.mark.parametrize("marker, table", [("sim:// options", "sim://"), ("simavr:// options", "simavr://"),
                                           ("world options (both)", "world")])
def test_readme_ports_section_is_the_table(marker, table):
    assert readme_table(marker) == options.markdown(TABLES[table]), \
        f"README's {marker} table differs from the code's: paste options.markdown() of it"


@pytest.mark.parametrize("module", HANDLERS.values(), ids=HANDLERS)
def test_each_handler_takes_its_own_options_and_every_world_option(module):
    names = [o.name for o in module.OPTIONS]
    assert len(names) == len(set(names))
    assert module.OPTIONS == module.OWN_OPTIONS + world.OPTIONS
    assert options.usage(module.OWN_OPTIONS) in module.__doc__
    assert options.usage(world.OPTIONS) in module.__doc__ and options.usage(world.OPTIONS) in world.__doc__
    for o in module.OPTIONS:
        if o.requires is not None:
            assert o.requires[0] in names, f"{o.name} requires an option the handler lacks"


@pytest.mark.parametrize("table, option", ALL, ids=IDS)
def test_the_default_shown_is_the_default_used(table, option):
    """A default the usage text states parses back to the value the code uses."""
    if option.default_text:
        assert option.parse(option.default_text) == option.default
    assert parse_query("", TABLES[table])[option.name] == option.default


def _beyond(o: Number) -> list[str]:
    out = ["nan", "inf"]
    if not math.isinf(o.lo):
        out.append(repr(o.lo if o.above else o.lo - 1))
    if not math.isinf(o.hi):
        out.append(repr(o.hi + 1))
    return out


@pytest.mark.parametrize("table, option", [(t, o) for t, o in ALL if isinstance(o, Number)],
                         ids=[i for i, (_, o) in zip(IDS, ALL) if isinstance(o, Number)])
def test_a_number_out_of_range_is_one_line_naming_the_option_and_its_range(table, option):
    for raw in _beyond(option) + ["x"]:
        with pytest.raises(ConfigError) as e:
            option.parse(raw)
        msg = str(e.value)
        assert msg.startswith(f"{option.name}=") and "\n" not in msg
        if not math.isinf(option.lo) and not option.above and not math.isinf(option.hi):
            assert f"{option.lo:g}..{option.hi:g}" in msg, msg
    if not math.isinf(option.hi):
        assert option.parse(str(int(option.hi)) if option.integer else repr(float(option.hi))) == option.hi


@pytest.mark.parametrize("table, option", [(t, o) for t, o in ALL if isinstance(o, Choice)],
                         ids=[i for i, (_, o) in zip(IDS, ALL) if isinstance(o, Choice)])
def test_a_bad_choice_names_every_choice(table, option):
    with pytest.raises(ConfigError) as e:
        option.parse("bogus")
    assert all(w in str(e.value) for w in option.choices)
    for word, value in option.choices.items():
        assert option.parse(word) == value


@pytest.mark.parametrize("scheme", HANDLERS)
def test_unknown_option_lists_every_known_one(scheme):
    with pytest.raises(serial.SerialException) as e:
        serial.serial_for_url(f"{scheme}?colour=red")
    msg = str(e.value)
    assert "'colour'" in msg and "\n" not in msg
    assert re.findall(r"known: (.*)", msg)[0].split(", ") == [o.name for o in HANDLERS[scheme].OPTIONS]


@pytest.mark.parametrize("name", ["pole_diameter", "mu", "mass"])
def test_every_world_value_the_table_accepts_the_world_builds(name):
    """The table's range is the pole's and the twin's: each end makes a World."""
    o = next(o for o in world.OPTIONS if o.name == name)
    for end in (o.lo, o.hi):
        w = world.world_from(parse_query(f"plant=physics&{name}={end!r}", world.OPTIONS))
        got = {"pole_diameter": w.pole.diameter, "mu": w.pole.mu, "mass": w.mass}[name]
        assert got == end


def test_physics_only_options_need_the_physics_plant():
    for o in world.OPTIONS:
        if o.requires == ("plant", "physics"):
            with pytest.raises(ConfigError, match=f"^{o.name}= needs plant=physics"):
                parse_query(f"{o.name}={o.default_text}", world.OPTIONS)
            parse_query(f"plant=physics&{o.name}={o.default_text}", world.OPTIONS)


def test_sim_options_reach_the_board(tmp_path):
    """A non-default value of each board option is what the built board has."""
    url = ("sim://?seed=7&loss=0.25&tx_loss=0.5&bridge_silent=9&bits=11&dt=0.002&factory=1&model=rx28"
           "&id=9&servo_baud=3&silent=9&silent_at=2&plant=none")
    with serial.serial_for_url(url, baudrate=115200) as port:
        board = port.board
        assert (board.loss, board.tx_loss, board.bridge_silent_at) == (0.25, 0.5, 9.0)
        assert (board.bits_per_byte, board.physics_dt) == (11, 0.002)
        (servo,) = board.bus.servos
        assert (servo.servo_id, servo.model, servo.baud) == (9, 28, 3)
        assert port.plant is None and hasattr(port, "clock")
    with serial.serial_for_url("sim://?realtime=1&factory=1&baud=57600", baudrate=115200) as port:
        assert port.board.bus.servos[0].baud == 34 and isinstance(port.clock, RealClock)  # the wall clock
        before = port.board.now
        port.clock.sleep(0.02)  # ... whose sleep runs the board on the way
        assert port.board.now - before >= 0.02 - PACE_S


def test_state_file_replaces_every_servo_option(tmp_path):
    state = tmp_path / "s.json"
    serial.serial_for_url(f"sim://?factory=1&state={state}", baudrate=115200).close()
    for o in protocol_sim.OWN_OPTIONS:
        if o.group == protocol_sim.SERVOS:
            value = "57600" if o.name == "baud" else o.default_text or "1"
            with pytest.raises(serial.SerialException, match=f"holds the servos; drop {o.name} "):
                serial.serial_for_url(f"sim://?state={state}&{o.name}={value}", baudrate=115200)
