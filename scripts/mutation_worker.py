#!/usr/bin/env python3
"""A warm pytest for `make mutation` (scripts/mutation.py): one server per guarded module forks
a fresh child per mutant, so a mutant does not pay for the interpreter, pytest, numpy, scipy
and MuJoCo again (about 0.7 s of CPU each, more than most mutants' tests).

The server imports only what lives outside the tree (the third-party packages the tests load);
each child imports helisnake and the tests from the tree's files, so it sees the mutant
cosmic-ray has just written. Each child runs only the tests that run the lines the mutant
changed (coverage per test, from the baseline run), fastest first, so with -x a killed mutant
costs its quickest failing test and a mutant no test reaches costs nothing.

    mutation_worker.py baseline OUT MODULE -- PYTEST_ARGS...            the unmutated run
    mutation_worker.py serve SOCKET TREE MODULE OUT -- PYTEST_ARGS...   the server, per module
    mutation_worker.py run SOCKET                                       a mutant's test command

scripts/mutation.py stops the server with `stop()` and reads its children's CPU time.

`run` hands its stdout and stderr to the server, which gives them to the child, and exits with
the child's pytest status. When cosmic-ray kills a `run` on its timeout, the server sees the
socket close and kills the child's process group.
"""

from __future__ import annotations

import importlib
import json
import os
import resource
import select
import signal
import socket
import struct
import sys
from pathlib import Path


class Baseline:
    """A pytest plugin for the unmutated run: each test's time, the lines of the guarded module
    each test runs (coverage, one context per test), and the tests that start a process
    (coverage cannot see into it). Written to `out` as JSON when the run ends."""

    def __init__(self, out: Path, module: Path) -> None:
        import coverage
        self.out = out
        self.module = str(module.resolve())
        self.cov = coverage.Coverage(data_file=None, include=[self.module])
        self.times: dict[str, float] = {}
        self.spawners: set[str] = set()
        self.current = ""

    def start(self) -> None:
        import subprocess
        popen_init = subprocess.Popen.__init__
        plugin = self

        def spy(self_, *a, **kw):  # noqa: ANN001, ANN202
            plugin.spawners.add(plugin.current)
            popen_init(self_, *a, **kw)
        subprocess.Popen.__init__ = spy
        self.cov.start()

    def pytest_runtest_setup(self, item) -> None:
        self.current = item.nodeid
        self.cov.switch_context(item.nodeid)

    def fixture_setup(self, fixturedef, request):  # noqa: ANN001, ANN201
        """A fixture's lines count for every test that shares it: a module's fixture runs in
        its first test only, and the file's other tests read what it made. (A hook wrapper:
        main() marks it so, as this file imports no pytest for the client's sake.)"""
        file = self.current.split("::")[0]
        context = {"function": self.current, "class": f"fixture:{file}", "module": f"fixture:{file}"}
        self.cov.switch_context(context.get(fixturedef.scope, "fixture:"))  # package, session: all
        try:
            return (yield)
        finally:
            self.cov.switch_context(self.current)

    def pytest_runtest_call(self, item) -> None:
        self.cov.switch_context(item.nodeid)

    def pytest_runtest_teardown(self, item) -> None:
        self.cov.switch_context(f"fixture:{item.nodeid.split('::')[0]}")

    def pytest_runtest_logreport(self, report) -> None:
        self.times[report.nodeid] = self.times.get(report.nodeid, 0.0) + report.duration

    def pytest_sessionfinish(self) -> None:
        self.cov.stop()
        lines = self.cov.get_data().contexts_by_lineno(self.module)
        self.out.write_text(json.dumps({"times": self.times, "spawners": sorted(self.spawners - {""}),
                                        "lines": {str(n): sorted(c) for n, c in lines.items()}}))


