"""The simulated world behind a sim:// or simavr:// port: which plant, which robot, which pole.

It is described by the port's URL, never by what the controller is told: a
climb's `--robot`, `--pole-diameter` or plan do not reach it. So a mistake in
the user's robot file (a wheel's sign, a joint's offset) is a mismatch with the
world, as it would be on the real robot.

URL options, shared by sim:// and simavr:// (OPTIONS below; their list is appended to this
docstring and README's "Ports" section is checked against it):
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from helisnake.errors import ConfigError
from helisnake.model import thermal
from helisnake.model.robot import Robot, default_robot, load_robot
from helisnake.sim.bus import VirtualBus
from helisnake.sim.physics.tuning import CONTACT_TIME, TIMESTEP, Tuning
from helisnake.sim.physics.pole import PAPER_MU, PAPER_POLE_DIAMETER, RANGES, Pole
from helisnake.sim.rangefinder import CONE, FAULTS, Rangefinder, RangefinderSpec
from helisnake.sim.urlhandler.options import Number, Option, Query, Text, choice, usage

PHYSICS = ("plant", "physics")  # what the other plants do not model
TOF = ("sensor", "tof")  # the height sensor's options
SLIDE_SPEED = 0.2  # m/s down the pole while an injected slide lasts
OPTIONS: tuple[Option, ...] = (
    choice("plant", ("kinematic", "physics", "none"),
           "kinematic: the coil as a rigid screw on the pole (sim.plant), fast; physics: the "
           "MuJoCo twin (sim.physics); none: servos only"),
    Text("robot", None, "the robot that exists in the world (default: the paper's)",
         needs="a robot TOML file", metavar="FILE.toml"),
    Number("pole_diameter", PAPER_POLE_DIAMETER, "m, the pole's diameter at the floor", *RANGES["diameter"]),
    Number("mu", PAPER_MU, "wheel-on-pole friction", *RANGES["mu"], requires=PHYSICS),
    Number("taper", 0.0, "m of diameter per m of height", *RANGES["taper"], requires=PHYSICS),
    Number("mass", 1.0, "scale on the robot's masses", 0.1, 10.0, requires=PHYSICS),
    choice("sensor", ("none", "tof"),
           "none: no height sensor; tof: a VL53L1X on the bottom link looking down at the floor, "
           "read by the bridge (sim.rangefinder)"),
    Number("sensor_floor", RangefinderSpec.floor, "m, the sensor's height above the floor at the start",
           0.05, 3.0, requires=TOF),
    Number("sensor_reach", RangefinderSpec.reach, "m from the sensor's axis out to the pole's surface",
           0.0, 1.0, above=True, requires=TOF),
    Number("sensor_cone", math.degrees(CONE), "°, the sensor's full field of view", 15.0, 27.0, requires=TOF),
    Number("sensor_noise", RangefinderSpec.noise, "m, standard deviation of one reading", 0.0, 0.05,
           requires=TOF),
    Number("sensor_dropout", 0.0, "probability a reading fails for too little light (a dark or shiny floor)",
           0.0, 1.0, what="a probability", requires=TOF),
    choice("sensor_fault", FAULTS, "none; unplugged: no answer on the TWI; garbage: a wrong model id; "
           "dark: every reading a signal fail; from sensor_fault_at on", requires=TOF),
    Number("sensor_fault_at", 0.0, "s of simulated time the sensor fault starts", 0.0,
           requires=("sensor_fault", None)),
    Number("slide_at", math.inf, "s of simulated time the coil starts sliding down the pole while its wheels "
           "turn (the grip lost to their drive, as on a fresh pole); stopped wheels hold it again", 0.0,
           named={"never": math.inf},
           requires=("plant", "kinematic")),
    Number("slide", 0.05, f"m the coil slides, at {SLIDE_SPEED:g} m/s", 0.0, 1.0, requires=("slide_at", None)),
    Number("ambient", thermal.DEFAULT_AMBIENT_C, "°C of the air around the servos (their operating range)",
           *thermal.AMBIENT_RANGE_C, requires=PHYSICS),
    Number("battery", thermal.DEFAULT_CAPACITY_AH, "A·h of the 4S LiPo pack, charged full; it must give "
           "every servo's stall current", *thermal.CAPACITY_RANGE_AH, requires=PHYSICS),
    # what the twin's grip force rests on (sim/physics/README.md "Convergence and sensitivity")
    Number("step", TIMESTEP, "s, the twin's physics step", 2.5e-4, 4e-3, requires=PHYSICS),
    Number("servo_margin", 1.0, "scale on the compliance margin (deadband) the twin's joint servos really "
           "apply; the controller reads the nominal law", 0.0, 3.0, requires=PHYSICS),
    Number("servo_punch", 1.0, "scale on the punch the twin's joint servos really apply", 0.0, 3.0,
           requires=PHYSICS),
    Number("contact_time", CONTACT_TIME, "s, the wheel contacts' softness (MuJoCo solref time constant)",
           1e-3, 0.05, requires=PHYSICS),
)

__doc__ += usage(OPTIONS)


@dataclass(frozen=True)
class World:
    """What exists in the simulation."""

    plant: str = "kinematic"
    robot: Robot | None = None  # None: the paper's robot
    pole: Pole = Pole()
    mass: float = 1.0
    sensor: RangefinderSpec | None = None  # None: no height sensor
    slide_at: float = math.inf  # s, an injected slide's start (kinematic plant)
    slide: float = 0.0  # m it slides
    ambient: float = thermal.DEFAULT_AMBIENT_C
    battery: thermal.BatterySpec = thermal.BatterySpec()
    tuning: Tuning = Tuning()  # the twin's step, its servos' margin and punch, its contacts' softness

    @property
    def world_robot(self) -> Robot:
        return self.robot if self.robot is not None else default_robot()

    def describe(self) -> str:
        """The world in a few words, for the line that says a port is simulated."""
        robot = self.robot.source if self.robot is not None else "the paper's robot"
        pole = f"pole {self.pole.diameter:g} m"
        if self.plant == "physics":
            pole += f", mu {self.pole.mu:g}" + (f", taper {self.pole.taper:g}" if self.pole.taper else "")
        return f"{self.plant} plant, {robot}, {pole}"

    def install(self, bus: VirtualBus) -> Any:
        """Put this world's plant on `bus`; returns the object whose `state` is its ground
        truth (controller.recorder.PlantView), or None for plant=none and for a bus that
        lacks one of the world robot's servos (a factory-fresh or half-provisioned bus: there
        is no robot to put on the pole, and a climb's check phase names what is missing)."""
        on_bus = {s.id for s in bus.servos}
        if self.plant == "none" or not set(self.world_robot.servo_ids) <= on_bus:
            return None
        if self.plant == "physics":
            from helisnake.sim.physics.twin import install  # imports mujoco only when asked for
            return install(bus, self.world_robot, self.pole, self.mass, self.ambient, self.battery, self.tuning)
        from helisnake.sim.plant_hook import install as kinematic
        hook = kinematic(bus, self.world_robot, self.pole.radius)
        hook.slide_at, hook.slide_left, hook.slide_speed = self.slide_at, self.slide, SLIDE_SPEED
        return hook

    def rangefinder(self, plant: Any) -> Rangefinder | None:
        """The world's height sensor watching `plant` (install's result), or None when none is
        fitted. Without a plant (plant=none, no robot on the bus) it sees the floor at rest."""
        if self.sensor is None:
            return None
        return Rangefinder(self.sensor, (lambda: 0.0) if plant is None else (lambda: plant.state.height))


