#!/usr/bin/env python3
"""`make mutation`: cosmic-ray over the modules that keep the robot on the pole, each module
against the tests that guard it (the table is pyproject.toml's [tool.helisnake.mutation]).

Why cosmic-ray and these operators: docs/mutation.md. The run mutates a copy of the tree
(build/mutation/tree.PID.MODULE, imported first through PYTHONPATH), never the working tree, so a run
stopped half way leaves no mutant behind and editing while it runs is safe.

Usage: scripts/mutation.py [-j JOBS] [MODULE ...]   (a module is its path under host/helisnake, its
file name or its stem: `monitor`, `link/client.py`). Prints a score per module and every
survivor; exits 1 if a module is below its target, on bad input, or when a baseline fails.
"""

from __future__ import annotations

import argparse
import ast
import compileall
import json
import os
import resource
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
import tomllib
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

import mutation_worker as worker

ROOT = Path(__file__).resolve().parent.parent
WORKER = ROOT / "scripts" / "mutation_worker.py"
PACKAGE = Path("host/helisnake")
OUT = ROOT / "build" / "mutation"
# what the copy leaves out: the venv, history and builds the guarding tests do not use
NOT_COPIED = {".venv", ".git", "build", "out", "__pycache__", ".pytest_cache",
              ".hypothesis"}

# The operators kept, one or two faults per site as a reviewer would write them (docs/mutation.md):
# arithmetic swapped with its inverse, a comparison's boundary moved and its sense reversed,
# a sign or a `not` dropped, and/or swapped, a constant ±1, a loop or an except that never runs.
# cosmic-ray's other replacements (a + b -> a ** b, a < b -> a is b, ...) are mostly crashes or
# type errors that any test kills; they would triple the run for no information.
BINARY_KEPT = ("Add_Sub", "Sub_Add", "Mul_Div", "Div_Mul", "FloorDiv_Div", "Mod_FloorDiv",
               "Pow_Mul", "BitOr_BitAnd", "BitAnd_BitOr", "BitXor_BitOr", "LShift_RShift",
               "RShift_LShift")
# A comparison reversed (< to >=), not moved by its equality (< to <=): on a measured float
# equality never happens (an equivalent mutant), and against a whole-number constant the
# constant's ±1 moves the boundary the same way.
COMPARISON_KEPT = ("Lt_GtE", "LtE_Gt", "Gt_LtE", "GtE_Lt", "Eq_NotEq", "NotEq_Eq", "Is_IsNot",
                   "IsNot_Is")
UNARY_KEPT = ("USub_UAdd", "Delete_Not")
EXCLUDED = [
    rf"core/ReplaceBinaryOperator_(?!({'|'.join(BINARY_KEPT)})$)",
    rf"core/ReplaceComparisonOperator_(?!({'|'.join(COMPARISON_KEPT)})$)",
    rf"core/ReplaceUnaryOperator_(?!({'|'.join(UNARY_KEPT)})$)",
    r"core/VariableReplacer", r"core/VariableInserter",
]
# -x: a killed mutant costs its first failing test only; the plugins left out cost a second
# of start-up per mutant (hypothesis' tests run without its pytest plugin)
PYTEST = ["-x", "-q", "-p", "no:cacheprovider", "-p", "no:benchmark",
          "-p", "no:hypothesispytest", "-o", "addopts=", "-W", "ignore"]


@dataclass(frozen=True)
class Guarded:
    module: str            # path under host/helisnake
    tests: tuple[str, ...]
    target: float | None   # share of mutants that must be killed, None: reported only

    @property
    def name(self) -> str:
        return self.module.removesuffix(".py").replace("/", ".")


def table() -> list[Guarded]:
    data = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["helisnake"]["mutation"]
    return [Guarded(m, tuple(v["tests"]), v.get("target")) for m, v in data["modules"].items()]


