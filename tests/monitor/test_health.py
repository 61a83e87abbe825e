"""servo_fault on one telemetry sample at a time, by hand (docs/mutation.md: the gate found
no direct test of it): which sample is a fault, which kind, naming which servo. The limits are
the documented ones: the supply range 12–18.9 V, 70 °C, the load threshold the caller gives."""

import dataclasses

import pytest

from helisnake.controller.health import FaultKind, HealthLimits, servo_fault
from helisnake.link import ServoState

LIMITS = HealthLimits(max_load=0.8)


def sample(answered=True, error=0, torque=1.0, voltage=16.0, temperature=40.0):
    return ServoState(3, 4, "joint", answered, False, error, 0.0, 0.0, torque, voltage, temperature, 1.0)


def fault(**kw):
    return servo_fault(sample(**kw), LIMITS, "joint 2 roll (id 4)", 4)


def test_a_good_sample_is_no_fault():
    assert fault() is None
    assert fault(voltage=12.0) is None and fault(voltage=18.9) is None and fault(temperature=70.0) is None
    assert fault(torque=-0.79 * 3.7) is None


def test_a_silent_servo_is_a_timeout_before_anything_it_did_not_say():
    f = fault(answered=False, error=0x20, voltage=0.0)
    assert f.kind == FaultKind.SERVO_TIMEOUT and f.servo_id == 4 and "did not answer" in f.message


@pytest.mark.parametrize("bits, kind", [(0x20, FaultKind.OVERLOAD), (0x24, FaultKind.OVERLOAD),
                                        (0x04, FaultKind.SERVO_ERROR), (0x01, FaultKind.SERVO_ERROR),
                                        (0x40, FaultKind.SERVO_ERROR)])
def test_every_error_bit_is_a_fault_the_overload_bit_an_overload(bits, kind):
    f = fault(error=bits)
    assert f.kind == kind and f.servo_id == 4 and f"error 0x{bits:02X}" in f.message


@pytest.mark.parametrize("share, faults", [(0.79, False), (0.81, True), (-0.81, True)])
def test_a_load_beyond_the_threshold_either_way_is_an_overload(share, faults):
    f = fault(torque=share * 3.7)  # Present Load × 3.7 N·m stall
    assert (f is not None and f.kind == FaultKind.OVERLOAD and "81% of stall" in f.message) == faults


@pytest.mark.parametrize("volts, faults", [(11.9, True), (12.1, False), (18.8, False), (19.0, True)])
def test_a_supply_outside_12_to_18_9_volts(volts, faults):
    f = fault(voltage=volts)
    assert (f is not None and f.kind == FaultKind.VOLTAGE) == faults


@pytest.mark.parametrize("celsius, faults", [(69.5, False), (70.5, True)])
def test_hotter_than_70_degrees(celsius, faults):
    f = fault(temperature=celsius)
    assert (f is not None and f.kind == FaultKind.TEMPERATURE) == faults


def test_limits_are_checked_and_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        LIMITS.max_temperature = 90.0
    assert HealthLimits(max_load=0.5).max_load == 0.5
    # a fault is kept (the result's list, the summary, the log) as it was raised
    f = fault(error=0x20)
    with pytest.raises(dataclasses.FrozenInstanceError):
        f.kind = FaultKind.SERVO_ERROR
