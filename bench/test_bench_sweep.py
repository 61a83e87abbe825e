"""The sweep runner's figures, as ratios measured in one run on this machine:

- overhead per case: the CPU time of `helisnake sweep --workers 1` (the sweep and its worker)
  against that of the same cases run one after the other in one process (run_case, nothing
  else), both from a fresh process, less the sweep's cost once per sweep (its start and end,
  measured the same way on a spec of one case the planner refuses at once): <= 5 %;
- two local workers against one, in wall time: >= 1.7x on 2 cores;
- a Dask cluster (a scheduler and two single-threaded workers on this machine, as
  docs/sweep.md starts them) against the local pool of two (the best pool on 2 cores), in
  throughput once each is running: the wall time from handing the cases over to the last
  row, which the sweep prints (`ran N cases in X s`): >= 0.9x. Before the hand-over a Dask
  sweep imports distributed (0.56 s of CPU) and connects, a fixed cost the pool has not,
  against 8 cases of ~12 s on two workers; the engines themselves hand out work alike (8
  tasks that only sleep, 2 workers: 11.19-11.30 s on the cluster, 11.29 s in the pool). The
  whole commands' ratio is printed beside it (docs/sweep.md).

The cases are the envelope's (0.1 m climbs, 3 s watched in hold) on the poles the paper's
robot climbs at 15°. Per-case CPU is printed too: docs/sweep.md's 10,000-case figures scale
it. The wall-time ratios need an otherwise idle machine: the load average is printed."""
from __future__ import annotations

import os
import re
import resource
import subprocess
import sys
import time
from pathlib import Path

from tests.sweep.conftest import VENV_BIN, comparable, dask_cluster, rows_of

MAX_OVERHEAD = 0.05
MIN_SPEEDUP = 1.7
MIN_DASK_RATIO = 0.9
SPEC = """
[sweep]
name = "bench"
[world]
mu = [0.6, 0.9, 1.0, 1.2]
pole_diameter = [0.10, 0.12]
[controller]
pitch = 15.0
height = 0.1
"""
REFUSED = """
[sweep]
probe_refused = false
[world]
mu = 0.05
[controller]
height = 0.1
"""
IN_PROCESS = """
import sys, time
t0 = time.perf_counter()
from helisnake.cli.sweep.case import run_case
from helisnake.cli.sweep.spec import load_spec
for case in load_spec(sys.argv[1]).cases():
    run_case(case)
print(time.perf_counter() - t0)
"""


RAN = re.compile(r"^ran (\d+) cases in ([0-9.]+) s on ", re.M)
LAST_RUN: dict[str, str] = {}  # the stdout of the last _timed run


def _timed(*argv: str) -> tuple[float, float]:
    """Wall time, and CPU time of the process and every child it waited for (its workers)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    run = subprocess.run(argv, capture_output=True, text=True, timeout=1200)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    assert run.returncode == 0, run.stderr
    LAST_RUN["out"] = run.stdout
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def _running() -> float:
    """s from the hand-over of the last sweep's cases to its last row (its own line)."""
    found = RAN.search(LAST_RUN["out"])
    assert found, LAST_RUN["out"]
    return float(found.group(2))


def test_bench_sweep_runner_scaling_and_dask(tmp_path: Path) -> None:
    spec = tmp_path / "bench.toml"
    spec.write_text(SPEC)
    refused = tmp_path / "refused.toml"
    refused.write_text(REFUSED)
    cli = str(VENV_BIN / "helisnake")
    _, cpu_in = _timed(sys.executable, "-c", IN_PROCESS, str(spec))
    t_1, cpu_1 = _timed(cli, "sweep", str(spec), "-o", str(tmp_path / "one.parquet"), "--workers", "1")
    _, start_in = _timed(sys.executable, "-c", IN_PROCESS, str(refused))
    _, start_1 = _timed(cli, "sweep", str(refused), "-o", str(tmp_path / "refused.parquet"), "--workers", "1")
    once = start_1 - start_in  # s of CPU: the sweep's start and end, whatever its size
    t_2, _ = _timed(cli, "sweep", str(spec), "-o", str(tmp_path / "two.parquet"), "--workers", "2")
    run_2 = _running()
    with dask_cluster(tmp_path) as (address, _):
        from distributed import Client
        with Client(address) as c:  # a running cluster has imported helisnake already
            c.run(lambda: __import__("helisnake.cli.sweep.case"))
        t_d, _ = _timed(cli, "sweep", str(spec), "-o", str(tmp_path / "dask.parquet"), "--scheduler", address)
        run_d = _running()
    rows = rows_of(tmp_path / "one.parquet")
    n = len(rows)
    cpu = sum(r["cpu_s"] for r in rows) / n
    overhead, speedup, dask_ratio = (cpu_1 - once) / cpu_in - 1.0, t_1 / t_2, run_2 / run_d
    print(f"\nbench-sweep: {n} cases of a 0.1 m climb, {cpu:.2f} s CPU each (mean), load average "
          f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    print(f"bench-sweep: CPU in one process {cpu_in:.1f} s, sweep --workers 1 {cpu_1:.1f} s of which "
          f"{once:.2f} s once per sweep: overhead {overhead:+.1%} per case (target <= {MAX_OVERHEAD:.0%})")
    print(f"bench-sweep: --workers 2 {t_2:.1f} s: {speedup:.2f}x one worker (target >= {MIN_SPEEDUP}x)")
    print(f"bench-sweep: Dask, 2 workers: {run_d:.1f} s from the hand-over to the last row against the "
          f"pool's {run_2:.1f} s: {dask_ratio:.2f}x the local pool (target >= {MIN_DASK_RATIO}x); the whole "
          f"commands {t_d:.1f} s against {t_2:.1f} s: {t_2 / t_d:.2f}x")
    # the three runs did the same work
    for other in ("two", "dask"):
        assert {r["key"]: comparable(r) for r in rows_of(tmp_path / f"{other}.parquet")} == \
            {r["key"]: comparable(r) for r in rows}
    assert overhead <= MAX_OVERHEAD
    assert speedup >= MIN_SPEEDUP
    assert dask_ratio >= MIN_DASK_RATIO
