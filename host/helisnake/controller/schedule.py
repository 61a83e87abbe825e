"""The control loop's timing: a deadline schedule, how late each cycle started, and the
wall clock's real-time section.

Jitter, as the loop and `make bench` count it: a cycle's start is the moment its wait for
the deadline returns, when it takes what arrived and computes the command that goes out
next; its lateness is that moment minus the deadline, and the deadlines are one period
apart from the schedule's first (never from the last cycle's end, so they do not drift).
A cycle the machine delayed is caught up with by the next ones' shorter waits; one more
than CATCH_UP_S late (a blocking request) or at a new rate starts a new schedule, whose
first cycle counts as on time.

On the wall clock the lateness is the operating system's: measured on this 2-core machine
shared by other users' processes (load 4), `time.sleep` to a 10 ms deadline woke p99 4.6 ms
late under the normal scheduler, and sleeping to 2 ms before it and spinning did no better
(the spin is preempted too, p99 5.7 ms), while the same loop at SCHED_FIFO woke p99 0.07 ms
late. So a run on the wall clock holds its thread at a real-time priority where the process
may (root, CAP_SYS_NICE or an RLIMIT_RTPRIO, as ros2_control's controller manager does),
and freezes the garbage collector's start-up objects (`gc.freeze`) so that a full
collection does not walk the imported libraries mid-climb. The loop sleeps between cycles,
so the thread takes only its own work at that priority; the kernel's real-time throttling
(`sched_rt_runtime_us`) bounds what a runaway could take.

Work too long for one cycle (the climb planned again on a pole the wrap measured: 0.1-0.2 s
at load 3-9, near the bridge's 250 ms failsafe window) runs beside the loop (`beside_the_loop`):
on the wall clock on a worker thread, while the loop's thread goes on commanding what stands
and waiting on the link, which feeds the bridge's watchdog and takes what arrives. The longest
gap between host frames in a felt wrap on sim://?realtime=1: 95 ms (load 3-9) and 76 ms (load 19)
with the re-plan between two cycles, 32 ms (load 19) beside the loop; with the planner slowed by
0.4 s, 479 ms and a failsafe trip against 43 ms (tests/pole/test_keep_alive.py).
"""

from __future__ import annotations

import contextlib
import gc
import math
import os
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np

from helisnake.link.clock import Clock, RealClock

CATCH_UP_S = 0.05  # s a cycle may run late and still be caught up with
LATE_BIN_S = 50e-6  # the lateness histogram's resolution ...
LATE_MAX_S = 0.1  # ... and its range; later cycles are counted in its last bin
RT_PRIORITY = 50  # SCHED_FIFO priority of the loop's thread (ros2_control's default)


class LatenessHistogram:
    """Cycle lateness in LATE_BIN_S bins: bounded, however long the run."""

    def __init__(self) -> None:
        self.counts = np.zeros(int(round(LATE_MAX_S / LATE_BIN_S)) + 1, dtype=np.int64)
        self.max_s = 0.0

    def add(self, late_s: float) -> None:
        late_s = max(0.0, late_s)
        self.counts[min(int(late_s / LATE_BIN_S), len(self.counts) - 1)] += 1
        self.max_s = max(self.max_s, late_s)

    @property
    def n(self) -> int:
        return int(self.counts.sum())

    def quantile(self, q: float) -> float:
        """The q-quantile (0..1), s, to the bin's upper edge (never below the truth; the
        latest cycle's lateness in the last bin); NaN when empty."""
        n = self.n
        if n == 0:
            return math.nan
        i = int(np.searchsorted(np.cumsum(self.counts), max(1, math.ceil(q * n))))
        return self.max_s if i == len(self.counts) - 1 else min((i + 1) * LATE_BIN_S, self.max_s)


class CycleSchedule:
    """Deadlines one period apart, and the lateness of each cycle's start against its own."""

    def __init__(self) -> None:
        self.period = 0.0
        self.deadline = -math.inf
        self.late = LatenessHistogram()

    def next(self, now: float, period: float) -> float:
        """The deadline of the cycle beginning at `now`, on the same clock."""
        if period != self.period or now - self.deadline > max(period, CATCH_UP_S):
            self.period, self.deadline = period, now
        self.deadline += period
        return self.deadline

    def started(self, now: float) -> None:
        """The cycle's wait returned at `now`: its start."""
        self.late.add(now - self.deadline)


@dataclass(frozen=True)
class LoopPriority:
    """What the wall-clock section got: `realtime` True at SCHED_FIFO, else why not."""

    realtime: bool
    detail: str


def _enter_fifo() -> tuple[LoopPriority, tuple[int, int] | None]:
    """SCHED_FIFO for the calling thread where allowed; the policy to restore."""
    if not hasattr(os, "sched_setscheduler"):
        return LoopPriority(False, "no real-time scheduling on this system"), None
    try:
        saved = os.sched_getscheduler(0), os.sched_getparam(0).sched_priority
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(RT_PRIORITY))
    except OSError as e:
        return LoopPriority(False, f"normal priority ({e.strerror or e}: give the user an rtprio "
                                   f"limit or CAP_SYS_NICE for SCHED_FIFO)"), None
    return LoopPriority(True, f"SCHED_FIFO {RT_PRIORITY}"), saved


@contextlib.contextmanager
def wall_clock_section(clock: Clock) -> Iterator[LoopPriority | None]:
    """Around a run's loop: on the wall clock, the thread at real-time priority where
    allowed and the start-up objects frozen out of the collector; nothing on a simulator's
    clock (None), whose time waits for the loop."""
    if not isinstance(clock, RealClock):
        yield None
        return
    gc.collect()
    gc.freeze()
    priority, saved = _enter_fifo()
    try:
        yield priority
    finally:
        if saved is not None:
            with contextlib.suppress(OSError):
                os.sched_setscheduler(0, saved[0], os.sched_param(saved[1]))
        gc.unfreeze()


T = TypeVar("T")


def beside_the_loop(clock: Clock, work: Callable[[], T], wait: Callable[[float], None], period: float) -> T:
    """`work`'s value (or its exception), computed while `wait(period)` is called on this thread
    until it is done: on the wall clock `work` runs on a worker thread, so the link stays alive
    however long it takes; on a simulator's clock, which waits for the host, inline (the bridge
    sees no time pass). The worker keeps the loop's priority (a thread inherits SCHED_FIFO; the
    work is bounded, once a climb): at normal priority it can be preempted by other processes
    while it holds the interpreter's lock, and the loop's thread then waits for that lock
    (at load 10, gaps of up to 81 ms where the link's heartbeat alone would leave 50)."""
    if not isinstance(clock, RealClock):
        return work()
    out: dict[str, Any] = {}

    def run() -> None:
        try:
            out["value"] = work()
        except BaseException as e:  # noqa: BLE001 - raised again on the loop's thread
            out["error"] = e

    worker = threading.Thread(target=run, name="helisnake-beside-loop", daemon=True)
    worker.start()
    try:
        while worker.is_alive():
            wait(period)
    finally:
        worker.join()  # never leave it changing what the loop uses (a fault's hold comes after)
    if "error" in out:
        raise out["error"]
    return out["value"]
