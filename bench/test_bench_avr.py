"""Cycle-accurate figures of the real bridge firmware on simavr (make bench-avr).

Figures, with whether they meet issue 4's targets, are printed and written to
build/bench-avr.json; a missed target is reported, not a test failure, since
the bench measures the firmware. Times come from simavr's cycle counter at 16 MHz, never from the wall clock
(only the simulator's own speed is a wall-clock figure, and it is only reported).
simavr frames 8N1 as 11 bits, so line-rate maxima are given for its 11-bit
bytes (what the simulation can reach) and for the real 10-bit wire.
"""
from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "system"))

from helisnake.protocol.spec import HOST_BAUD_DEFAULT  # noqa: E402
from helisnake.sim.bus import default_bus  # noqa: E402
from helisnake.sim.simavr_board import DEFAULT_ELF, SimavrBoard  # noqa: E402
from simhost import Host, split_packets  # noqa: E402

FIGURES: dict[str, object] = {}
OUT = ROOT / "build" / "bench-avr.json"


def elf_for(host_baud: int) -> Path:
    """The firmware built for a host line rate (the default ELF for the default
    rate; 115200 is outside the datasheet's receiver tolerance, so an opt-in)."""
    if host_baud == HOST_BAUD_DEFAULT:
        return DEFAULT_ELF
    build = ROOT / "build" / f"fw-host{host_baud}"
    subprocess.run(["make", "-s", "firmware", f"FW_BUILD={build.relative_to(ROOT)}", f"HOST_BAUD={host_baud}",
                    "HOST_BAUD_INEXACT=1"], cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
    return build / "helisnake.elf"


def session(host_baud: int) -> tuple[SimavrBoard, Host]:
    board = SimavrBoard(elf_for(host_baud), bus=default_bus(baud=1), host_baud=host_baud)
    board.run_for(0.005)
    host = Host(board)
    host.hello()
    host.configure(watchdog_ms=1000)
    return board, host


def update_fields(k: int) -> dict:
    return dict(n_joints=18, n_wheels=7, goal=[(300 + k + 7 * i) % 1024 for i in range(18)],
                wheel_speed=[(100 + k) % 1024] * 7)


@pytest.fixture(scope="module", autouse=True)
def report():
    yield
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(FIGURES, indent=2))
    print("\n== bench-avr (cycle counts at 16 MHz) ==")
    for k, v in FIGURES.items():
        print(f"  {k}: {v}")
    print(f"  (written to {OUT.relative_to(ROOT)})")


@pytest.mark.parametrize("host_baud", [115200, HOST_BAUD_DEFAULT, 1000000])
@pytest.mark.parametrize("msg", ["DRIVE", "UPDATE", "HOLD"])
def test_bridge_latency(msg, host_baud):
    """A motion frame's last byte in to the first bus byte out; the target
    (<= 100 us, SPEC.md) is at host 115200, the other rates are reported."""
    board, host = session(host_baud)
    lat = []
    for k in range(20):
        board.run_for(0.0003 * k + 0.01)          # vary the phase against the 1 ms tick
        seen = len(board.bus_tx)
        fields = {"DRIVE": dict(speed=100 + k), "UPDATE": update_fields(k), "HOLD": {}}[msg]
        last_byte_in = host.send(msg, **fields)
        while len(board.bus_tx) == seen and board.cycle < last_byte_in + board.cycles(0.01):
            board.run_for(0.0001)
        assert len(board.bus_tx) > seen, f"{msg} produced no bus traffic"
        lat.append(board.seconds(board.bus_tx[seen].cycle - last_byte_in) * 1e6)
        board.run_for(0.005)
        host.poll()
    board.close()
    key = f"latency_{msg}_us" + ("" if host_baud == 115200 else f"_host_{host_baud}")
    FIGURES[key] = {"min": round(min(lat), 2), "mean": round(sum(lat) / len(lat), 2), "max": round(max(lat), 2),
                    "target": 100 if host_baud == 115200 else None,
                    "meets_target": max(lat) <= 100.0 if host_baud == 115200 else None}


