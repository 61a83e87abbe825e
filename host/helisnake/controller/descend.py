"""Getting a robot down: from the coil it holds on the pole, drive down, hold, and at
the foot of the pole (only there) unwrap.

This is the way down after a fault left the robot in hold somewhere up the pole
(`helisnake descend`). It runs the climb's own phases and exit paths (every way
out ends in HOLD) but starts where a climb ends: there is no wrap. Before any
motion it checks that the joints really are in the coil the plan describes, since
driving the wheels of a robot that is not gripping the pole would slide it off.
"""

from __future__ import annotations

import math

import numpy as np

from helisnake.controller.climber import CheckFailed, Climber
from helisnake.controller.phases import PhaseName


class Descender(Climber):
    """`plan.height` is how far to go down (m, > 0); `plan.descend` asks for the unwrap
    at the bottom. The pole, pitch and squeeze must be those of the climb."""

    rises = False  # it goes down: the floor only comes nearer the height sensor
    coil_tolerance = math.radians(5.0)  # rad, joints' distance from the coil accepted as "coiled"

    def _sequence(self) -> None:
        coil = self.grip.final if self.grip else self.wrap.final
        self._connect_and_check([coil, self.wrap.final, np.zeros_like(coil)])
        coil = self.grip.final if self.grip else self.wrap.final  # the pole may be measured by now (pole_feel.py)
        present = self._present()
        off = np.abs(present - coil)
        if not np.all(off <= self.coil_tolerance):
            worst = int(np.nanargmax(np.where(np.isfinite(off), off, np.inf)))
            raise CheckFailed(
                f"check failed: the joints are not in the coil of this pole and pitch ({self.robot.servo_labels[worst]} "
                f"is {math.degrees(float(off.flat[worst])):.1f}° from it); descend starts from the coil "
                f"a climb left the robot in, with the same --pole-diameter, --pitch and --squeeze")
        self.goal = coil.copy()
        # the squeeze loop holds the grip from the coil found (squeeze.py), as through a climb
        self._loop_live = self.loop is not None
        self._drive(PhaseName.DESCEND, -self.velocity.wheel_speed, -self.plan.height)
        self.result.reached = True
        self._hold()
        if self.plan.descend:
            self._unwrap()
