"""A fast host link (500 kbit/s) streaming UPDATEs faster than the bus can carry
them, on the real firmware under simavr: every frame is decoded (none stranded in
the receive ring when the loop stops decoding to serve the bus), the bus carries
the newest command at the end, and a request after the stream is answered."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests" / "system"))

from helisnake.sim.bus import default_bus  # noqa: E402
from helisnake.sim.simavr_board import SimavrBoard  # noqa: E402
from simhost import Host, split_packets  # noqa: E402

HOST_BAUD = 500000


@pytest.fixture(scope="module")
def elf(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("fw500k")
    subprocess.run(["make", "-s", "firmware", f"FW_BUILD={out}", f"HOST_BAUD={HOST_BAUD}"], cwd=ROOT, check=True,
                   stdout=subprocess.DEVNULL)
    return out / "helisnake.elf"


def goals(k: int) -> list[int]:
    return [(300 + k + 7 * i) % 1024 for i in range(18)]


@pytest.mark.parametrize("n_frames", [40, 300])
def test_stream_then_request(elf, n_frames):
    with SimavrBoard(elf, bus=default_bus(baud=1), host_baud=HOST_BAUD) as board:
        board.run_for(0.005)
        host = Host(board)
        host.hello()
        host.configure(watchdog_ms=1000)
        ok_before = len(board.bus_tx)
        for k in range(n_frames):
            host.send("UPDATE", n_joints=18, n_wheels=7, goal=goals(k), wheel_speed=[(100 + k) % 1024] * 7)
        last = host.send("GET_STATUS")
        board.run_until(last + board.cycles(0.005))
        host.poll()
        status = [m for m in host.inbox if m.name == "STATUS"]
        assert status, "GET_STATUS after the stream went unanswered"
        s = status[-1]
        assert (s.crc_errors, s.framing_errors, s.overruns, s.frames_lost) == (0, 0, 0, 0)
        assert s.frames_ok == 3 + n_frames + 1   # HELLO, CONFIG, SAVE_CONFIG, the UPDATEs, GET_STATUS
        packets = split_packets(bytes(b.byte for b in board.bus_tx[ok_before:]))
        syncs = [p for p in packets if p[4] == 0x83 and p[5] == 30]
        assert len(syncs) < n_frames or n_frames <= 2   # the bus is slower: waiting UPDATEs coalesce
        newest = syncs[-1]
        sent_goals = [newest[8 + 5 * i] | newest[9 + 5 * i] << 8 for i in range(18)]
        assert sent_goals == goals(n_frames - 1)


@pytest.fixture(scope="module")
def elf_1m(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("fw1m")
    subprocess.run(["make", "-s", "firmware", f"FW_BUILD={out}", "HOST_BAUD=1000000"], cwd=ROOT, check=True,
                   stdout=subprocess.DEVNULL)
    return out / "helisnake.elf"


def test_a_motion_frame_is_decoded_at_once_wherever_it_lies_in_the_ring(elf_1m):
    """At 1 Mbit/s the receiver wakes the loop per delimiter or per 16 bytes, and the
    loop sleeps between runs (firmware/avr/main.c pump_host_rx). A frame whose bytes
    wrap the receive ring is peeked in two parts; its delimiter's wake is spent on the
    first, so the loop must not sleep on the second (it then waited for the next 1 ms
    tick: up to 700 us). Idle fill (extra delimiters) before each DRIVE walks the
    frames round the ring."""
    with SimavrBoard(elf_1m, bus=default_bus(baud=1), host_baud=1_000_000) as board:
        board.run_for(0.005)
        host = Host(board)
        host.hello()
        host.configure(watchdog_ms=1000)
        worst = 0.0
        for k in range(60):
            board.run_for(0.002)
            seen = len(board.bus_tx)
            host.send_wire(bytes(k % 5))                           # empty frames: idle fill
            last = host.send("DRIVE", speed=100 + k)
            board.run_until(last + board.cycles(0.0015))
            out = board.bus_tx[seen:]
            assert out, f"DRIVE {k} produced no bus traffic within 1.5 ms"
            worst = max(worst, board.seconds(out[0].cycle - last))
        assert worst < 300e-6, f"a DRIVE waited {worst * 1e6:.0f} us for the bus"
