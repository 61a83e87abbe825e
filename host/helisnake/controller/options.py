"""The climb's options, stated once: name, type, unit, range, default and help.

`helisnake climb`/`descend` build their arguments and `--help` from this table, the
README's climb-options table is checked against it, and `ClimbPlan`/`HealthLimits`
validate their fields by it. Defaults are in the CLI's unit (what `--help` and the README
say), ranges in SI (the Python API's units); each option's `Unit` converts (m/min → m/s,
° → rad, % → a fraction) exactly as the CLI always did. A value out of
range is an OptionError whichever door it comes in by, named as that door spells it:
`--speed -1 m/min must be > 0` on the command line, `ClimbPlan.speed = -0.0167 m/s must
be > 0` from Python.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from helisnake.errors import ConfigError
from helisnake.model import thermal


# m/s: the fastest `--speed auto` may choose. On the twin the paper's coil climbed at 3 m/min
# with 22 % slip and its joints at 0.8 of stall (the monitor's limit) while the wheels sped up
AUTO_SPEED_MAX = 3.0 / 60.0


def _same(v: float) -> float:
    return v


@dataclass(frozen=True)
class Unit:
    """A CLI unit and the SI one the Python API takes."""

    name: str
    si: str
    to_si: Callable[[float], float] = _same
    from_si: Callable[[float], float] = _same


METRE = Unit("m", "m")
HERTZ = Unit("Hz", "Hz")
DEGREE = Unit("°", "rad", math.radians, math.degrees)
DEGREE_PER_S = Unit("°/s", "rad/s", math.radians, math.degrees)
M_PER_MIN = Unit("m/min", "m/s", lambda v: v / 60.0, lambda v: v * 60.0)
PERCENT = Unit("%", "of stall", lambda v: v / 100.0, lambda v: v * 100.0)
CELSIUS = Unit("°C", "°C")


@dataclass(frozen=True)
class Range:
    """low < or <= value < or <= high (SI); None: unbounded. `*_why` says where a bound comes from."""

    low: float | None = None
    high: float | None = None
    low_open: bool = True
    high_open: bool = False
    low_why: str = ""
    high_why: str = ""

    def holds(self, v: float) -> bool:
        if not math.isfinite(v):
            return False
        if self.low is not None and not (v > self.low if self.low_open else v >= self.low):
            return False
        return self.high is None or (v < self.high if self.high_open else v <= self.high)

    def text(self, unit: Unit | None = None) -> str:
        """'> 0 and <= 1000' in `unit` (None: SI)."""
        parts = []
        for bound, op, why in ((self.low, ">" if self.low_open else ">=", self.low_why),
                               (self.high, "<" if self.high_open else "<=", self.high_why)):
            if bound is not None:
                shown = unit.from_si(bound) if unit else bound
                name = unit.name if unit else ""
                parts.append(f"{op} {_num(shown)}" + (f" {name} ({why})".replace("  ", " ") if why else ""))
        return " and ".join(parts) if parts else "any"


@dataclass(frozen=True)
class Option:
    """One climb option. `name` is the field of `owner` (ClimbPlan or HealthLimits) and,
    dashed, the CLI flag."""

    name: str
    owner: str
    unit: Unit
    default: float | None  # in the CLI's unit; None: the CLI requires it (unless `optional`)
    range: Range  # SI
    help: str
    metavar: str
    hint: str = ""  # said after a CLI refusal
    default_doc: str = ""  # the default in words, where the CLI works it out (else the number)
    robot_range: bool = False  # the robot narrows the range: checked once the robot is known
    type: type = float
    optional: bool = False  # with no default, the CLI may leave it out: `default_doc` says what then
    word: str = ""  # a word the CLI takes instead of a number ("auto": the controller chooses)
    word_range: Range | None = None  # SI: where the controller's choice may go
    word_help: str = ""  # what the word does

    @property
    def flag(self) -> str:
        return "--" + self.name.replace("_", "-")

    @property
    def si_default(self) -> float:
        """The Python API's default (an option the CLI requires has none)."""
        if self.default is None:
            raise KeyError(f"{self.name} has no default")
        return self.unit.to_si(self.default)

    def from_cli(self, value: float) -> float:
        return self.unit.to_si(value)

    def check(self, value: float, *, cli: bool = False, within: Range | None = None) -> None:
        """Refuse an SI `value` outside the range (or `within`, a narrower one the robot sets)."""
        for r in (within, self.range):
            if r is not None and not r.holds(value):
                raise OptionError(self, value, r, cli)

    @property
    def default_text(self) -> str:
        return self.default_doc or ("required" if self.default is None else _num(self.default))

    @property
    def required(self) -> bool:
        return self.default is None and not self.optional

    def cli_help(self, text: str | None = None, default: str | None = None) -> str:
        """--help's line: `text` and `default` where one command says them otherwise."""
        default = default or self.default_text
        return (f"{text or self.help}, in {self.unit.name}, {self.range.text(self.unit)} "
                f"({'' if default == 'required' else 'default '}{default})" + self.word_text)

    @property
    def word_text(self) -> str:
        """'; or auto: ...' for an option that takes a word; else ''."""
        if not self.word:
            return ""
        assert self.word_range is not None
        return f"; or {self.word}: {self.word_help}, {self.word_range.text(self.unit)} {self.unit.name}"


class OptionError(ConfigError):
    """A climb option out of its range, from the CLI or the Python API."""

    def __init__(self, option: Option, value: float, within: Range, cli: bool) -> None:
        self.option, self.value = option, value
        if cli:
            text = (f"{option.flag} {_num(option.unit.from_si(value))} {option.unit.name} must be "
                    f"{within.text(option.unit)}")
            text += f" ({option.hint})" if option.hint else ""
        else:
            text = (f"{option.owner}.{option.name} = {_num(value)} {option.unit.si} must be "
                    f"{within.text()}")
        super().__init__(text)


