"""The twin's step and what its grip force rests on besides the robot and the pole: one home
for their defaults, without MuJoCo (sim/world.py's URL options are declared from them).

The grip force of a position servo pressed against a pole is its compliance law at a
position error of a few units: the margin (deadband, 1 unit) and the punch (32 of 1023)
decide much of it, and the contacts' softness decides how far the coil sinks into the
pole before it presses. A real servo's margin and punch are the maker's figures, not a
measurement; so the twin may apply them scaled while the controller reads the nominal law
(README "Convergence and sensitivity").
"""

from __future__ import annotations

from dataclasses import dataclass

# s; outcomes (not only speeds) converged: README "Convergence and sensitivity"
TIMESTEP = 0.002
CONTACT_TIME = 0.005  # s, the contacts' solref time constant: ~0.2 mm penetration, not the default's ~1 mm


@dataclass(frozen=True)
class Tuning:
    """sim/world.py's step, servo_margin, servo_punch and contact_time, for one twin."""

    step: float = TIMESTEP  # s, the physics step
    margin: float = 1.0  # scale on the joints' compliance margin (deadband) the servos really apply
    punch: float = 1.0  # scale on the punch they really apply
    contact_time: float = CONTACT_TIME  # s, the wheel contacts' solref time constant (their softness)
