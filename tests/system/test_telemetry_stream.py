"""Telemetry streaming on the real ELF under simavr (issue 10): a configured
sweep of all 25 servos (position, speed, load, voltage, temperature) streamed
unasked while DRIVE streams at 100 Hz, at host 1 Mbit/s. Issue 21's target is
>= 100 Hz per servo; the firmware reaches about 122 Hz under simavr (whose 11-bit
bytes make the bus 10 % slower than the wire), at the shortest period the CONFIG
rule accepts. This test holds 100 Hz with every DRIVE and every reply, and
bench/test_bench_telemetry.py reports the rates."""
from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from helisnake.protocol.spec import RETURN_DELAY_SETUP, TelemetryFlags
from helisnake.sim import servo as sv
from helisnake.sim.bus import default_bus
from helisnake.sim.simavr_board import SimavrBoard
from simhost import JOINT_IDS, WHEEL_IDS, Host, split_packets

ROOT = Path(__file__).resolve().parents[2]


def elf_for(host_baud: int, out: Path) -> Path:
    subprocess.run(["make", "-s", "firmware", f"FW_BUILD={out}", f"HOST_BAUD={host_baud}", "HOST_BAUD_INEXACT=1"],
                   cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
    return out / "helisnake.elf"


def stream(elf: Path, host_baud: int, period_ms: int, seconds: float = 0.5) -> dict:
    """Runs the sweep with DRIVE at 100 Hz; returns the figures."""
    bus = default_bus(baud=1)
    for s in bus.servos:
        s._put(sv.RETURN_DELAY, RETURN_DELAY_SETUP)      # as `helisnake servo` sets them up
    with SimavrBoard(elf, bus=bus, host_baud=host_baud) as board:
        board.run_for(0.005)
        host = Host(board)
        host.hello()
        host.stream_all(period_ms)
        t0, first, busy0 = board.cycle, len(board.bus_tx), board.busy_cycles()
        for k in range(int(seconds * 100)):
            host.send("DRIVE", speed=100 + k % 50)
            board.run_for(0.01)
        elapsed = board.seconds(board.cycle - t0)
        busy = board.busy_cycles() - busy0
        tele = host.take("TELEMETRY")
        drives = [p for p in split_packets(bytes(b.byte for b in board.bus_tx[first:]))
                  if p[4] == 0x83 and p[5] == 32]
        host.send("GET_STATUS")
        st = host.wait_for("STATUS")
    per_servo = {i: 0 for i in range(25)}
    for m in tele:
        if m.flags & TelemetryFlags.ANSWERED:
            per_servo[m.index] += 1
    answered = sum(per_servo.values())
    return {"min_hz": min(per_servo.values()) / elapsed, "mean_hz": answered / 25 / elapsed,
            # the BUSY pin's cycles (DRIVE's share included) per answered READ
            "busy_cycles_per_read": round(busy / max(1, answered)),
            "drive_packets_hz": len(drives) / elapsed, "unanswered": sum(1 for m in tele if not m.flags & 1),
            "tx_dropped": st.tx_dropped, "servo_timeouts": st.servo_timeouts}


@pytest.fixture(scope="module")
def elf_1m(tmp_path_factory) -> Path:
    return elf_for(1_000_000, tmp_path_factory.mktemp("fw1m"))


def test_every_servo_streams_while_drive_streams_at_100_hz_at_host_1m(elf_1m):
    f = stream(elf_1m, 1_000_000, period_ms=7)        # the shortest the CONFIG rule accepts: the bus's pace
    print(f"\nhost 1 Mbit/s, sweep 7 ms: {f}")
    assert f["min_hz"] >= 100.0                         # issue 21's target, every servo
    assert f["drive_packets_hz"] >= 99.0                # and every DRIVE went out
    assert f["unanswered"] == 0 and f["servo_timeouts"] == 0 and f["tx_dropped"] == 0


def test_the_sweeps_turnaround_keeps_the_guard_and_lets_motion_first(elf_1m):
    """The next READ goes out before the reply is taken (firmware/avr/main.c
    turn_ahead), but never sooner than one character of idle after the
    reply's last byte (SPEC.md Bus timing), and a DRIVE that comes mid-sweep
    is not held back by it: the SYNC_WRITE waits for the READ on the wire and
    at most two more started while its frame was still being decoded, plus
    the motion latency at 1 Mbit/s (measured up to 871 us; 1008 us before the
    turnaround work)."""
    bus = default_bus(baud=1)
    for s in bus.servos:
        s._put(sv.RETURN_DELAY, RETURN_DELAY_SETUP)
    with SimavrBoard(elf_1m, bus=bus, host_baud=1_000_000) as board:
        board.run_for(0.005)
        host = Host(board)
        host.hello()
        host.send("CONFIG", bus_baud=1, watchdog_ms=250, telemetry_mask=(1 << 25) - 1, telemetry_period_ms=7,
                  joint_speed=100, n_joints=18, n_wheels=7, return_delay=RETURN_DELAY_SETUP,
                  ids=JOINT_IDS + WHEEL_IDS)
        host.wait_for("ACK")
        board.run_for(0.02)
        t0 = board.cycle
        waits = []
        for k in range(25):
            board.run_for(0.0037 + 0.000013 * k)           # phases across a read
            seen = len(board.bus_tx)
            last = host.send("DRIVE", speed=100 + k)
            board.run_for(0.002)
            drive = next(b for b in board.bus_tx[seen:] if b.cycle >= last and b.byte == 0xFE)
            waits.append(board.seconds(drive.cycle - last) * 1e6)
        rx = [c for c, _ in board.bus_rx if c >= t0]
        rises = [c for c, v in board.de_edges if v and c >= t0]
        bit = 16                                            # cycles per bit at 1 Mbit/s
        idle = [up - max(c for c in rx if c < up) for up in rises if any(c < up for c in rx)]
        assert len(take_answered(host)) > 100
    assert min(idle) >= 10.5 * bit, min(idle) / bit
    read_us = (8 + 14) * 11 + 2 * RETURN_DELAY_SETUP      # simavr's 11-bit bytes
    assert max(waits) <= 3 * read_us + 200, waits


def take_answered(host) -> list:
    return [m for m in host.take("TELEMETRY") if m.flags & TelemetryFlags.ANSWERED]
