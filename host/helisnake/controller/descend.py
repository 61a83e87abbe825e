"""Getting a robot down: from the coil it holds on the pole, drive down, hold, and at
the foot of the pole (only there) unwrap.

This is the way down after a fault left the robot in hold somewhere up the pole
(`helisnake descend`). It runs the climb's own phases and exit paths (every way
out ends in HOLD) but starts where a climb ends: there is no wrap. Before any
motion it checks that the joints really are in the coil the plan describes, since
driving the wheels of a robot that is not gripping the pole would slide it off, and
goes on from the goals they hold: the same grip as the climb's.
"""

from __future__ import annotations

import math

import numpy as np

from helisnake.controller.climber import ERR_ALARMS, CheckFailed, Climber
from helisnake.controller.phases import PhaseName
from helisnake.errors import HelisnakeError
from helisnake.servo.dxl import GOAL_POSITION, READ
from helisnake.servo.mapping import joint_angles_from_positions


class Descender(Climber):
    """`plan.height` is how far to go down (m, > 0); `plan.descend` asks for the unwrap
    at the bottom. The pole and pitch must be those of the climb; the squeeze is the one the
    joints hold (their Goal Positions read back), the plan's only when a servo does not say.
    With a height sensor it is measured from where the descent starts."""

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
        held = self._held_goals()
        self.goal = coil.copy() if held is None else held
        # the squeeze loop holds the grip from the coil found (squeeze.py), as through a climb:
        # from the squeeze the joints hold, not the plan's (on the twin the climb's loop left
        # 2.25 mm on the paper's pole where the plan says 2.5: re-pressing that jumped a roll
        # joint to its stall deflection as the wheels started)
        self._loop_live = self.loop is not None
        if self.loop is not None and held is not None:
            self.loop.hold_from(held)
        if self.height is not None:
            self._zero_height()
        self._drive(PhaseName.DESCEND, -self.velocity.wheel_speed, -self.plan.height)
        self.result.reached = True
        self._hold()
        if self.plan.descend:
            self._unwrap()

    def _zero_height(self) -> None:
        """Hold for the settle time: the height sensor's range standing here is height 0, so the
        way down is measured (and closes on it) and a slide is caught, as on the way up. In hold,
        not the climb's settle: after a drive the wheels' loads keep their gearboxes' friction
        (on the twin 4.1 times the weight's share standing after the climb), which the settle's
        standing checks would take for a robot heavier than planned."""
        self._enter(PhaseName.HOLD)
        self._command_wheels(0.0)
        self.link.hold()
        self.link.ranges.clear()
        t_end = self._now() + self.plan.settle_time
        while self._now() < t_end:
            self._cycle(1.0 / self.plan.rate, send=False)
        self._start_height()

    def _zeroing_height(self) -> bool:
        return self._phase == PhaseName.HOLD and self.height is not None and not self.height.started

    def _held_goals(self) -> np.ndarray | None:
        """(n-1, 3) rad: the goals the joint servos hold (Goal Position, read through the bridge),
        where the climb or a fault's hold left them; None when a servo does not say."""
        units = np.zeros(self.n_joints, dtype=np.int64)
        for index in range(self.n_joints):
            try:
                st = self.link.passthrough(self.robot.servo_ids[index], READ, bytes([GOAL_POSITION, 2]))
            except HelisnakeError:
                return None
            if st is None or st.error & ~ERR_ALARMS or len(st.params) != 2:
                return None
            units[index] = st.params[0] | st.params[1] << 8
        return joint_angles_from_positions(self.robot, units.reshape(-1, 3))