def select(rows: list[Guarded], wanted: list[str]) -> list[Guarded]:
    if not wanted:
        return rows
    picked = []
    for w in wanted:
        hits = [r for r in rows if w in (r.module, r.module.removesuffix(".py"), Path(r.module).name,
                                         Path(r.module).stem, r.name)]
        if not hits:
            sys.exit(f"mutation: no guarded module {w!r}; the table has "
                     f"{', '.join(Path(r.module).stem for r in rows)}")
        picked += [h for h in hits if h not in picked]
    return picked


def copy_tree(g: Guarded) -> Path:
    """The tree one module's mutants live in (the native modules built in host/ come along):
    one per module and run, so modules run side by side and two runs may overlap."""
    tree = OUT / f"tree.{os.getpid()}.{g.name}"
    if tree.exists():
        shutil.rmtree(tree)
    shutil.copytree(ROOT, tree, ignore=lambda d, names: [n for n in names if n in NOT_COPIED],
                    symlinks=True)
    # bytecode checked by the source's hash: a mutant (whatever its timestamp) is compiled
    # afresh, every other module is read from its .pyc instead of compiled once per mutant
    for part in ("host", "tests"):
        compileall.compile_dir(tree / part, quiet=1,
                               invalidation_mode=compileall.py_compile.PycInvalidationMode.CHECKED_HASH)
    return tree


def env(tree: Path) -> dict[str, str]:
    e = dict(os.environ)
    e["PYTHONPATH"] = str(tree / "host") + os.pathsep + e.get("PYTHONPATH", "")
    e["PYTHONDONTWRITEBYTECODE"] = "1"
    return e


def pytest_args(g: Guarded) -> list[str]:
    return [*PYTEST, *g.tests]


def socket_path(g: Guarded) -> str:
    # a unix socket's path is at most 107 bytes: not under the tree, whose path may be long
    return str(Path(tempfile.gettempdir()) / f"helisnake-mutation.{os.getpid()}.{g.name}.sock")


def test_command(g: Guarded) -> list[str]:
    """A mutant's tests: a client of the module's warm pytest (scripts/mutation_worker.py)."""
    return [sys.executable, "-S", "-I", str(WORKER), "run", socket_path(g)]


def cosmic_ray(tree: Path, *args: str) -> None:
    exe = Path(sys.executable).parent
    subprocess.run([str(exe / args[0]), *args[1:]], cwd=tree, env=env(tree), check=True,
                   stdout=subprocess.DEVNULL)


def config(g: Guarded, timeout: float) -> str:
    lines = ["[cosmic-ray]",
             f"module-path = {json.dumps(str(PACKAGE / g.module))}",
             f"timeout = {timeout:.0f}",
             "excluded-modules = []",
             f"test-command = {json.dumps(shlex.join(test_command(g)))}",
             "[cosmic-ray.distributor]",
             'name = "local"',
             "[cosmic-ray.filters.operators-filter]",
             f"exclude-operators = {json.dumps(EXCLUDED)}"]
    return "\n".join(lines) + "\n"


def unjudged_spans(path: Path) -> list[tuple[tuple[int, int], tuple[int, int]]]:
    """Where a mutant means nothing: annotations (never evaluated, `from __future__ import
    annotations`) and f-strings (a message's wording and figures: the tests read the decision,
    the Fault's kind, servo and time, not its prose)."""
    text = path.read_text()
    lines = text.splitlines()

    def pos(line: int, byte_col: int) -> tuple[int, int]:  # ast counts bytes, parso characters
        return line, len(lines[line - 1].encode()[:byte_col].decode())

    spans = []
    for node in ast.walk(ast.parse(text)):
        parts: list[ast.AST | None] = []
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            args = node.args
            parts = [a.annotation for a in args.posonlyargs + args.args + args.kwonlyargs]
            parts += [args.vararg and args.vararg.annotation, args.kwarg and args.kwarg.annotation, node.returns]
        elif isinstance(node, ast.AnnAssign):
            parts = [node.annotation]
        elif isinstance(node, ast.JoinedStr):
            parts = [node]
        spans += [(pos(p.lineno, p.col_offset), pos(p.end_lineno, p.end_col_offset)) for p in parts if p is not None]
    return spans


