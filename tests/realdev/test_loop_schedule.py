"""The control loop's timing (controller/schedule.py): deadlines that do not drift, the
lateness histogram against numpy's percentiles, and the wall-clock section (real-time
priority where allowed, the collector's start-up objects frozen) left as it was found."""

from __future__ import annotations

import gc
import math
import os

import numpy as np
import pytest

from helisnake.controller.schedule import (CATCH_UP_S, LATE_BIN_S, LATE_MAX_S, CycleSchedule,
                                           LatenessHistogram, wall_clock_section)
from helisnake.link.clock import RealClock, VirtualClock


def test_deadlines_are_one_period_apart_from_the_first_whatever_the_work():
    s = CycleSchedule()
    t, period = 100.0, 0.01
    first = s.next(t, period)
    assert first == pytest.approx(t + period)
    rng = np.random.default_rng(1)
    for k in range(2, 200):
        t = s.deadline + rng.uniform(0.0, 0.008)  # woke late, worked: the next cycle starts later
        assert s.next(t, period) == pytest.approx(100.0 + k * period)  # a sleep-after-work drifts here


def test_a_late_cycle_is_caught_up_a_blocked_one_or_a_new_rate_restarts():
    s = CycleSchedule()
    s.next(0.0, 0.01)
    assert s.next(0.01 + 0.03, 0.01) == pytest.approx(0.02)  # 30 ms late: caught up (deadline passed)
    assert s.next(1.0, 0.01) == pytest.approx(1.01)  # far beyond CATCH_UP_S: no burst of cycles
    assert 1.0 - 0.02 > CATCH_UP_S
    assert s.next(1.0, 0.02) == pytest.approx(1.02)  # a new phase's rate: a new schedule


def test_lateness_is_start_minus_deadline():
    s = CycleSchedule()
    s.next(0.0, 0.01)
    s.started(0.0103)
    assert s.late.n == 1 and s.late.max_s == pytest.approx(0.0003)
    s.next(0.0104, 0.01)
    s.started(0.0199)  # early (cannot be, but a clock's rounding): counted on time
    assert s.late.n == 2 and s.late.quantile(0.0) == pytest.approx(LATE_BIN_S)


def test_histogram_quantiles_match_numpy_to_one_bin_and_are_never_below():
    rng = np.random.default_rng(7)
    late = np.concatenate([rng.exponential(3e-4, 5000), rng.uniform(0.002, 0.02, 60)])
    h = LatenessHistogram()
    for x in late:
        h.add(float(x))
    assert h.n == len(late) and h.max_s == pytest.approx(late.max())
    for q in (0.5, 0.9, 0.99, 0.999):
        ref = float(np.quantile(late, q, method="inverted_cdf"))
        assert ref <= h.quantile(q) <= ref + LATE_BIN_S
    assert math.isnan(LatenessHistogram().quantile(0.99))


def test_histogram_counts_what_is_beyond_its_range_in_its_last_bin():
    h = LatenessHistogram()
    h.add(3 * LATE_MAX_S)
    assert h.n == 1 and h.quantile(0.99) == pytest.approx(3 * LATE_MAX_S)
    assert len(h.counts) < 5000  # bounded: a long climb does not grow it


def test_a_simulators_clock_leaves_the_thread_and_collector_alone():
    policy = os.sched_getscheduler(0)
    with wall_clock_section(VirtualClock(lambda: 0.0, lambda s: None)) as priority:
        assert priority is None
        assert os.sched_getscheduler(0) == policy
        assert gc.get_freeze_count() == 0


def test_the_wall_clock_section_is_left_as_found():
    policy, prio = os.sched_getscheduler(0), os.sched_getparam(0).sched_priority
    garbage = [object() for _ in range(1000)]
    with wall_clock_section(RealClock()) as priority:
        assert gc.get_freeze_count() >= len(garbage)  # the start-up objects out of the collector
        assert priority is not None
        if priority.realtime:
            assert os.sched_getscheduler(0) == os.SCHED_FIFO
        else:
            assert os.sched_getscheduler(0) == policy and "normal priority" in priority.detail
    assert gc.get_freeze_count() == 0
    assert (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority) == (policy, prio)


def test_the_wall_clock_section_says_why_without_permission(monkeypatch):
    def refused(*args):
        raise PermissionError(1, "Operation not permitted")
    monkeypatch.setattr(os, "sched_setscheduler", refused)
    with wall_clock_section(RealClock()) as priority:
        assert not priority.realtime
        assert "Operation not permitted" in priority.detail and "rtprio" in priority.detail