@pytest.mark.parametrize("host_baud", [115200, 500000, 1000000])
def test_streaming_full_updates(host_baud):
    board, host = session(host_baud)
    frame_len = len(host.enc.encode("UPDATE", **update_fields(0)))
    host.enc.seq = (host.enc.seq - 1) & 0xFF
    window = 0.5
    n_frames = int(window * host_baud / 10 / frame_len) + 20     # more than the link can carry
    t0 = board.cycle
    busy0 = board.busy_cycles()
    first_bus = len(board.bus_tx)
    for k in range(n_frames):
        host.send("UPDATE", **update_fields(k))
    wall = time.perf_counter()
    board.run_for(window)
    wall = time.perf_counter() - wall
    t1 = board.cycle
    busy = (board.busy_cycles() - busy0) / (t1 - t0)
    sent = board.bus_tx[first_bus:]
    packets = split_packets(bytes(b.byte for b in sent))
    syncs = [p for p in packets if p[4] == 0x83]
    # one UPDATE = its SYNC_WRITE packet(s); count complete updates by the joint packet
    per_update = [p for p in syncs if p[5] == 30]
    bytes_per_update = sum(len(p) for p in syncs) / max(1, len(per_update))
    span = board.seconds(sent[-1].end - sent[0].start)
    rate = len(per_update) / span
    max11 = 1e6 / 11 / bytes_per_update
    max10 = 1e6 / 10 / bytes_per_update
    host_limit = host_baud / 11 / frame_len                     # simavr's 11-bit host line
    host.poll()
    nacks = [m for m in host.inbox if m.name == "NACK"]
    FIGURES[f"streaming_host_{host_baud}"] = {
        "updates_per_s": round(rate, 1), "bus_bytes_per_update": round(bytes_per_update, 1),
        "bus_max_updates_per_s_11bit": round(max11, 1), "bus_max_updates_per_s_10bit_wire": round(max10, 1),
        "fraction_of_bus_max_11bit": round(rate / max11, 3),
        "host_frame_bytes": frame_len, "host_link_max_updates_per_s": round(host_limit, 1),
        "limited_by": ("host link" if rate >= 0.9 * host_limit else
                       "bus" if rate >= 0.9 * max11 else "firmware (neither line saturated)"),
        "mcu_busy_fraction": round(busy, 3), "nacks": len(nacks),
        "sim_seconds_per_wall_second": round(window / wall, 2),
        # the >= 90 % target applies where the bus, not the host link, is the bottleneck
        "meets_target": (rate / max11 >= 0.90) if host_limit >= max11 else None,
    }
    board.close()
    assert per_update, "no UPDATE reached the bus"


def test_flash_and_sram():
    out = subprocess.run(["avr-size", "-A", str(DEFAULT_ELF)], check=True, capture_output=True, text=True).stdout
    sec = {ln.split()[0]: int(ln.split()[1]) for ln in out.splitlines() if ln.startswith(".")}
    flash = sec.get(".text", 0) + sec.get(".data", 0)
    sram = sec.get(".data", 0) + sec.get(".bss", 0) + sec.get(".noinit", 0)
    FIGURES["flash_bytes"] = {"used": flash, "budget": 32768}
    FIGURES["static_sram_bytes"] = {"used": sram, "budget": 2048}
    assert flash <= 32768 and sram <= 2048


def busy_for(board, host, send, settle: float = 0.004) -> int:
    """MCU busy cycles (the BUSY pin, pins.h) from just before send() until the
    bus and both lines are quiet again, less what the same span costs idle."""
    board.run_for(0.003)
    host.poll()
    b0, c0 = board.busy_cycles(), board.cycle
    send()
    board.run_for(settle)
    busy, span = board.busy_cycles() - b0, board.cycle - c0
    b1, c1 = board.busy_cycles(), board.cycle
    board.run_until(c1 + span)                      # the same span with nothing to do
    idle = board.busy_cycles() - b1
    host.poll()
    return busy - idle


@pytest.mark.parametrize("host_baud", [HOST_BAUD_DEFAULT, 1000000])
@pytest.mark.parametrize("what", ["READ", "UPDATE"])
def test_cycles_per_transaction(what, host_baud):
    """CPU cycles one transaction costs, everything included: host bytes in
    (interrupts, decoder), dispatch, the bus packet out (interrupts), for a
    READ the reply in and its TELEMETRY out. Targets (issue 21, whose figures
    were taken at host 1 Mbit/s): READ <= 3000, UPDATE <= 19000. The sweep's
    own READ (no host frame in) is bench/test_bench_telemetry.py's
    busy_cycles_per_read."""
    board, host = session(host_baud)
    costs = []
    for k in range(12):
        if what == "READ":
            costs.append(busy_for(board, host, lambda: host.send("READ", mask=1 << (k % 25))))
        else:
            costs.append(busy_for(board, host, lambda: host.send("UPDATE", **update_fields(k))))
    board.close()
    costs.sort()
    median = costs[len(costs) // 2]
    target = {"READ": 3000, "UPDATE": 19000}[what]
    FIGURES[f"cycles_per_{what}_host_{host_baud}"] = {"median": median, "min": costs[0], "max": costs[-1], "target": target,
                                     "meets_target": median <= target}
    assert median > 0