def bare_markers(path: Path) -> set[tuple[int, int]]:
    """Where the parameter lists' bare `*` and `/` stand (keyword-only, positional-only):
    cosmic-ray takes them for multiplication and division and swaps them, which only widens
    or narrows how a function may be called, never what it does."""
    import io
    import tokenize
    found = set()
    depth = 0
    after_def = False
    prev = None
    for tok in tokenize.generate_tokens(io.StringIO(path.read_text()).readline):
        if tok.type == tokenize.NAME and tok.string in ("def", "lambda"):
            after_def, depth = True, 0
        elif after_def and tok.type == tokenize.OP:
            if tok.string in "([{":
                depth += 1
            elif tok.string in ")]}":
                depth -= 1
                after_def = depth > 0
            elif tok.string in ("*", "/") and depth == 1 and prev in ("(", ","):
                found.add(tok.start)
            elif tok.string == ":" and depth == 0:
                after_def = False
        if tok.type == tokenize.OP:
            prev = tok.string
    return found


def skip_unjudged(path: Path, db: Path) -> None:
    from cosmic_ray.work_db import WorkDB, use_db
    from cosmic_ray.work_item import WorkerOutcome, WorkResult

    spans = unjudged_spans(path)
    markers = bare_markers(path)
    with use_db(str(db), WorkDB.Mode.open) as wdb:
        for item in list(wdb.pending_work_items):
            start = tuple(item.mutations[0].start_pos)
            if any(a <= start < b for a, b in spans):
                reason = "annotation or message"
            elif start in markers:
                reason = "a parameter list's bare * or /"
            else:
                continue
            wdb.set_result(item.job_id, WorkResult(output=reason, worker_outcome=WorkerOutcome.SKIPPED))


def baseline_file(g: Guarded) -> Path:
    return OUT / f"{g.name}.baseline.json"


def baseline(g: Guarded, tree: Path) -> float:
    """The guarding tests on the unmutated tree: they must pass; their time sets the timeout,
    and each test's time and the lines it runs the order the mutants run them in."""
    start = time.monotonic()
    run = subprocess.run([sys.executable, str(WORKER), "baseline", str(baseline_file(g)),
                          str(tree / PACKAGE / g.module), "--", *pytest_args(g)],
                         cwd=tree, env=env(tree), capture_output=True, text=True)
    took = time.monotonic() - start
    if run.returncode != 0:
        tail = "\n".join((run.stdout + run.stderr).strip().splitlines()[-15:])
        sys.exit(f"mutation: {g.module}'s tests fail before any mutation:\n{tail}")
    return took


@dataclass
class Score:
    killed: int
    total: int
    survivors: list[str]
    seconds: float  # the mutants' wall time
    cpu: float  # s of CPU the mutants' tests took

    @property
    def share(self) -> float:
        return self.killed / self.total if self.total else 1.0


def survivor_line(g: Guarded, mutation, diff: str) -> str:
    line = mutation.start_pos[0]
    changed = [d[1:].strip() for d in diff.splitlines() if d.startswith("+") and not d.startswith("+++")]
    return f"  {g.module}:{line}  {mutation.operator_name.removeprefix('core/')}  ->  {' / '.join(changed)}"


def run(g: Guarded) -> Score:
    tree = copy_tree(g)
    try:
        return _run(g, tree)
    finally:
        shutil.rmtree(tree, ignore_errors=True)


