"""The thermally constrained climb speed (`climb --speed auto`), as in Trujillo & Cutkosky's
climbing robot: the fastest climb that keeps every servo below its temperature limit with a
margin.

Three bounds:

- The wheels' speed–torque line. A DC motor at full duty gives τ(ω) = τ_s (1 − ω/ω₀), and
  stall torque and no-load speed both scale with the supply (model/thermal.py: the twin's
  laws stand for RATED_SUPPLY_V). A climb at wheel speed ω must leave the most loaded wheel
  WHEEL_TORQUE_MARGIN times the torque it needs, so

      ω ≤ ω₀(V) (1 − WHEEL_TORQUE_MARGIN · τ_need / τ_s(V)).

- The heat. A servo's winding heats by I²R with I set by the torque it delivers (thermal.py),
  not by its speed: holding the coil costs the same heat each second at any speed, so a
  faster climb reaches the top, and comes back down, with less heat spent. The limit
  therefore sets the slowest speed at which the rest of the trip (up, then down at the
  descent speed, plus a reserve) ends before the hottest servo reaches its limit less the
  margin; the fastest speed is the wheels'. When even that is too slow, no speed keeps
  every servo below its limit: the climb goes at the fastest and the thermal guard turns it
  back in time.

- The grip. The squeeze loop (controller/squeeze.py) holds the grip at its target force, but
  it answers a disturbance over seconds, and the drive's first pull on the coil is one: the
  wheels breaking away wind the coil up and shed its normal force before the loop can press
  again. On the twin at the maker's 18.5 V rating the paper's coil ramped from rest over the
  wheels' ramp (0.3 s) to 1 m/min dips to ~33 of its 47 N and holds; to 1.5 m/min it sheds it
  all and slides, to 3 m/min likewise, and a stop from 3 m/min in one ramp slides too (plant).
  The model cannot say how fast the loop recovers, so the bound is the one speed the plan's
  grip is known to hold from rest, the plan's own (the speed every climb starts at), as a
  step: a climb rises from rest to it, then by at most it per re-choice, once rolling (a
  step from a rolling coil asks less of the grip than the breakaway), and ramps back down
  to rest over as many wheel ramps as it rose by steps.
"""

from __future__ import annotations

import math

from helisnake.model import thermal
from helisnake.model.robot import Robot

WHEEL_TORQUE_MARGIN = 2.0  # the torque the fastest wheel speed still leaves, over what the wheel needs
TEMPERATURE_MARGIN_C = 5.0  # °C below each servo's limit the trip must end at
TRIP_RESERVE_S = 15.0  # s for the stops and the hold at the foot (the thermal guard's reserve)


def wheel_speed_ceiling(robot: Robot, supply_v: float, load: float) -> float:
    """rad/s: the fastest wheel speed at which a wheel servo at `supply_v` V still gives
    WHEEL_TORQUE_MARGIN times `load` (its need, a share of the rated stall torque); 0 when
    it cannot even stand."""
    scale = float(thermal.supply_scale(max(supply_v, 0.0)))
    if scale <= 0:
        return 0.0
    return max(0.0, robot.wheel_no_load_speed * scale * (1.0 - WHEEL_TORQUE_MARGIN * abs(load) / scale))


def grip_ceiling(running: float, step: float) -> float:
    """m/s: the fastest climb the squeeze loop's grip holds when the wheels ramp to it from
    `running` m/s (0: from rest), `step` being the speed the grip is known to hold ramped
    from rest (see the module docstring)."""
    return abs(running) + step


def climb_speed(robot: Robot, pitch: float, wheel_speed: float) -> float:
    """m/s up the pole for a wheel speed (rad/s): v = ω r_w sin φ (model/velocity.py)."""
    return wheel_speed * robot.wheel_radius * math.sin(pitch)


def trip_time(speed: float, to_go: float, down: float, descent_speed: float) -> float:
    """s the rest of the trip takes: `to_go` m up at `speed`, then `down` m at
    `descent_speed` (m/s), plus the reserve."""
    up = to_go / speed if speed > 0 else math.inf
    return up + down / descent_speed + TRIP_RESERVE_S


def slowest_speed(time_left: float, to_go: float, down: float, descent_speed: float) -> float:
    """m/s: the slowest climb whose trip (trip_time) ends within `time_left` s; inf when none does."""
    spare = time_left - down / descent_speed - TRIP_RESERVE_S
    if to_go <= 0:
        return 0.0 if spare >= 0 else math.inf
    return to_go / spare if spare > 0 else math.inf