def world_from(query: Query) -> World:
    """The World a parsed URL query describes (`query` holds OPTIONS among others);
    ConfigError, one line, for a robot file or a pole that cannot be."""
    robot = load_robot(query["robot"]) if query["robot"] is not None else None
    try:
        pole = Pole(diameter=query["pole_diameter"], mu=query["mu"], taper=query["taper"])
    except ConfigError as e:
        raise ConfigError(f"pole: {e}") from None
    sensor = None
    if query["sensor"] == "tof":
        sensor = RangefinderSpec(floor=query["sensor_floor"], reach=query["sensor_reach"],
                                 cone=math.radians(query["sensor_cone"]), noise=query["sensor_noise"],
                                 dropout=query["sensor_dropout"], fault=query["sensor_fault"],
                                 fault_at=query["sensor_fault_at"])
    battery = thermal.BatterySpec(query["battery"])
    battery.check((robot or default_robot()).n_servos)
    tuning = Tuning(step=query["step"], margin=query["servo_margin"], punch=query["servo_punch"],
                    contact_time=query["contact_time"])
    return World(plant=query["plant"], robot=robot, pole=pole, mass=query["mass"], sensor=sensor,
                 slide_at=query["slide_at"], slide=query["slide"] if "slide_at" in query.given else 0.0,
                 ambient=query["ambient"], battery=battery, tuning=tuning)