class Order:
    """A pytest plugin for a mutant: only the tests that run its changed lines, fastest first
    (with the ones that start a process, which coverage cannot see into). A mutant on lines no
    test runs runs nothing: it survives, as it would after the whole run. A line run at import
    or in a fixture runs every test. Leaving a test out can only let a mutant survive, never
    kill one: an error here makes the score lower, not higher."""

    def __init__(self, baseline: dict, changed: set[int]) -> None:
        self.times: dict[str, float] = baseline["times"]
        self.spawners = set(baseline["spawners"])
        by_line = baseline["lines"]
        contexts: set[str] = set().union(*(by_line.get(str(n), ()) for n in changed))
        # a line run at import ("": the module's own lines) or in a session's fixture
        # ("fixture:") reaches every test; one in a module's fixture every test of its file
        self.everyone = not changed or bool(contexts & {"", "fixture:"})
        self.reaching = {c for c in contexts if not c.startswith("fixture:")}
        self.files = {c.removeprefix("fixture:").split("::")[0] for c in contexts if c.startswith("fixture:")}

    def reaches(self, item) -> bool:
        nodeid = item.nodeid
        return (self.everyone or nodeid in self.reaching or nodeid in self.spawners
                or nodeid.split("::")[0] in self.files)

    def pytest_collection_modifyitems(self, items: list, config) -> None:
        left = [i for i in items if not self.reaches(i)]
        if left:
            config.hook.pytest_deselected(items=left)
        items[:] = sorted((i for i in items if self.reaches(i)),
                          key=lambda i: self.times.get(i.nodeid, float("inf")))


def changed_lines(original: list[str], now: list[str]) -> set[int]:
    """The original's line numbers (1-based) a mutant changed, widened to the whole statement
    each sits in (a statement over several lines may be traced at any of them)."""
    import difflib
    changed: set[int] = set()
    for tag, i1, i2, _, _ in difflib.SequenceMatcher(None, original, now, autojunk=False).get_opcodes():
        if tag != "equal":
            changed.update(range(i1 + 1, max(i2, i1 + 1) + 1))
    return changed


def statements(text: str) -> dict[int, range]:
    """For each line, the lines of the innermost simple statement that holds it."""
    import ast
    spans: dict[int, range] = {}
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, ast.stmt):
            # a compound statement by its header only (up to its body), a decorated one from
            # its first decorator
            body = getattr(node, "body", None)
            first = min([node.lineno, *(d.lineno for d in getattr(node, "decorator_list", ()))])
            last = node.end_lineno if not body else max(node.lineno, body[0].lineno - 1)
            span = range(first, last + 1)
            for n in span:
                if n not in spans or len(span) < len(spans[n]):
                    spans[n] = span
    return spans


def third_party(tree: Path) -> list[str]:
    """The modules a collection of these tests loads from outside the tree, read from a child's
    sys.modules (the child is thrown away: the server itself never imports the tree)."""
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:
        os.close(r)
        import pytest
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            os.dup2(null.fileno(), 2)
            pytest.main([*PYTEST_ARGS, "--collect-only"])
        names = [n for n, m in list(sys.modules.items())
                 if not n.startswith(("helisnake", "tests", "conftest", "test_", "__main__"))
                 and not str(getattr(m, "__file__", None) or "").startswith(str(tree))]
        os.write(w, json.dumps(names).encode())
        os._exit(0)
    os.close(w)
    data = b""
    while chunk := os.read(r, 1 << 16):
        data += chunk
    os.waitpid(pid, 0)
    return json.loads(data or b"[]")


PYTEST_ARGS: list[str] = []


