"""`helisnake sweep SPEC.toml -o RESULTS.parquet` (run a design or envelope sweep on the twin)
and `helisnake sweep report RESULTS.parquet -o DIR` (its pictures and summary).
The spec's format: helisnake.cli.sweep.spec; docs/sweep.md for clusters."""

from __future__ import annotations

import argparse
import sys
import time
from collections import Counter
from typing import Any

from helisnake.cli import UsageError
from helisnake.errors import ConfigError

REPORT = "report"


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "sweep", help="run many climbs on the physics twin: which poles this robot climbs",
        description="Run every case of a sweep spec (robot files, ranges of the world and of the "
                    "controller's settings, a grid or a seeded scipy.stats.qmc sequence) as the real "
                    "climb on sim://?plant=physics, each judged by the twin; one Parquet row per case. "
                    f"`helisnake sweep {REPORT} RESULTS.parquet -o DIR` draws the envelope, the planner "
                    "against the twin and a Markdown summary. See docs/sweep.md.")
    p.add_argument("spec", metavar="SPEC.toml", help=f"the sweep spec (or `{REPORT}`)")
    p.add_argument("results", nargs="?", metavar="RESULTS.parquet", help=f"with `{REPORT}`: the results file")
    p.add_argument("-o", "--output", required=True, metavar="PATH",
                   help="the results file (RESULTS.parquet); with report, the directory for its files")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, metavar="N", help="local worker processes (default: the cores)")
    where.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="run on this Dask distributed cluster")
    p.add_argument("--resume", action="store_true", help="keep the rows already in the results file, run the rest")
    p.add_argument("--limit", type=int, metavar="N", help="run only the spec's first N cases")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.spec == REPORT:
        if args.results is None:
            raise UsageError(f"sweep {REPORT}: give the results file: sweep {REPORT} RESULTS.parquet -o DIR")
        if args.workers or args.scheduler or args.resume or args.limit is not None:
            raise UsageError(f"sweep {REPORT}: takes only RESULTS.parquet and -o DIR")
        from helisnake.cli.sweep.report import write_report

        for line in write_report(args.results, args.output):
            print(line)
        return 0
    if args.results is not None:
        raise UsageError(f"sweep: unexpected argument {args.results!r} (the results file is -o)")
    if args.limit is not None and args.limit < 1:
        raise UsageError(f"sweep: --limit {args.limit}: at least 1")
    return _sweep(args)


def _sweep(args: argparse.Namespace) -> int:
    from helisnake.cli.sweep.case import case_key, code_version
    from helisnake.cli.sweep.engine import DaskCluster, LocalPool, WorkerLost, default_workers
    from helisnake.cli.sweep.spec import load_spec
    from helisnake.cli.sweep.store import open_results

    spec = load_spec(args.spec)  # every case checked: a bad spec stops here, before anything runs
    every = spec.cases()
    cases = every[: args.limit]
    version = code_version()
    keyed = [(case_key(c, version), c) for c in cases]
    meta = {"name": spec.name, "spec": spec.digest, "code": version, "swept": spec.swept,
            "cases": len(every)}
    results = open_results(args.output, meta, args.resume)
    todo = [(k, c) for k, c in keyed if k not in results]
    engine = DaskCluster(args.scheduler) if args.scheduler else LocalPool(args.workers or default_workers())
    counts: Counter[str] = Counter(results.rows[k]["outcome"] for k, _ in keyed if k in results)
    failed: list[str] = []
    print(f"sweep {spec.name}: {len(keyed)} cases ({len(keyed) - len(todo)} already in {args.output}), "
          f"on {engine.where}", flush=True)
    stopped = ""  # why the sweep ended before its last case
    handed = last = time.perf_counter()
    try:
        engine.start(todo)
        with _progress(len(keyed), len(keyed) - len(todo), _counts(counts)) as bar:
            for key, row in engine.finished():
                last = time.perf_counter()
                if isinstance(row, Exception):
                    failed.append(f"{type(row).__name__}: {row}")
                    continue
                _check_worker(row, version)
                results.add({"key": key, **row})
                counts[row["outcome"]] += 1
                bar.update(advance=1, counts=_counts(counts))
    except KeyboardInterrupt:
        stopped = "interrupted"
    except WorkerLost as e:
        stopped = f"helisnake: error: {e}"
    except OSError as e:  # the results file could not be written: the one on disk is complete
        stopped = f"helisnake: error: cannot write -o {args.output}: {e.strerror or e}"
    finally:
        try:
            engine.close()
        finally:
            unwritten = _flush_quietly(results)  # every row that finished, whatever ended the sweep
    if unwritten and not stopped:
        stopped = f"helisnake: error: cannot write -o {args.output}: {unwritten}"
    if stopped:
        print(f"{stopped}; {_kept(results, keyed)}; --resume runs the rest", file=sys.stderr)
        return 130 if stopped == "interrupted" else 1
    for line in failed[:3]:
        print(f"helisnake: error: a case failed: {line}", file=sys.stderr)
    if todo:
        # the engine's throughput: from the hand-over to the last row, its start-up (imports,
        # connecting to a scheduler) before it; docs/sweep.md
        print(f"ran {len(todo)} cases in {last - handed:.2f} s on {engine.where} "
              f"({(last - handed) / len(todo):.3f} s of wall time per case)")
    print(f"{_kept(results, keyed)}: {_counts(counts)}")
    return 1 if failed else 0


def _flush_quietly(results: Any) -> str:
    """A last flush on the way out; why it failed ("" when it did not): the file on disk is
    then the last complete one."""
    try:
        results.flush()
    except OSError as e:
        return e.strerror or str(e)
    return ""


def _check_worker(row: dict[str, Any], version: str) -> None:
    if row["code_version"] != version:
        raise ConfigError(f"worker {row['worker']} runs helisnake {row['code_version']}, this sweep "
                          f"{version}: install the same helisnake on every worker")


def _kept(results: Any, keyed: list[tuple[str, Any]]) -> str:
    done = sum(1 for k, _ in keyed if k in results)
    return f"{done} of {len(keyed)} cases in {results.path}"


def _counts(counts: Counter[str]) -> str:
    from helisnake.cli.sweep.case import OUTCOMES

    names = [*OUTCOMES, "not run"]
    return ", ".join(f"{n} {counts[n]}" for n in names if counts[n]) or "-"


def _progress(total: int, done: int, counts: str) -> Any:
    """Cases done of total, rate, time left, outcome counts: rich's progress bar, on stderr."""
    from rich.console import Console
    from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn,
                               TimeRemainingColumn)

    bar = Progress(TextColumn("cases"), BarColumn(), MofNCompleteColumn(),
                   TextColumn("{task.fields[rate]}"), TimeElapsedColumn(), TextColumn("left"),
                   TimeRemainingColumn(), TextColumn("{task.fields[counts]}"),
                   console=Console(stderr=True), refresh_per_second=1)  # cases take seconds: once a second is enough
    bar.add_task("sweep", total=total, completed=done, counts=counts, rate="")
    return _Rated(bar)


class _Rated:
    """The bar, with the rate in cases per minute (rich's speed column is per second)."""

    def __init__(self, bar: Any) -> None:
        self.bar = bar
        self.tasks = bar.tasks

    def __enter__(self) -> _Rated:
        self.bar.__enter__()
        return self

    def __exit__(self, *exc: Any) -> None:
        self.bar.__exit__(*exc)

    def update(self, **kw: Any) -> None:
        t = self.bar.tasks[0]
        self.bar.update(t.id, **kw)
        if t.speed:
            self.bar.update(t.id, rate=f"{t.speed * 60:.1f}/min")
