"""A tiny sweep (short climbs: 1 cm, 0.5 s watched in hold) and the ways to run it."""
from __future__ import annotations

import contextlib
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
VENV_BIN = Path(sys.executable).parent
WORKER_CONFIG = REPO / "examples" / "sweeps" / "dask-worker.yaml"  # as docs/sweep.md starts workers

TINY = """
[sweep]
name = "tiny"
hold_watch = 0.5

[world]
mu = [0.9, 0.15]
pole_diameter = [0.12, 0.145]

[controller]
height = 0.01
"""
TINY_CASES = 4


@pytest.fixture
def tiny(tmp_path: Path) -> Path:
    spec = tmp_path / "tiny.toml"
    spec.write_text(TINY)
    return spec


def helisnake(*args: str, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([str(VENV_BIN / "helisnake"), *args], capture_output=True, text=True,
                          cwd=REPO, **kw)


def start(*args: str, **kw) -> subprocess.Popen:
    """`helisnake ARGS` in its own process group (a Ctrl-C goes to it and its workers)."""
    return subprocess.Popen([str(VENV_BIN / "helisnake"), *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=REPO, start_new_session=True, **kw)


def rows_of(path: Path) -> list[dict]:
    import pyarrow.parquet as pq
    return pq.read_table(path).to_pylist()


def wait_rows(path: Path, n: int, proc: subprocess.Popen, timeout: float = 240.0) -> None:
    """Until the results file holds at least n rows (it is always a complete Parquet file)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if path.exists() and len(rows_of(path)) >= n:
            return
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.2)
    raise AssertionError(f"fewer than {n} rows after {timeout} s")


def comparable(row: dict) -> dict:
    """A row without what differs between two runs of one case (its times and its worker)."""
    from helisnake.cli.sweep.case import TIMING
    return {k: ("nan" if isinstance(v, float) and math.isnan(v) else v)
            for k, v in row.items() if k not in TIMING}


@contextlib.contextmanager
def dask_cluster(tmp_path: Path, n: int = 2):
    """A scheduler and n single-threaded workers, each its own process (no nanny to revive
    a killed one), with the workers' settings the docs give. Yields (address, [worker
    processes])."""
    info = tmp_path / "scheduler.json"
    procs = [subprocess.Popen([str(VENV_BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", "0",
                               "--no-dashboard", "--scheduler-file", str(info)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=REPO)]
    try:
        end = time.monotonic() + 60
        while not info.exists() or not info.read_text().strip():
            assert time.monotonic() < end, "the scheduler did not start"
            time.sleep(0.2)
        address = json.loads(info.read_text())["address"]
        env = dict(os.environ, DASK_CONFIG=str(WORKER_CONFIG))
        workers = [subprocess.Popen([str(VENV_BIN / "dask"), "worker", address, "--nthreads", "1",
                                     "--no-nanny", "--no-dashboard", "--name", f"w{i}"],
                                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=REPO, env=env)
                   for i in range(n)]
        procs += workers
        from distributed import Client
        with Client(address, timeout="30s") as c:
            c.wait_for_workers(n, timeout=60)
        yield address, workers
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
            p.wait()
