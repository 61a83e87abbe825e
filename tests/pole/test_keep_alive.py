"""The re-plan on a felt pole keeps the link alive (issue 16 section 2): on a wall-clock port the
bridge's failsafe trips when no frame arrives for its watchdog time (SPEC.md "Failsafe": 250 ms
by default), and the climb planned again on the measured pole takes 0.1-0.2 s of CPU at load 3-9,
more on a loaded machine; between two control cycles it once tripped the failsafe.

The reference for the gaps is the capture (`--capture`): every host frame as the link wrote it,
with its time on the link's clock, decoded by the capture's own describer."""

import math
import threading
import time

import pytest

from helisnake.cli import build_parser, climb_cmd
from helisnake.link.clock import RealClock
from helisnake.protocol import spec

WINDOW_S = spec.WATCHDOG_MS_DEFAULT / 1000  # the bridge's failsafe window as it ships
SLOW_S = 0.4  # s added to the re-plan: a planner on a machine loaded past the failsafe window


class _SimClock:
    """A simulator's clock: its time waits for the host."""

    def __init__(self):
        self.t = 0.0

    def now(self):
        return self.t

    def sleep(self, s):
        self.t += s


def test_work_beside_the_loop_keeps_the_loop_waiting_on_the_link():
    """On the wall clock the work runs on another thread while the caller's wait goes on every
    period; its value (or its exception) comes back to the caller."""
    from helisnake.controller.schedule import beside_the_loop

    calls = []

    def wait(period):
        calls.append(time.monotonic())
        time.sleep(period)

    def work():
        calls.append(threading.current_thread() is threading.main_thread())
        time.sleep(0.3)
        return 42

    t0 = time.monotonic()
    assert beside_the_loop(RealClock(), work, wait, 0.02) == 42
    took = time.monotonic() - t0
    assert calls[0] is False or calls[1] is False  # the work ran on another thread
    waits = [c for c in calls if not isinstance(c, bool)]
    assert took >= 0.3 and len(waits) >= 5
    gaps = [b - a for a, b in zip([t0] + waits, waits + [t0 + took])]
    assert max(gaps) < 0.15, gaps  # the caller's waits went on through the work

    def broken():
        raise ValueError("no plan")

    with pytest.raises(ValueError, match="no plan"):
        beside_the_loop(RealClock(), broken, wait, 0.02)


def test_on_a_simulators_clock_the_work_runs_inline():
    """A simulator's clock stands still while the host computes: no time passes for its bridge,
    so nothing is waited and the run stays the same from run to run."""
    from helisnake.controller.schedule import beside_the_loop

    clock = _SimClock()
    waited = []
    assert beside_the_loop(clock, lambda: threading.current_thread() is threading.main_thread(),
                           waited.append, 0.02) is True
    assert waited == [] and clock.t == 0.0


def host_frames(capture):
    """(t, name) of every host frame sent, from the capture file."""
    out = []
    for line in capture.read_text().splitlines():
        if line.startswith("#"):
            continue
        parts = line.split()
        if parts[1] == "tx":
            out.append((float(parts[0]), parts[4].split("(")[0]))
    return out


@pytest.mark.slow
def test_a_felt_wrap_on_a_wall_clock_port_keeps_the_bridges_failsafe_fed(tmp_path, capsys):
    """sim://?realtime=1, its bridge on the wall clock, the pole left out: a felt wrap whose re-plan takes SLOW_S
    longer than it does (a loaded machine). No frame gap from the wrap's start to the climb
    comes near the failsafe window, the failsafe never trips, and the climb goes on. (Before
    the re-plan ran beside the loop: a 0.4 s gap and a failsafe fault.)"""
    capture, summary = tmp_path / "cap.txt", tmp_path / "s.json"
    args = build_parser().parse_args(["climb", "--port", "sim://?realtime=1", "--height", "0.005", "--capture", str(capture),
                                      "--summary-json", str(summary)])
    job = climb_cmd._plan(args)  # noqa: SLF001 - the command's own steps, its planner slowed
    replan = job.replan

    def slow(d):
        time.sleep(SLOW_S)
        return replan(d)

    job.replan = slow
    from contextlib import ExitStack

    with ExitStack() as stack:
        climb_cmd._open_outputs(args, stack, job)  # noqa: SLF001
        link = climb_cmd._open_link(args, stack, job)  # noqa: SLF001
        result = climb_cmd._climb(args, link, job)  # noqa: SLF001
        rc = climb_cmd._summarise(args, job, result)  # noqa: SLF001
    out = capsys.readouterr().out
    assert "pole measured" in out
    assert not [f for f in result.faults if f.kind == "failsafe"], result.faults
    assert rc == 0, result.faults
    wrap = next(p for p in result.phases if p.name == "wrap")
    climb = next(p for p in result.phases if p.name == "climb")
    # the capture's times count from the outputs' opening, the phases' from the run's start a few
    # ms later (climb_cmd._Capture, _Job.origin): the span below is taken a cycle wide
    frames = [t for t, _ in host_frames(capture)]
    during = [t for t in frames if wrap.start_s <= t <= climb.start_s]
    gap = max(b - a for a, b in zip(during, during[1:]))
    assert gap < WINDOW_S / 2, f"longest gap between host frames {gap * 1e3:.0f} ms"
    assert math.isfinite(job.measured)