def _run(g: Guarded, tree: Path) -> Score:
    from cosmic_ray.work_db import WorkDB, use_db
    from cosmic_ray.work_item import TestOutcome, WorkerOutcome

    took = baseline(g, tree)
    cfg, db = OUT / f"{g.name}.toml", OUT / f"{g.name}.sqlite"
    cfg.write_text(config(g, timeout=max(20.0, 5 * took)))
    db.unlink(missing_ok=True)
    cosmic_ray(tree, "cosmic-ray", "init", str(cfg), str(db))
    cosmic_ray(tree, "cr-filter-operators", str(db), str(cfg))
    cosmic_ray(tree, "cr-filter-pragma", str(db))
    skip_unjudged(tree / PACKAGE / g.module, db)
    with use_db(str(db), WorkDB.Mode.open) as wdb:
        pending = wdb.num_work_items - wdb.num_results
    print(f"{g.module}: {pending} mutants against {len(g.tests)} test file(s), "
          f"baseline {took:.1f} s, about {pending * took / 60:.0f} min", flush=True)
    start = time.monotonic()
    sock = socket_path(g)
    Path(sock).unlink(missing_ok=True)
    server = subprocess.Popen([sys.executable, str(WORKER), "serve", sock, str(tree),
                               str(tree / PACKAGE / g.module), str(baseline_file(g)), "--", *pytest_args(g)],
                              cwd=tree, env=env(tree), stdout=subprocess.PIPE, text=True)
    cpu = float("nan")
    try:
        if server.stdout.readline().strip() != "ready":
            sys.exit(f"mutation: {g.module}: the warm pytest did not start")
        cosmic_ray(tree, "cosmic-ray", "exec", str(cfg), str(db))
        cpu = worker.stop(sock)
    finally:
        server.kill()
        server.wait()
        Path(sock).unlink(missing_ok=True)
    seconds = time.monotonic() - start
    killed = total = 0
    survivors = []
    with use_db(str(db), WorkDB.Mode.open) as wdb:
        for item, result in wdb.completed_work_items:
            if result.worker_outcome == WorkerOutcome.SKIPPED:
                continue
            total += 1
            if result.test_outcome == TestOutcome.SURVIVED:
                survivors.append(survivor_line(g, item.mutations[0], result.diff or ""))
            else:
                killed += 1
    survivors.sort(key=lambda s: int(s.split(":")[1].split()[0]))
    return Score(killed, total, survivors, seconds, cpu)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("modules", nargs="*", help="guarded modules to run (default: all)")
    ap.add_argument("-j", "--jobs", type=int, default=2, help="modules run side by side (default 2)")
    args = ap.parse_args(argv)
    if args.jobs < 1:
        sys.exit(f"mutation: --jobs {args.jobs}: at least 1")
    rows = select(table(), args.modules)
    OUT.mkdir(parents=True, exist_ok=True)
    scores: dict[str, tuple[Guarded, Score]] = {}
    begin = time.monotonic()
    # each module's mutants are subprocesses (pytest), so threads are enough to run modules side by side
    # the largest modules first, so that a long one does not start last and run alone
    by_size = sorted(rows, key=lambda r: -(ROOT / PACKAGE / r.module).stat().st_size)
    with ThreadPoolExecutor(args.jobs) as pool:
        futures = {pool.submit(run, g): g for g in by_size}
        for done in as_completed(futures):  # each module's line as soon as it is done
            g, s = futures[done], done.result()
            scores[g.module] = (g, s)
            print(f"{g.module}: {s.killed}/{s.total} killed ({s.share:.1%}) in {s.seconds / 60:.1f} min, "
                  f"{s.cpu / 60:.1f} min of CPU, load {os.getloadavg()[0]:.1f}", flush=True)
            for line in s.survivors:
                print(line, flush=True)
    used = resource.getrusage(resource.RUSAGE_CHILDREN)
    print(f"\nmutation score per module ({(time.monotonic() - begin) / 60:.1f} min, "
          f"{sum(s.cpu for _, s in scores.values()) / 60:.1f} min of the mutants' CPU, "
          f"{(used.ru_utime + used.ru_stime) / 60:.1f} min of CPU in all, "
          f"load {os.getloadavg()[0]:.1f}):")
    below = []
    for g in rows:
        s = scores[g.module][1]
        verdict = "" if g.target is None else ("  ok" if s.share >= g.target else "  BELOW")
        target = "reported" if g.target is None else f"target {g.target:.0%}"
        print(f"  {g.module:28s} {s.killed:4d}/{s.total:<4d} {s.share:6.1%}  {len(s.survivors):3d} survive  "
              f"({target}){verdict}")
        if g.target is not None and s.share < g.target:
            below.append(g.module)
    if below:
        print(f"mutation: below target: {', '.join(below)}")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
