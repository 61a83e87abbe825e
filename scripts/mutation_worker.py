#!/usr/bin/env python3
"""A warm pytest for `make mutation` (scripts/mutation.py): one server per guarded module forks
a fresh child per mutant, so a mutant does not pay for the interpreter, pytest, numpy, scipy
and MuJoCo again (about 0.7 s of CPU each, more than most mutants' tests).

The server imports only what lives outside the tree (the third-party packages the tests load);
each child imports helisnake and the tests from the tree's files, so it sees the mutant
cosmic-ray has just written. Each child runs the module's tests fastest first (their times
from the baseline run, written by this file's plugin), so with -x a killed mutant costs its
quickest failing test.

    mutation_worker.py baseline DURATIONS -- PYTEST_ARGS...            the unmutated run, timed
    mutation_worker.py serve SOCKET TREE DURATIONS -- PYTEST_ARGS...   the server, per module
    mutation_worker.py run SOCKET                                      a mutant's test command
    mutation_worker.py stop SOCKET

`run` hands its stdout and stderr to the server, which gives them to the child, and exits with
the child's pytest status. When cosmic-ray kills a `run` on its timeout, the server sees the
socket close and kills the child's process group.
"""

from __future__ import annotations

import importlib
import json
import os
import select
import signal
import socket
import struct
import sys
from pathlib import Path


class Fastest:
    """A pytest plugin: items ordered by their baseline time (unknown ones last), or, with
    `record`, each test's time written to `durations` when the run ends."""

    def __init__(self, durations: Path, record: bool = False) -> None:
        self.durations = durations
        self.record = record
        self.times: dict[str, float] = {}
        if not record and durations.exists():
            self.times = json.loads(durations.read_text())

    def pytest_collection_modifyitems(self, items: list) -> None:
        if not self.record:
            items.sort(key=lambda i: self.times.get(i.nodeid, float("inf")))

    def pytest_runtest_logreport(self, report) -> None:
        if self.record:
            self.times[report.nodeid] = self.times.get(report.nodeid, 0.0) + report.duration

    def pytest_sessionfinish(self) -> None:
        if self.record:
            self.durations.write_text(json.dumps(self.times, indent=0))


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


def serve(sock_path: str, tree: Path, durations: Path, args: list[str]) -> None:
    PYTEST_ARGS[:] = args
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # a forked child with a thread pool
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
                return
            pid = os.fork()
            if pid == 0:
                srv.close()
                conn.close()
                os.setpgid(0, 0)
                os.dup2(fds[0], 1)
                os.dup2(fds[1], 2)
                code = pytest.main(list(args), plugins=[Fastest(durations)])
                sys.stdout.flush()
                sys.stderr.flush()
                os._exit(int(code))
            for fd in fds:
                os.close(fd)
            status = watch(conn, pid)
            if status is not None:
                conn.sendall(struct.pack("!i", status))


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


def run(sock_path: str, message: bytes = b"run") -> int:
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as conn:
        conn.connect(sock_path)
        socket.send_fds(conn, [message], [1, 2])
        if message == b"stop":
            return 0
        data = b""
        while len(data) < 4:
            chunk = conn.recv(4 - len(data))
            if not chunk:
                return 3  # the server lost the child: count the mutant killed, as a crash is
            data += chunk
    code = struct.unpack("!i", data)[0]
    return code if code >= 0 else 1  # a child killed by a signal (a mutant's crash) is a failure


def main(argv: list[str]) -> int:
    if argv[:1] == ["baseline"] and "--" in argv:
        import pytest
        sep = argv.index("--")
        return int(pytest.main(argv[sep + 1:], plugins=[Fastest(Path(argv[1]), record=True)]))
    if argv[:1] == ["serve"] and "--" in argv:
        sep = argv.index("--")
        sock_path, tree, durations = argv[1:sep]
        serve(sock_path, Path(tree), Path(durations), argv[sep + 1:])
        return 0
    if argv[:1] == ["run"] and len(argv) == 2:
        return run(argv[1])
    if argv[:1] == ["stop"] and len(argv) == 2:
        return run(argv[1], b"stop")
    sys.exit(__doc__)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
