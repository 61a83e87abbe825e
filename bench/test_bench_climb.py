"""Host control loop on sim:// with telemetry: sustained rate and host CPU per cycle.

The rate is counted on the simulator's virtual clock, which models the host
link's byte times (115200 bit/s) and the bus, so it is what the wire allows
the loop, independent of this machine. CPU time is the process CPU time spent
outside the simulated board (its `advance`), divided by the cycles: the host
code's own cost per cycle (link, controller, checks), reported, not asserted.
"""
import math
import time

from helisnake.controller.climber import Climber, ClimbPlan
from helisnake.link import BridgeClient
from helisnake.model.robot import default_robot

RATE_HZ = 250.0
TARGET_HZ = 200.0


class Counter:
    def __init__(self):
        self.times = []  # climb cycles
        self.cycles = 0  # every cycle, all phases

    def __call__(self, c):
        self.cycles += 1
        if c.phase == "climb":
            self.times.append(c.t)


def test_bench_climb_loop_rate_and_cpu():
    robot = default_robot()
    link = BridgeClient.open("sim://", robot, connect=False)
    board = link.port.board
    sim_cpu = [0.0]
    advance = board.advance

    def timed_advance(dt):
        t0 = time.process_time()
        advance(dt)
        sim_cpu[0] += time.process_time() - t0

    link.port.clock._advance = timed_advance
    counter = Counter()
    plan = ClimbPlan(pole_diameter=0.145, pitch=math.radians(15), speed=1 / 60, height=0.1,
                     rate=RATE_HZ, hold_time=0.1)
    climber = Climber(link, robot, plan, observer=counter, port_name="sim://")
    cpu0, sim0 = time.process_time(), sim_cpu[0]
    result = climber.run()
    cpu = time.process_time() - cpu0
    assert result.ok, result.faults
    t = counter.times
    cycles = len(t) - 1
    rate = cycles / (t[-1] - t[0])
    periods = [b - a for a, b in zip(t, t[1:])]
    host_cpu = cpu - (sim_cpu[0] - sim0)
    per_cycle = host_cpu / counter.cycles
    print(f"\nbench-climb: control loop on sim:// with telemetry: {rate:.1f} Hz sustained over "
          f"{cycles} climb cycles (requested {RATE_HZ:g} Hz, target >= {TARGET_HZ:g} Hz); "
          f"slowest cycle {max(periods) * 1000:.2f} ms")
    print(f"bench-climb: host CPU per cycle {per_cycle * 1e6:.0f} us (process CPU outside the "
          f"simulated board; the whole run: {host_cpu:.2f} s host, {sim_cpu[0] - sim0:.2f} s simulator, "
          f"{counter.cycles} cycles in all phases)")
    assert rate >= TARGET_HZ
    assert max(periods) <= 1.5 / TARGET_HZ


WALL_RATE_HZ = 100.0
MIN_RATE_RATIO = 0.995  # the mean rate against the requested one, both of this run
TARGET_P99_LATE_S = 0.002  # with the loop at real-time priority: a functional check (below)


def test_bench_climb_loop_keeps_its_rate_on_the_wall_clock():
    """The climb at 100 Hz on the wall clock, over a serial device (a pseudo-terminal with the
    simulated bridge in its own process, helisnake.sim.pty_bridge): the mean rate, as a ratio
    to the requested rate, must hold (a deadline schedule, no drift from sleeping after the
    work). Jitter is each cycle's lateness, its start (the wait's return) minus its
    deadline (controller/schedule.py), over every cycle of the run. It is the operating
    system's: on this shared machine the normal scheduler wakes a sleeper p99 ~5 ms late at
    load 4, so p99 <= 2 ms is checked only when the loop got real-time priority (then the
    machine's load, printed with it, must not matter); otherwise it is printed, with why."""
    import os
    import subprocess
    import sys

    import numpy as np

    from tests.realdev.conftest import _device_priority  # a real bridge has a CPU of its own

    bridge = subprocess.Popen([sys.executable, "-m", "helisnake.sim.pty_bridge"], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True, preexec_fn=_device_priority)
    try:
        path = bridge.stdout.readline().strip()
        robot = default_robot()
        link = BridgeClient.open(path, robot, connect=False)
        counter = Counter()
        plan = ClimbPlan(pole_diameter=0.145, pitch=math.radians(15), speed=1 / 60, height=0.05,
                         rate=WALL_RATE_HZ, hold_time=0.1)
        load0 = os.getloadavg()[0]
        climber = Climber(link, robot, plan, observer=counter, port_name=path)
        result = climber.run()
        load1 = os.getloadavg()[0]
        link.close()
    finally:
        bridge.stdin.close()
        bridge.wait(timeout=10)
    assert result.ok, result.faults
    t = np.array(counter.times)
    rate = (len(t) - 1) / (t[-1] - t[0])
    late = climber.schedule.late
    p50, p99 = late.quantile(0.5), late.quantile(0.99)
    priority = climber.priority
    print(f"\nbench-climb: control loop on the wall clock over a serial device: {rate:.2f} Hz mean over "
          f"{len(t) - 1} climb cycles (requested {WALL_RATE_HZ:g} Hz, {rate / WALL_RATE_HZ:.2%}; "
          f"target >= {MIN_RATE_RATIO:.1%}); cycle start after its deadline over {late.n} cycles: "
          f"p50 {p50 * 1e3:.2f} ms, p99 {p99 * 1e3:.2f} ms, max {late.max_s * 1e3:.2f} ms "
          f"(target p99 <= {TARGET_P99_LATE_S * 1e3:g} ms); loop at {priority.detail}; "
          f"load average {load0:.2f} -> {load1:.2f} on {os.cpu_count()} cores")
    assert rate / WALL_RATE_HZ >= MIN_RATE_RATIO
    if priority.realtime:
        assert p99 <= TARGET_P99_LATE_S