def serve(sock_path: str, tree: Path, module: Path, baseline_file: Path, args: list[str]) -> None:
    PYTEST_ARGS[:] = args
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # a forked child with a thread pool
    baseline = json.loads(baseline_file.read_text())
    original = module.read_text()  # read before cosmic-ray's first mutant
    spans = statements(original)
    for name in third_party(tree):
        try:
            importlib.import_module(name)
        except Exception:  # a module that only imports in its own context: the child loads it
            pass
    import pytest
    srv = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    srv.bind(sock_path)
    srv.listen(1)
    print("ready", flush=True)
    while True:
        conn, _ = srv.accept()
        with conn:
            msg, fds, _, _ = socket.recv_fds(conn, 16, 2)
            if msg == b"stop":
                usage = resource.getrusage(resource.RUSAGE_CHILDREN)
                conn.sendall(struct.pack("!d", usage.ru_utime + usage.ru_stime))
                return
            pid = os.fork()
            if pid == 0:
                srv.close()
                conn.close()
                os.setpgid(0, 0)  # its own group, so a timeout kills what the tests started
                die_with_parent()
                os.dup2(fds[0], 1)
                os.dup2(fds[1], 2)
                lines = changed_lines(original.splitlines(), module.read_text().splitlines())
                widened = {n for line in lines for n in spans.get(line, (line,))}
                code = pytest.main(list(args), plugins=[Order(baseline, widened)])
                sys.stdout.flush()
                sys.stderr.flush()
                # nothing collected: no test reaches the mutant, which survives
                os._exit(0 if code == pytest.ExitCode.NO_TESTS_COLLECTED else int(code))
            for fd in fds:
                os.close(fd)
            status = watch(conn, pid)
            if status is not None:
                conn.sendall(struct.pack("!i", status))


def die_with_parent() -> None:
    """The child is in a group of its own, which a ^C or a kill of the run does not reach:
    the kernel kills it when the server goes (Linux's PR_SET_PDEATHSIG)."""
    import ctypes
    ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # 1: PR_SET_PDEATHSIG
    if os.getppid() == 1:  # the server went before the call took
        os._exit(1)


def watch(conn: socket.socket, pid: int) -> int | None:
    """The child's exit status; None when the client went away first (killed on its timeout):
    then the child and whatever it started are killed."""
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            return os.waitstatus_to_exitcode(status)
        readable, _, _ = select.select([conn], [], [], 0.02)
        if readable and not conn.recv(1, socket.MSG_PEEK):
            try:
                os.killpg(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            os.waitpid(pid, 0)
            return None


def _answer(conn: socket.socket, n: int) -> bytes | None:
    """The server's n-byte answer, or None when it closed the connection first."""
    data = b""
    while len(data) < n:
        chunk = conn.recv(n - len(data))
        if not chunk:
            return None
        data += chunk
    return data


def run(sock_path: str) -> int:
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as conn:
        conn.connect(sock_path)
        socket.send_fds(conn, [b"run"], [1, 2])
        data = _answer(conn, 4)
    if data is None:
        return 3  # the server lost the child: count the mutant killed, as a crash is
    code = struct.unpack("!i", data)[0]
    return code if code >= 0 else 1  # a child killed by a signal (a mutant's crash) is a failure


def stop(sock_path: str) -> float:
    """Stops the server; the CPU seconds its children (the mutants' tests) took."""
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as conn:
        conn.connect(sock_path)
        socket.send_fds(conn, [b"stop"], [1, 2])
        data = _answer(conn, 8)
    return float("nan") if data is None else struct.unpack("!d", data)[0]


def main(argv: list[str]) -> int:
    if argv[:1] == ["baseline"] and "--" in argv:
        import pytest
        sep = argv.index("--")
        out, module = argv[1:sep]
        Baseline.pytest_fixture_setup = pytest.hookimpl(wrapper=True)(Baseline.fixture_setup)
        plugin = Baseline(Path(out), Path(module))
        plugin.start()
        return int(pytest.main(argv[sep + 1:], plugins=[plugin]))
    if argv[:1] == ["serve"] and "--" in argv:
        sep = argv.index("--")
        sock_path, tree, module, baseline = argv[1:sep]
        serve(sock_path, Path(tree), Path(module), Path(baseline), argv[sep + 1:])
        return 0
    if argv[:1] == ["run"] and len(argv) == 2:
        return run(argv[1])
    sys.exit(__doc__)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
