"""The client's deadlines and liveness where a slip would show only on a slow bus, a short
watchdog or a second look at the bridge (docs/mutation.md: the gate's survivors). Virtual
time in sim://, the servos and the bridge both at `servo_baud`."""

import dataclasses

import numpy as np
import pytest

from helisnake.errors import ConfigError
from helisnake.link import LinkLost
from helisnake.model.robot import default_robot
from helisnake.protocol import codec, spec
from helisnake.sim.bus import WHEEL_IDS
from helisnake.sim.servo import MOVING_SPEED

SLOW = 207  # Dynamixel baud value: 2e6 / 208 = 9615 bit/s


def test_a_passthrough_on_a_slow_bus_waits_for_the_bus(open_sim):
    """A READ of 50 bytes relayed at 9615 bit/s: (6 + 2 + 6 + 50) bytes of 10 bits are 67 ms on
    the bus alone, beyond the host line's own reply time: the client waits for them, first try."""
    link = open_sim(f"configured=1&servo_baud={SLOW}", retries=0)
    t0 = link.clock.now()
    status = link.passthrough(1, 0x02, bytes([0, 50]))
    assert len(status.params) == 50 and status.id == 1
    assert link.clock.now() - t0 > (6 + 2 + 6 + 50) * 10 / 9615


def test_reading_every_servo_on_a_slow_bus_waits_for_all_of_them(open_sim):
    """25 servos read at 9615 bit/s take over half a second; one READ must wait for all 25."""
    link = open_sim(f"configured=1&servo_baud={SLOW}", retries=0)
    t0 = link.clock.now()
    states = link.read_telemetry()
    assert [s.index for s in states] == list(range(25)) and all(s.answered for s in states)
    assert link.clock.now() - t0 > 0.5


def test_the_bridge_saw_one_read_for_all_servos(open_sim):
    link = open_sim(f"configured=1&servo_baud={SLOW}")
    before = link.get_status().frames_ok
    link.read_telemetry()
    assert link.get_status().frames_ok == before + 2  # GET_STATUS and one READ: no retry


@pytest.mark.parametrize("watchdog", [0.03, 1.0])
def test_a_quiet_host_feeds_a_watchdog_it_configured(open_sim, watchdog):
    """After configure(watchdog=...) a host that only sleeps keeps the wheels turning, feeding
    the bridge about five frames per watchdog period (a fifth of it, so a host that stalls a
    little does not trip it), not the old period's."""
    link = open_sim()
    link.configure(watchdog=watchdog)
    link.drive(1.0)
    before = link.get_status().frames_ok
    link.sleep(2.0)
    assert all(link.port.bus.servo(i).get(MOVING_SPEED) > 0 for i in WHEEL_IDS)
    status = link.get_status()
    assert status.failsafes == 0
    fed = status.frames_ok - before - 1  # less the GET_STATUS
    # at least one frame per watchdog period, and no more than a fifth's heartbeats (with
    # the probes of a bridge that has said nothing for link_timeout, 0.5 s, among them)
    assert 2.0 / watchdog <= fed <= 2.0 / (watchdog / 5) + 2.0 / 0.5


def test_a_failsafe_status_seen_twice_is_one_trip(open_sim):
    """The bridge reports a trip with one unsolicited STATUS (failsafe set, its trip counter
    up by one). The same frame arriving again, a resend or a capture replayed into the
    client, is the same trip; only a higher counter is a new one."""
    frames = []
    link = open_sim(capture=lambda t, way, wire: frames.append(wire) if way == "rx" else None)
    link.drive(1.0)
    link.sleep(0.3)
    link.port.board.advance(spec.WATCHDOG_MS_DEFAULT / 1000 + 0.05)  # the host falls silent
    link.poll()
    assert link.failsafe_events == 1 and link.status.failsafe and link.status.failsafes == 1
    trip = frames[-1]

    def arrive(wire):
        for frame in codec.FrameDecoder().feed(wire):
            link._dispatch(frame, frame.message(), link.clock.now())

    arrive(trip)
    arrive(trip)
    assert link.failsafe_events == 1
    # asked afterwards, the bridge still says failsafe (until the wheels are driven again):
    # the same trip
    link.get_status()
    link.poll()
    assert link.failsafe_events == 1
    # a second trip is a second event
    link.drive(1.0)
    link.sleep(0.3)
    link.port.board.advance(spec.WATCHDOG_MS_DEFAULT / 1000 + 0.05)
    link.poll()
    assert link.failsafe_events == 2 and link.status.failsafes == 2


def test_drive_refuses_wheels_of_mixed_signs(open_sim):
    """DRIVE sends one register value to every wheel: with one wheel mounted the other way it
    would roll that link backwards. drive() refuses, and no wheel turns; a stop is allowed."""
    paper = default_robot()
    flipped = dataclasses.replace(paper.wheel_servos[2], sign=-paper.wheel_servos[2].sign)
    robot = dataclasses.replace(paper, wheel_servos=paper.wheel_servos[:2] + (flipped,) + paper.wheel_servos[3:])
    assert not np.all(robot.wheel_signs == robot.wheel_signs[0])
    link = open_sim(robot=robot)
    with pytest.raises(ConfigError, match="mixed signs"):
        link.drive(1.0)
    link.sleep(0.05)
    assert all(link.port.bus.servo(i).get(MOVING_SPEED) == 0 for i in WHEEL_IDS)
    link.drive(0.0)
    # set_wheels drives each wheel with its own sign
    link.set_wheels(1.0)
    link.sleep(0.05)
    speeds = [link.port.bus.servo(i).get(MOVING_SPEED) for i in WHEEL_IDS]
    assert all(s > 0 for s in speeds)
    assert len({s & 0x400 for s in speeds}) == 2  # the flipped wheel turns the other way round


def test_a_silent_slow_bus_is_still_lost(open_sim):
    link = open_sim(f"configured=1&servo_baud={SLOW}&bridge_silent=0.5", retries=0)
    link.clock.sleep(0.6)
    with pytest.raises(LinkLost):
        link.read_telemetry()


@pytest.mark.parametrize("watchdog", [None, 0.1])
def test_a_quiet_host_is_never_silent_for_more_than_a_fifth_of_the_watchdog(open_sim, watchdog):
    """The module's rule: a HEARTBEAT once the link has been quiet for a fifth of the watchdog,
    so a host that stalls for most of a period after it still does not trip the failsafe. The
    watchdog is the bridge's own (IDENTIFY, 250 ms) or the one configured."""
    sent = []
    link = open_sim(capture=lambda t, way, wire: sent.append(t) if way == "tx" else None)
    if watchdog is not None:
        link.configure(watchdog=watchdog)
    period = link.identity.watchdog
    assert period == pytest.approx(watchdog or spec.WATCHDOG_MS_DEFAULT / 1000)
    start = len(sent)
    link.sleep(1.5)
    gaps = np.diff(sent[start:])
    assert len(gaps) > 5 and np.median(gaps) == pytest.approx(period / 5, abs=0.003)
    # on virtual time a sleep of exactly a period can land a hair short of it, so the next
    # heartbeat waits for the poll after: two fifths at most, still well inside the watchdog
    assert gaps.max() <= 2 * period / 5 + 0.003
