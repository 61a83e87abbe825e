"""The same small sweep on a real local Dask cluster (a scheduler and two worker processes, as
`dask scheduler` / `dask worker` start them on two machines) and on the local pool: a worker
killed mid-sweep loses no case, every case ends with exactly one row, and the rows are the
local run's (the twin is deterministic for a given case)."""
from __future__ import annotations

from pathlib import Path

import pytest

from tests.sweep.conftest import TINY_CASES, comparable, dask_cluster, helisnake, rows_of, start, wait_rows


@pytest.fixture
def cluster(tmp_path: Path):
    with dask_cluster(tmp_path) as c:
        yield c


@pytest.mark.timeout(900)  # a few climbs, on 2 cores other engineers share
def test_killed_dask_worker_loses_no_case_and_rows_equal_the_local_runs(tiny, tmp_path, cluster):
    address, workers = cluster
    on_dask = tmp_path / "dask.parquet"
    sweep = start("sweep", str(tiny), "-o", str(on_dask), "--scheduler", address)
    wait_rows(on_dask, 1, sweep)
    workers[0].kill()  # mid-sweep: it holds a case (each worker runs one at a time)
    workers[0].wait()
    out, err = sweep.communicate(timeout=300)
    assert sweep.returncode == 0, err
    dask_rows = rows_of(on_dask)
    keys = [r["key"] for r in dask_rows]
    assert len(keys) == len(set(keys)) == TINY_CASES  # exactly one row per case
    assert {r["worker"] for r in dask_rows} - {None}  # they did run out there
    assert "Dask cluster" in out

    local = tmp_path / "local.parquet"
    run = helisnake("sweep", str(tiny), "-o", str(local), "--workers", "2", timeout=300)
    assert run.returncode == 0, run.stderr
    by_key = {r["key"]: comparable(r) for r in rows_of(local)}
    assert by_key == {r["key"]: comparable(r) for r in dask_rows}
    # the sweep is about something: both outcomes of the planner, and the twin disagreeing with none
    assert {r["planner_go"] for r in dask_rows} == {True, False}



def _flat(tree: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in tree.items():
        out.update(_flat(v, f"{prefix}{k}.") if isinstance(v, dict) else {f"{prefix}{k}": v})
    return out


def test_the_worker_settings_are_dask_settings_and_reach_the_workers(cluster):
    """A misspelt key in examples/sweeps/dask-worker.yaml would be ignored by Dask without a
    word: each must be one of distributed's own settings, changed, and a worker started as
    the docs say must run with it."""
    import distributed
    import yaml
    from distributed import Client

    from tests.sweep.conftest import WORKER_CONFIG

    ours = _flat(yaml.safe_load(WORKER_CONFIG.read_text()))
    defaults = _flat(yaml.safe_load((Path(distributed.__file__).parent / "distributed.yaml").read_text()))
    assert ours and set(ours) <= set(defaults), set(ours) - set(defaults)
    assert all(ours[k] != defaults[k] for k in ours), "a setting that changes nothing"
    address, _ = cluster
    with Client(address) as c:
        seen = c.run(lambda keys: {k: __import__("dask").config.get(k) for k in keys}, list(ours))
    assert list(seen.values()) == [ours, ours]  # both workers