def _num(v: float) -> str:
    """4 significant digits, whole numbers below 10⁷ in full (1000, not 1e+03)."""
    text = f"{v:.4g}"
    return f"{v:.0f}" if "e+" in text and abs(v) < 1e7 else text


OPTIONS: tuple[Option, ...] = (
    Option("pole_diameter", "ClimbPlan", METRE, None, Range(0.0),
           "pole diameter, checked against the pole the wrap measures by feel (controller/pole_feel.py)",
           "M", optional=True, default_doc="measured by feel: the wrap closes until the joints feel the pole"),
    Option("pitch", "ClimbPlan", DEGREE, 15.0, Range(0.0, math.radians(90.0), high_open=True),
           "helix pitch angle, each link's elevation above the horizontal", "DEG"),
    Option("speed", "ClimbPlan", M_PER_MIN, 1.0, Range(0.0), "climb speed", "M_PER_MIN",
           hint="descend with --descend", word="auto", word_range=Range(0.0, AUTO_SPEED_MAX),
           word_help="the fastest climb that keeps every servo below its temperature limit with a margin, "
                     "from the wheels' speed-torque line at the present supply and the observer's "
                     "temperatures, regulated as it climbs (it descends at the default)"),
    Option("height", "ClimbPlan", METRE, None, Range(0.0, 1000.0), "height to climb", "M"),
    Option("squeeze", "ClimbPlan", METRE, 0.0, Range(0.0, low_open=False),
           "grip: command the helix radius this much below the pole's (0: no grip phase)", "M",
           default_doc="the grip analysis' recommendation (climb and descend alike)"),
    Option("wrap_speed", "ClimbPlan", DEGREE_PER_S, 60.0, Range(0.0),
           "joint speed limit for wrap, grip and unwrap; at least one Moving Speed unit, at most the "
           "joint servos' no-load speed", "DEG_PER_S", robot_range=True),
    Option("rate", "ClimbPlan", HERTZ, 100.0, Range(10.0, 2000.0, low_open=False),
           "control rate while climbing and descending", "HZ"),
    Option("ambient", "ClimbPlan", CELSIUS, thermal.DEFAULT_AMBIENT_C,
           Range(*thermal.AMBIENT_RANGE_C, low_open=False),
           "air around the servos (their operating range): how long they may hold and climb "
           "before their temperature limit", "C"),
    Option("max_load", "HealthLimits", PERCENT, 80.0, Range(0.0, 1.0),
           "hold when a servo's load exceeds this share of stall torque on two readings in a row",
           "PERCENT"),
)
_BY_NAME = {o.name: o for o in OPTIONS}


@dataclass(frozen=True)
class ChoiceOption:
    """A climb option that is one of a few words (no unit, no range); the CLI flag is
    `name` dashed, as for Option."""

    name: str
    owner: str
    choices: tuple[str, ...]  # the first is the default
    help: str

    @property
    def flag(self) -> str:
        return "--" + self.name.replace("_", "-")

    @property
    def default(self) -> str:
        return self.choices[0]

    def check(self, value: str) -> None:
        if value not in self.choices:
            raise ConfigError(f"{self.owner}.{self.name} = {value!r} must be one of {', '.join(self.choices)}")


CHOICES: tuple[ChoiceOption, ...] = (
    ChoiceOption("on_sensor_loss", "ClimbPlan", ("hold", "odometry"),
                 "with a height sensor fitted, when it stops giving valid ranges mid-climb: hold, or "
                 "go on with the height from odometry (and say so)"),
    ChoiceOption("given_pole", "ClimbPlan", ("trust", "feel"),
                 "with --pole-diameter given: wrap straight to its coil, or feel the pole as without it "
                 "and refuse a diameter further off than the squeeze loop follows (controller/pole_feel.py)"),
)
_CHOICE_BY_NAME = {o.name: o for o in CHOICES}


def option(name: str) -> Option:
    return _BY_NAME[name]


def choice_option(name: str) -> ChoiceOption:
    return _CHOICE_BY_NAME[name]


def check_fields(obj: Any) -> None:
    """Refuse a ClimbPlan or HealthLimits whose fields are outside the table's ranges."""
    for o in OPTIONS:
        if o.owner == type(obj).__name__:
            o.check(float(getattr(obj, o.name)))
    for c in CHOICES:
        if c.owner == type(obj).__name__:
            c.check(getattr(obj, c.name))


def wrap_speed_range(joint_max_speed: float, units_per_rpm: float) -> Range:
    """What the joint servos can hold: one Moving Speed unit up to the DX-117's no-load speed."""
    one_unit = 2.0 * math.pi / 60.0 / units_per_rpm  # rad/s of one Moving Speed unit
    return Range(one_unit, joint_max_speed, low_open=False, low_why="one Moving Speed unit",
                 high_why="the DX-117's no-load speed")


def readme_table() -> str:
    """The README's climb-options table (tests/climb/test_options.py checks it)."""
    lines = ["| option | unit | range | default | meaning |", "|---|---|---|---|---|"]
    for o in OPTIONS:
        flag = f"{o.flag} {o.metavar}" + (f"\\|{o.word}" if o.word else "")  # a | in a cell escaped
        lines.append(f"| `{flag}` | {o.unit.name} | {o.range.text(o.unit)} | {o.default_text} "
                     f"| {o.help}{o.word_text} |")
    for c in CHOICES:
        words = "\\|".join(c.choices)  # a | in a cell escaped
        lines.append(f"| `{c.flag} {words}` | | | {c.default} | {c.help} |")
    return "\n".join(lines)
