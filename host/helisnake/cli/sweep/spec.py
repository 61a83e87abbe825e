"""A sweep's spec file: which robot(s), which worlds, which controller settings, which sampler.

Every limit comes from its one home: the world's from sim/world.py's OPTIONS (the URL
options a case's `sim://?plant=physics&...` is made of), the controller's from
controller/options.py's OPTIONS (the climb's flags, in the climb's CLI units), the
robot's from model/robot.py (a robot file is validated as a file). A bad spec is one
ConfigError naming the key, before any case runs.

    [sweep]        name, robots (files, relative to the spec; "paper": the paper's robot),
                   slide_limit (m), hold_watch (s), probe_refused (bool), open_loop_grip (bool:
                   every case climbs with `--open-loop-grip`)
    [sampler]      kind = "grid" | "sobol" | "halton" | "lhs"; n and seed for the sequences
    [world]        pole_diameter, mu, taper, mass (URL options), diameter_error (m: what the
                   user tells the controller minus the world's diameter where the robot is put),
                   diameter_error_share (the same as a share of that diameter: 0.1 tells 10 % more)
    [controller]   pitch, speed, height, squeeze, wrap_speed, rate, max_load (climb flags, in
                   their CLI units), compliance_slope; the climb's word options (given_pole,
                   on_sensor_loss: one of their words, or a list of them)
    [robot]        links, link_length, wheel_radius: changes to every robot file

A value is a number (fixed), a list (each value), or {min, max, steps} (a grid's `steps`
values from min to max; a sequence samples min..max, `steps` not needed).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import tomllib
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from helisnake.controller.options import CHOICES as CLIMB_CHOICES
from helisnake.controller.options import OPTIONS as CLIMB_OPTIONS
from helisnake.errors import ConfigError, HelisnakeError
from helisnake.servo.dxl import SLOPE_LEVELS
from helisnake.model.robot import default_robot, load_robot, robot_from_dict
from helisnake.sim.physics.twin import PLACE_HEIGHT
from helisnake.sim.urlhandler.options import Number
from helisnake.sim.world import OPTIONS as WORLD_OPTIONS

SAMPLERS = ("grid", "sobol", "halton", "lhs")
# the world's numeric URL options (plant and robot are the sweep's own)
WORLD = {o.name: o for o in WORLD_OPTIONS if isinstance(o, Number)}
# the climb options a spec may set (height has no default: a spec must give it)
CONTROLLER = {o.name: o for o in CLIMB_OPTIONS}
CONTROLLER_WORDS = {o.name: o for o in CLIMB_CHOICES}  # the climb's word options (`--given-pole feel`)
ROBOT_KEYS = {"links": ("links", int), "link_length": ("link.length_m", float),
              "wheel_radius": ("wheel.radius_m", float)}
SECTIONS = {
    "sweep": {"name", "robots", "slide_limit", "hold_watch", "probe_refused", "open_loop_grip"},
    "sampler": {"kind", "n", "seed"},
    "world": set(WORLD) | {"diameter_error", "diameter_error_share"},
    "controller": set(CONTROLLER) | set(CONTROLLER_WORDS) | {"compliance_slope"},
    "robot": set(ROBOT_KEYS),
}
SLIDE_LIMIT = 0.05  # m: a fall of the robot's centre of mass below its highest that counts as sliding
HOLD_WATCH = 3.0  # s the world is watched after the climb ends in hold, so a slow slide shows


@dataclass(frozen=True)
class Axis:
    """One parameter: its values (a grid's or a list's), or a range a sequence samples."""

    key: str  # "world.mu"
    values: tuple[Any, ...]
    low: float | None = None  # a continuous range (min, max) when given as a table
    high: float | None = None

    @property
    def swept(self) -> bool:
        return len(self.values) > 1 or (self.low is not None and self.low != self.high)


@dataclass(frozen=True)
class Spec:
    name: str
    path: Path
    robots: tuple[tuple[str, str], ...]  # (label, TOML text of the robot file)
    axes: tuple[Axis, ...]
    sampler: str
    n: int
    seed: int
    settings: dict[str, Any] = field(default_factory=dict)

    @property
    def digest(self) -> str:
        """A stable hash of everything that makes the cases: a results file from another spec differs."""
        doc = {"robots": self.robots, "sampler": [self.sampler, self.n, self.seed],
               "axes": [[a.key, list(a.values), a.low, a.high] for a in self.axes], "settings": self.settings}
        return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()[:16]

    @property
    def swept(self) -> list[str]:
        """The parameter columns that vary, spec order (the robot's label first when several)."""
        out = ["robot"] if len(self.robots) > 1 else []
        return out + [a.key.split(".", 1)[1] for a in self.axes if a.swept]

    def cases(self) -> list[dict[str, Any]]:
        """Every case, in the sampler's order: one flat dict of parameters each."""
        if self.sampler == "grid":
            combos = itertools.product(range(len(self.robots)), *(a.values for a in self.axes))
            rows = [(r, dict(zip((a.key for a in self.axes), vals, strict=True))) for r, *vals in combos]
        else:
            rows = self._sequence()
        return [self._case(r, values) for r, values in rows]

    def _sequence(self) -> list[tuple[int, dict[str, Any]]]:
        from scipy.stats import qmc

        dims = [a for a in self.axes if a.swept] + ([None] if len(self.robots) > 1 else [])
        engine = {"sobol": lambda d: qmc.Sobol(d, scramble=True, seed=self.seed),
                  "halton": lambda d: qmc.Halton(d, scramble=True, seed=self.seed),
                  "lhs": lambda d: qmc.LatinHypercube(d, seed=self.seed)}[self.sampler]
        with warnings.catch_warnings():  # any n is the user's to choose; 2^k balances Sobol' best
            warnings.simplefilter("ignore", UserWarning)
            u = engine(max(1, len(dims))).random(self.n)
        out = []
        for point in u:
            values = {a.key: a.values[0] for a in self.axes if not a.swept}
            robot = 0
            for x, a in zip(point, dims, strict=False):
                if a is None:
                    robot = min(int(x * len(self.robots)), len(self.robots) - 1)
                elif a.low is not None:
                    v = a.low + x * (a.high - a.low)
                    values[a.key] = round(v) if isinstance(a.values[0], int) else float(f"{v:.6g}")
                else:
                    values[a.key] = a.values[min(int(x * len(a.values)), len(a.values) - 1)]
            out.append((robot, values))
        return out

    def _case(self, robot: int, values: dict[str, Any]) -> dict[str, Any]:
        label, text = self.robots[robot]
        case: dict[str, Any] = {"robot": label}
        for key, v in values.items():
            case[key.split(".", 1)[1]] = v
        case["robot_toml"] = robot_text(text, {k: case[k] for k in ROBOT_KEYS if k in case})
        case.update(self.settings)
        return case


def robot_text(text: str, changes: dict[str, Any]) -> str:
    """The robot file `text` with `changes` (ROBOT_KEYS) made; a new link count drops the file's
    explicit wiring for the default one (refused when the file wires its servos otherwise)."""
    if not changes:
        return text
    doc = tomllib.loads(text)
    for key, value in changes.items():
        where, _ = ROBOT_KEYS[key]
        *tables, last = where.split(".")
        node = doc
        for t in tables:
            node = node.setdefault(t, {})
        node[last] = value
    if "links" in changes:
        doc.pop("joints", None)
        doc.pop("wheels", None)
    return _toml(doc)


def _toml(doc: dict[str, Any]) -> str:
    """A robot description as TOML: scalars, tables of scalars, arrays of tables of inline tables."""
    def value(v: Any) -> str:
        if isinstance(v, dict):
            return "{ " + ", ".join(f"{k} = {value(x)}" for k, x in v.items()) + " }"
        if isinstance(v, bool):
            return "true" if v else "false"
        return json.dumps(v) if isinstance(v, str) else repr(v)

    lines = [f"{k} = {value(v)}" for k, v in doc.items() if not isinstance(v, dict | list)]
    for k, v in doc.items():
        if isinstance(v, dict):
            lines += ["", f"[{k}]"] + [f"{kk} = {value(x)}" for kk, x in v.items()]
        elif isinstance(v, list):
            for item in v:
                lines += ["", f"[[{k}]]"] + [f"{kk} = {value(x)}" for kk, x in item.items()]
    return "\n".join(lines) + "\n"


PAPER = "paper"


def load_spec(path: str | Path) -> Spec:
    """Read and check a spec file: ConfigError, one line naming the key, for anything wrong,
    including any case whose world or controller setting is outside its limits."""
    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as e:
        raise ConfigError(f"cannot read sweep spec {path}: {e.strerror or e}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise ConfigError(f"sweep spec {path}: {e}") from None
    where = str(path)
    for key in sorted(set(doc) - set(SECTIONS)):
        raise ConfigError(f"{where}: unknown section [{key}]; known: {', '.join(SECTIONS)}")
    for section, allowed in SECTIONS.items():
        table = doc.get(section, {})
        if not isinstance(table, dict):
            raise ConfigError(f"{where}: {section} must be a table [{section}]")
        unknown = sorted(set(table) - allowed)
        if unknown:
            raise ConfigError(f"{where}: unknown key {section}.{unknown[0]}; known: {', '.join(sorted(allowed))}")
    sweep, sampler = doc.get("sweep", {}), doc.get("sampler", {})
    robots = _robots(sweep.get("robots", [PAPER]), path)
    settings = {
        "slide_limit": _positive(sweep.get("slide_limit", SLIDE_LIMIT), "sweep.slide_limit", where),
        "hold_watch": _positive(sweep.get("hold_watch", HOLD_WATCH), "sweep.hold_watch", where, zero=True),
        "probe_refused": _bool(sweep.get("probe_refused", True), "sweep.probe_refused", where),
    }
    if _bool(sweep.get("open_loop_grip", False), "sweep.open_loop_grip", where):
        settings["open_loop_grip"] = True  # absent when false: the closed loop's cases keep their keys
    axes = []
    for section in (s for s in doc if s in ("world", "controller", "robot")):  # the file's order
        for key, raw in doc[section].items():
            axes.append(_axis(f"{section}.{key}", raw, where))
    if not any(a.key == "controller.height" for a in axes):
        raise ConfigError(f"{where}: controller.height is missing: the height each case climbs, in m")
    kind = sampler.get("kind", "grid")
    if kind not in SAMPLERS:
        raise ConfigError(f"{where}: sampler.kind = {kind!r}: use {', '.join(SAMPLERS)}")
    n = sampler.get("n")
    if kind == "grid":
        if n is not None:
            raise ConfigError(f"{where}: sampler.n: a grid's size is its axes' (give n only for a sequence)")
        n = math.prod(len(a.values) for a in axes) * len(robots)
    elif not isinstance(n, int) or isinstance(n, bool) or n < 1:
        raise ConfigError(f"{where}: sampler.n = {n!r}: a {kind} sequence needs n >= 1 cases")
    seed = sampler.get("seed", 0)
    if not isinstance(seed, int) or isinstance(seed, bool):
        raise ConfigError(f"{where}: sampler.seed = {seed!r} must be an integer")
    if n == 0:
        raise ConfigError(f"{where}: sampler: zero cases")
    name = sweep.get("name", path.stem)
    if not isinstance(name, str) or not name:
        raise ConfigError(f"{where}: sweep.name must be a non-empty string")
    spec = Spec(name, path, robots, tuple(axes), kind, int(n), seed, settings)
    cases = spec.cases()
    for case in {c["robot_toml"]: c for c in cases}.values():  # each robot once
        check_robot(case, where)
    for case in cases:
        check_case(case, where)
    return spec


def _robots(raw: Any, path: Path) -> tuple[tuple[str, str], ...]:
    where = f"{path}: sweep.robots"
    if isinstance(raw, str):
        raw = [raw]
    if not isinstance(raw, list) or not raw:
        raise ConfigError(f"{where}: give a list of robot files (or \"{PAPER}\" for the paper's robot)")
    out = []
    for name in raw:
        if name == PAPER:
            out.append((PAPER, (Path(__file__).parents[2] / "data" / "paper_robot.toml").read_text()))
            continue
        file = (path.parent / str(name))
        try:
            load_robot(file)
            out.append((file.stem, file.read_text(encoding="utf-8")))
        except HelisnakeError as e:
            raise ConfigError(f"{where}: {e}") from None
    return tuple(out)


def _positive(v: Any, key: str, where: str, zero: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v < 0 or (v == 0 and not zero):
        raise ConfigError(f"{where}: {key} = {v!r} must be a number {'>=' if zero else '>'} 0")
    return float(v)


def _bool(v: Any, key: str, where: str) -> bool:
    if not isinstance(v, bool):
        raise ConfigError(f"{where}: {key} = {v!r} must be true or false")
    return v


def _axis(key: str, raw: Any, where: str) -> Axis:
    section, name = key.split(".", 1)
    if section == "controller" and name in CONTROLLER_WORDS:
        return _word_axis(key, CONTROLLER_WORDS[name].choices, raw, where)
    integer = key in ("robot.links", "controller.compliance_slope")
    if isinstance(raw, dict):
        unknown = sorted(set(raw) - {"min", "max", "steps"})
        if unknown:
            raise ConfigError(f"{where}: {key}: unknown key {unknown[0]!r} (a range has min, max, steps)")
        if "min" not in raw or "max" not in raw:
            raise ConfigError(f"{where}: {key}: a range needs min and max")
        lo, hi = (_number(raw[k], f"{key}.{k}", where, integer) for k in ("min", "max"))
        steps = raw.get("steps", 2)
        if not isinstance(steps, int) or isinstance(steps, bool) or steps < 1:
            raise ConfigError(f"{where}: {key}.steps = {steps!r}: an empty range (steps must be >= 1)")
        if hi < lo or (steps > 1 and hi == lo):
            raise ConfigError(f"{where}: {key}: an empty range (min {lo:g} >= max {hi:g})")
        values = ([lo] if steps == 1 else
                  [lo + (hi - lo) * i / (steps - 1) for i in range(steps)])
        values = [round(v) for v in values] if integer else [float(f"{v:.6g}") for v in values]
        axis = Axis(key, tuple(dict.fromkeys(values)), lo, hi)
        _check_values(axis, (lo, hi), where)
        return axis
    items = raw if isinstance(raw, list) else [raw]
    if not items:
        raise ConfigError(f"{where}: {key}: an empty list")
    values = tuple(_number(v, key, where, integer) for v in items)
    if len(set(values)) != len(values):
        raise ConfigError(f"{where}: {key}: a value is listed twice")
    axis = Axis(key, values)
    _check_values(axis, values, where)
    return axis


def _word_axis(key: str, choices: tuple[str, ...], raw: Any, where: str) -> Axis:
    """A word option: one of its words, or a list of them (each a case, as numbers are)."""
    items = raw if isinstance(raw, list) else [raw]
    if not items:
        raise ConfigError(f"{where}: {key}: an empty list")
    for v in items:
        if v not in choices:
            raise ConfigError(f"{where}: {key} = {v!r} must be one of {', '.join(choices)}")
    if len(set(items)) != len(items):
        raise ConfigError(f"{where}: {key}: a value is listed twice")
    return Axis(key, tuple(items))


def _number(v: Any, key: str, where: str, integer: bool) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or (integer and not isinstance(v, int)):
        raise ConfigError(f"{where}: {key} = {v!r} must be {'an integer' if integer else 'a number'}")
    if not math.isfinite(v):
        raise ConfigError(f"{where}: {key} = {v!r} must be finite")
    return v if integer else float(v)


def _check_values(axis: Axis, values: Any, where: str) -> None:
    """Each value (a range's ends) within the limits of the option's own table."""
    section, name = axis.key.split(".", 1)
    for v in values:
        try:
            if section == "world" and name in WORLD:
                WORLD[name].parse(repr(float(v)))
            elif section == "controller" and name in CONTROLLER:
                o = CONTROLLER[name]
                o.check(o.from_cli(v), cli=True)
            elif name == "compliance_slope" and v not in SLOPE_LEVELS:
                raise ConfigError(f"must be one of {', '.join(map(str, SLOPE_LEVELS))}")
            elif section == "robot":
                default_robot().with_overrides(**{name: v})
        except HelisnakeError as e:
            raise ConfigError(f"{where}: {axis.key} = {v:g}: {e}") from None


def told_diameter(case: dict[str, Any]) -> float:
    """m, the pole diameter the user tells the controller: the world's where the robot is put
    on it, plus the user's error in measuring it (a share of it, and metres)."""
    placed = case.get("pole_diameter", WORLD["pole_diameter"].default) + case.get("taper", 0.0) * PLACE_HEIGHT
    return placed * (1.0 + case.get("diameter_error_share", 0.0)) + case.get("diameter_error", 0.0)


def check_case(case: dict[str, Any], where: str) -> None:
    """What only a whole case can get wrong: the diameter the controller is told."""
    d = told_diameter(case)
    share = case.get("diameter_error_share", 0.0)
    if not -1.0 < share <= 1.0:
        raise ConfigError(f"{where}: world.diameter_error_share = {share:g}: a share of the diameter, "
                          f"in -1..1 (0.1: the user tells 10 % more)")
    if not d > 0:
        raise ConfigError(f"{where}: world.diameter_error = {case.get('diameter_error', 0):g} m: the "
                          f"controller would be told a pole of {d:.3g} m")


def check_robot(case: dict[str, Any], where: str) -> None:
    """A robot file with the spec's changes made, validated as a robot file is."""
    try:
        robot_from_dict(tomllib.loads(case["robot_toml"]), source=f"robot {case['robot']}")
    except HelisnakeError as e:
        raise ConfigError(f"{where}: robot: {e}") from None
