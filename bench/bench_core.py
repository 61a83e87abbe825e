"""make bench-core: figures for the portable core, counted, not timed.

* instructions per decoded frame byte: callgrind over decode_frames() in a
  native -O2 build of firmware/core (bench/core_bench_driver.c);
* instructions per full UPDATE through the whole bridge, host byte to bus packet;
* wire bytes per full 25-servo UPDATE against the bus bytes it produces.
"""
from __future__ import annotations

import re
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CORE = ROOT / "firmware" / "core"


def build(out: Path) -> Path:
    exe = out / "core_bench"
    srcs = [str(p) for p in sorted(CORE.glob("*.c"))]
    subprocess.run(["gcc", "-O2", "-g", "-std=c99", "-Wall", "-Wextra", "-Werror", f"-I{CORE}",
                    str(ROOT / "bench" / "core_bench_driver.c"), *srcs, "-o", str(exe)], check=True)
    return exe


def callgrind(exe: Path, mode: str, func: str, out: Path) -> tuple[int, dict[str, int]]:
    cg = out / f"callgrind.{mode}"
    run = subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={cg}",
                          f"--toggle-collect={func}", str(exe), mode],
                         check=True, capture_output=True, text=True)
    figures = {k: int(v) for k, v in re.findall(r"(\w+) (\d+)", run.stdout)}
    totals = re.search(r"^(?:summary|totals): (\d+)", cg.read_text(), re.M)
    assert totals, "callgrind wrote no totals"
    return int(totals.group(1)), figures


def main() -> int:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        exe = build(out)
        ir_dec, f = callgrind(exe, "frame", "decode_frames", out)
        ir_br, g = callgrind(exe, "bridge", "bridge_updates", out)
    n, nbytes, wire = f["frames"], f["stream_bytes"], f["wire_per_update"]
    bus = g["bus_bytes"] // n
    print(f"frame decoder: {ir_dec / nbytes:.1f} instructions per frame byte "
          f"({ir_dec} Ir over {nbytes} bytes, {n} full UPDATE frames, gcc -O2, x86-64)")
    print(f"whole bridge:  {ir_br / n:.0f} instructions per full UPDATE, host bytes in to SYNC_WRITE out "
          f"({ir_br / nbytes:.1f} per host byte)")
    print(f"full 25-servo UPDATE: {wire} bytes on the host wire -> {bus} bytes on the bus "
          f"(compactness ratio {bus / wire:.2f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
