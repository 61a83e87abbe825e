"""The grip's judgement (climber.grip_end_force): the force a grip ends with, against the need.

The series are shaped like the twin's 0.17 m pole left out (tests/pole/test_pole_feel_twin.py):
the loop overshoots to ~56 N while the joints reach their torque share, loosens, and the felt
force falls to ~34 N, below the 44 N need; ΣN_est jumps 5–15 N from cycle to cycle as each
joint's reading comes in. The reference is the series' own construction, not the code's output.
"""
import numpy as np
import pytest

from helisnake.controller.climber import grip_end_force
from helisnake.controller.squeeze import AVERAGE_S

NEED = 44.0  # N
CYCLE = 0.02  # s, the grip's cycle (50 Hz)


def series(*spans: tuple[float, float]) -> list[tuple[float, float]]:
    """(duration s, force N) spans, one after the other, sampled every CYCLE."""
    out, t = [], 0.0
    for duration, force in spans:
        for _ in range(round(duration / CYCLE)):
            out.append((t, force))
            t += CYCLE
    return out


def test_an_overshoot_then_a_fall_below_the_need_is_not_sufficient():
    felt = series((0.5, 56.0), (0.5, 34.0))
    # the old judgement, the mean over the grip's last second, called it sufficient
    assert np.mean([n for _, n in felt]) >= NEED
    assert grip_end_force(felt) == pytest.approx(34.0)
    assert grip_end_force(felt) < NEED


def test_a_grip_that_ends_above_the_need_after_a_dip_is_sufficient():
    felt = series((0.5, 30.0), (0.5, 48.0))
    assert grip_end_force(felt) == pytest.approx(48.0)


def test_only_the_last_round_of_the_servos_counts():
    # a fall a little longer than a round is all the judgement sees ...
    felt = series((1.0, 56.0), (AVERAGE_S + 2 * CYCLE, 34.0))
    assert grip_end_force(felt) == pytest.approx(34.0)
    # ... and a round's worth of readings before it are not in it
    felt = series((1.0, 34.0), (AVERAGE_S + 2 * CYCLE, 50.0))
    assert grip_end_force(felt) == pytest.approx(50.0)


@pytest.mark.parametrize("spike", [-25.0, +25.0])
def test_a_few_readings_off_do_not_decide(spike):
    """Up to a third of the round's cycles a joint's reading away (either way) leave the
    median where the force stands; the least or the mean of the round would move."""
    base = 47.0
    felt = series((1.0, base))
    rng = np.random.default_rng(16)
    last = [i for i, (t, _) in enumerate(felt) if t >= felt[-1][0] - AVERAGE_S]
    for i in rng.choice(last, size=len(last) // 3, replace=False):
        felt[i] = (felt[i][0], base + spike)
    assert grip_end_force(felt) == pytest.approx(base)
    assert (grip_end_force(felt) >= NEED) is (base >= NEED)


def test_noise_about_a_force_below_the_need_is_still_below_it():
    rng = np.random.default_rng(7)
    felt = [(t, n + rng.normal(0.0, 6.0)) for t, n in series((0.5, 58.0), (1.0, 36.0))]
    assert grip_end_force(felt) < NEED


def test_no_series_is_no_force():
    assert np.isnan(grip_end_force([]))
