"""Where the bridge's cycles go: a cycle profile of the real ELF under simavr.

    python firmware/sim/profile.py sweep [--host-baud 1000000] [--top 30]
    python firmware/sim/profile.py update [--host-baud 250000]

`sweep` runs the telemetry sweep of all 25 servos with DRIVE at 100 Hz (as
bench/test_bench_telemetry.py does); `update` streams full UPDATEs for 40 ms.
Every instruction's cycles are charged to the function it ran from (the ELF's
symbols; an interrupt's entry to the instruction it followed), and the
functions are grouped into stages. Figures are cycles per READ (sweep) or per
UPDATE, from simavr's cycle counter: the harness's hs_sim_profile."""
from __future__ import annotations

import argparse
import bisect
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path[:0] = [str(ROOT / "tests" / "system")]

from helisnake.protocol.spec import RETURN_DELAY_SETUP, TelemetryFlags  # noqa: E402
from helisnake.sim import servo as sv  # noqa: E402
from helisnake.sim.bus import default_bus  # noqa: E402
from helisnake.sim.simavr_board import SimavrBoard  # noqa: E402
from simhost import Host  # noqa: E402

WORDS = 1 << 16  # the ATmega128's 128 KB of flash

# stage: symbol prefixes (first match wins; the rest is "other")
STAGES = [
    ("host RX ISR", ("__vector_18",)),
    ("host UDRE ISR", ("__vector_19",)),
    ("bus RX ISR", ("__vector_30",)),
    ("bus UDRE ISR", ("__vector_31",)),
    ("bus TXC ISR", ("__vector_32",)),
    ("timer ISRs", ("__vector_",)),
    ("frame decoder", ("hs_frame_",)),
    ("dxl status/builders", ("hs_dxl_",)),
    ("host TX (encoder)", ("hs_host_tx", "hs_tx_", "tx_", "hs_cobs", "encode", "hs_enc")),
    ("sync write", ("hs_sync", "sync_")),
    ("dispatch", ("hs_dispatch", "dispatch", "handle_", "on_")),
    ("crc", ("hs_crc",)),
    ("bridge bus side", ("hs_bridge_bus", "bus_", "read_", "sweep")),
    ("main loop", ("main", "pump_", "idle_", "guard_", "wait_short", "deadline_ms")),
    ("uart drivers", ("uart_",)),
    ("libgcc", ("__",)),
]


def symbols(elf: Path) -> tuple[list[int], list[str]]:
    out = subprocess.run(["avr-nm", "-n", "-S", "--defined-only", str(elf)], check=True,
                         capture_output=True, text=True).stdout
    addrs, names = [], []
    for line in out.splitlines():
        f = line.split()
        if len(f) == 4 and f[2] in "tTwW":
            addrs.append(int(f[0], 16))
            names.append(f[3])
        elif len(f) == 3 and f[1] in "tTwW":
            addrs.append(int(f[0], 16))
            names.append(f[2])
    return addrs, names


def stage_of(name: str) -> str:
    for stage, prefixes in STAGES:
        if name.startswith(prefixes):
            return stage
    return "other"


def by_function(elf: Path, prof) -> dict[str, int]:
    addrs, names = symbols(elf)
    fn: dict[str, int] = defaultdict(int)
    for w in range(WORDS):
        c = prof[w]
        if c:
            i = bisect.bisect_right(addrs, 2 * w) - 1
            fn[names[i] if i >= 0 else "?"] += c
    return fn


def elf_for(host_baud: int) -> Path:
    build = ROOT / "build" / f"fw-host{host_baud}"
    subprocess.run(["make", "-s", "firmware", f"FW_BUILD={build.relative_to(ROOT)}", f"HOST_BAUD={host_baud}",
                    "HOST_BAUD_INEXACT=1"], cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
    return build / "helisnake.elf"


def run_sweep(board: SimavrBoard, host: Host, period_ms: int, start) -> int:
    host.stream_all(period_ms)
    start()
    for k in range(20):
        host.send("DRIVE", speed=100 + k % 50)
        board.run_for(0.01)
    return sum(1 for m in host.take("TELEMETRY") if m.flags & TelemetryFlags.ANSWERED)


def run_update(board: SimavrBoard, host: Host, start) -> int:
    host.configure(watchdog_ms=1000)
    start()
    n = 0
    for k in range(40):
        host.send("UPDATE", n_joints=18, n_wheels=7, goal=[(300 + k + 7 * i) % 1024 for i in range(18)],
                  wheel_speed=[(100 + k) % 1024] * 7)
        board.run_for(0.004)
        n += 1
    return n


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("what", choices=["sweep", "update"])
    ap.add_argument("--host-baud", type=int, default=1_000_000)
    ap.add_argument("--period-ms", type=int, default=7)
    ap.add_argument("--top", type=int, default=25)
    ap.add_argument("--elf", type=Path)
    a = ap.parse_args(argv)
    elf = a.elf or elf_for(a.host_baud)
    bus = default_bus(baud=1)
    for s in bus.servos:
        s._put(sv.RETURN_DELAY, RETURN_DELAY_SETUP)
    with SimavrBoard(elf, bus=bus, host_baud=a.host_baud) as board:
        board.run_for(0.005)
        host = Host(board)
        host.hello()
        prof = board._ffi.new("uint32_t[]", WORDS)
        t = {}

        def start():
            board._lib.hs_sim_profile(board._s, prof, WORDS)
            t["c0"], t["b0"] = board.cycle, board.busy_cycles()

        n = run_sweep(board, host, a.period_ms, start) if a.what == "sweep" else run_update(board, host, start)
        span, busy = board.cycle - t["c0"], board.busy_cycles() - t["b0"]
        asleep = board._lib.hs_sim_profile_asleep(board._s)
        board._lib.hs_sim_profile(board._s, board._ffi.NULL, 0)
    fn = by_function(elf, prof)
    awake = sum(fn.values())
    unit = "READ" if a.what == "sweep" else "UPDATE"
    print(f"{a.what} at host {a.host_baud}: {n} {unit}s in {span} cycles; awake {awake} "
          f"({awake / span:.1%}), asleep {asleep}, BUSY pin {busy}")
    print(f"awake cycles per {unit}: {awake / n:.0f}")
    stages: dict[str, int] = defaultdict(int)
    for name, c in fn.items():
        stages[stage_of(name)] += c
    print(f"\n{'stage':<24}{'cycles/' + unit:>14}{'share':>8}")
    for st, c in sorted(stages.items(), key=lambda kv: -kv[1]):
        print(f"{st:<24}{c / n:>14.0f}{c / awake:>8.1%}")
    print(f"\n{'function':<40}{'cycles/' + unit:>14}{'share':>8}")
    for name, c in sorted(fn.items(), key=lambda kv: -kv[1])[:a.top]:
        print(f"{name:<40}{c / n:>14.0f}{c / awake:>8.1%}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
