"""The world's step, servo_margin, servo_punch and contact_time reach the twin's model and its
servo law (the convergence and sensitivity sweeps vary them: sim/physics/README.md)."""
import numpy as np

from helisnake.servo.dxl import CW_MARGIN, PUNCH
from helisnake.sim.physics.tuning import CONTACT_TIME, TIMESTEP, Tuning
from helisnake.sim.urlhandler.options import parse_query
from helisnake.sim.world import OPTIONS, world_from

from .conftest import Rig


def test_the_url_options_build_the_twins_tuning():
    w = world_from(parse_query("plant=physics&step=0.001&servo_margin=1.3&servo_punch=0.7&contact_time=0.0065",
                               OPTIONS))
    assert w.tuning == Tuning(step=0.001, margin=1.3, punch=0.7, contact_time=0.0065)
    assert world_from(parse_query("plant=physics", OPTIONS)).tuning == Tuning(TIMESTEP, 1.0, 1.0, CONTACT_TIME)


def _twin(tuning):
    rig = Rig(tuning=tuning)
    rig.grip(settle=0.02)  # let go on the pole: the register image read into the servo law
    return rig


def test_the_step_and_the_contacts_softness_are_the_models():
    rig = _twin(Tuning(step=0.001, contact_time=0.008))
    assert rig.twin.model.opt.timestep == 0.001
    assert np.all(rig.twin.model.geom_solref[:, 0] == 0.008)
    assert np.all(_twin(None).twin.model.geom_solref[:, 0] == CONTACT_TIME)


def test_the_servo_law_applies_the_scaled_margin_and_punch():
    """Margin 1 unit and punch 32 as written; the twin's servos apply 1.5 and 0.5 times them:
    1.2 units off the goal is inside the wider deadband, and beyond it the ramp starts lower."""
    plain, scaled = _twin(None), _twin(Tuning(margin=1.5, punch=0.5))
    sid = int(plain.robot.joint_ids.ravel()[0])
    assert plain.bus.servo(sid).get(CW_MARGIN) == 1 and plain.bus.servo(sid).get(PUNCH) == 32
    law_a, law_b = plain.twin._drive.compliance, scaled.twin._drive.compliance
    assert law_a.duty(np.array([1.2]))[0] > 0.0 and law_b.duty(np.array([1.2]))[0] == 0.0
    assert 0.0 < law_b.duty(np.array([1.6]))[0] < law_a.duty(np.array([1.6]))[0]
    assert law_b.punch[0] == 0.5 * law_a.punch[0]
