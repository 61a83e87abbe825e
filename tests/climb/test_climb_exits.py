"""Every way out of a climb ends in HOLD first: a failed output (log, capture, stdout,
summary) or a catchable signal. Checked against the plant's ground truth on sim://:
the wheel servos stand still and the joints keep their torque, within less than the
bridge's watchdog time (250 ms), so it was the host's HOLD and not the failsafe."""

from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from helisnake.cli import climb_cmd, main
from helisnake.controller import climber as climber_mod
from helisnake.sim import port as sim_port

WHEEL_IDS = range(21, 28)


@pytest.fixture
def world(monkeypatch):
    """The simulated port and plant hook of the next climb, for ground truth."""
    seen: dict = {}
    real = sim_port.simulated

    def spy(port):
        sim = real(port)
        if sim is not None:
            seen["port"], seen["hook"] = sim, sim.plant
        return sim

    monkeypatch.setattr(sim_port, "simulated", spy)
    return seen


def assert_held(world) -> None:
    """Wheels stopped and joints under torque, by the simulator's own state, then still
    so after another 0.1 s of simulated time (less than the watchdog)."""
    port, hook = world["port"], world["hook"]
    port.board.advance(0.1)
    for sid in WHEEL_IDS:
        assert port.bus.servo(sid).speed_rad_s == 0.0, f"wheel {sid} still turning"
    assert all(port.bus.servo(sid).torque_enabled for sid in range(1, 19)), "a joint lost torque"
    h0 = hook.state.height
    port.board.advance(0.1)
    assert abs(hook.state.height - h0) < 1e-6
    assert hook.state.height > 0.005, "the fault came before the climb started: the test proves nothing"


def mid_climb(monkeypatch, action, at=0.02):
    """Run `action(climber)` once, in the climb phase, after `at` metres of odometry."""
    real = climber_mod.Climber._cycle
    done = []

    def cycle(self, period, send=True):
        if self._phase == "climb" and self.odometry > at and not done:
            done.append(True)
            action(self)
        return real(self, period, send)

    monkeypatch.setattr(climber_mod.Climber, "_cycle", cycle)
    return done


class FullAfter:
    """A text file that fails with ENOSPC once `limit` characters have been written,
    as a filling disk does."""

    def __init__(self, f, limit: int) -> None:
        self._f, self._left = f, limit

    def write(self, text: str) -> int:
        self._left -= len(text)
        if self._left < 0:
            raise OSError(errno.ENOSPC, "No space left on device")
        return self._f.write(text)

    def __getattr__(self, name):
        return getattr(self._f, name)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self._f.close()


def fill_mid_climb(monkeypatch, option: str) -> None:
    """The disk under `option`'s file fills up once the climb is under way."""
    real = climb_cmd.open_output
    files = []

    def open_output(opt, name, newline=None):
        f = real(opt, name, newline)
        if opt == option:
            files.append(FullAfter(f, 10**12))
            return files[-1]
        return f

    def fill(climber):
        for f in files:
            f._left = 0

    monkeypatch.setattr(climb_cmd, "open_output", open_output)
    mid_climb(monkeypatch, fill)


def climb_argv(tmp_path: Path, *extra: str) -> list[str]:
    return ["climb", "--port", "sim://", "--pole-diameter", "0.145", "--height", "0.3", "--summary-json",
            str(tmp_path / "s.json"), *extra]


def one_line(err: str) -> str:
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err


@pytest.mark.parametrize("option", ["--log", "--capture"])
def test_output_that_fills_mid_climb_ends_in_hold(monkeypatch, tmp_path, capsys, world, option):
    fill_mid_climb(monkeypatch, option)
    rc = main(climb_argv(tmp_path, option, str(tmp_path / "out")))
    err = one_line(capsys.readouterr().err)
    assert rc == 1
    assert f"cannot write {option}" in err and "No space left on device" in err and "hold" in err
    s = json.loads((tmp_path / "s.json").read_text())
    assert s["finished"] and s["in_hold"] and not s["reached"]
    assert s["faults"][0]["kind"] == "output"
    assert s["phases"][-1]["name"] == "hold"
    assert_held(world)


def test_stdout_that_breaks_mid_climb_ends_in_hold(monkeypatch, tmp_path, capsys, world):
    class Pipe:
        """stdout into `head`: fine for a few lines, then the reader is gone."""
        lines = 0

        def write(self, text):
            Pipe.lines += 1
            if Pipe.lines > 14:
                raise BrokenPipeError(errno.EPIPE, "Broken pipe")
            return len(text)

        def flush(self):
            if Pipe.lines > 14:
                raise BrokenPipeError(errno.EPIPE, "Broken pipe")

        def isatty(self):
            return False

    monkeypatch.setattr(sys, "stdout", Pipe())
    rc = main(climb_argv(tmp_path))
    err = one_line(capsys.readouterr().err)
    assert rc == 1 and "cannot write stdout: Broken pipe" in err and "left in hold" in err
    s = json.loads((tmp_path / "s.json").read_text())
    assert s["in_hold"] and s["faults"][0]["kind"] == "output"
    assert_held(world)


@pytest.mark.parametrize("sig", ["SIGTERM", "SIGHUP", "SIGINT", "SIGQUIT", "SIGUSR1"])
def test_signal_mid_climb_ends_in_hold(monkeypatch, tmp_path, capsys, world, sig):
    mid_climb(monkeypatch, lambda c: os.kill(os.getpid(), getattr(signal, sig)))
    before = signal.getsignal(signal.SIGTERM)
    rc = main(climb_argv(tmp_path, "--log", str(tmp_path / "l.csv")))
    out, err = capsys.readouterr()
    assert rc == (130 if sig == "SIGINT" else 1)  # Ctrl-C: the shell's 128 + SIGINT
    assert f"stopped by {sig}" in one_line(err) and "left in hold" in err
    s = json.loads((tmp_path / "s.json").read_text())
    assert s["in_hold"] and s["faults"][0]["kind"] == "interrupted"
    assert (tmp_path / "l.csv").read_text().splitlines()[-1].split(",")[1] == "hold"
    assert signal.getsignal(signal.SIGTERM) is before, "the climb's handlers were left installed"
    assert_held(world)


def test_unexpected_error_mid_climb_ends_in_hold(monkeypatch, tmp_path, capsys, world):
    def boom(c):
        raise ZeroDivisionError("a bug")

    mid_climb(monkeypatch, boom)
    rc = main(climb_argv(tmp_path))
    assert rc == 1
    s = json.loads((tmp_path / "s.json").read_text())
    assert s["in_hold"] and "ZeroDivisionError: a bug" in s["faults"][0]["message"]
    assert_held(world)


@pytest.mark.parametrize("option, name, why", [
    # a missing directory is made (cli/outputs.py make_parent); one that cannot be is refused
    ("--summary-json", "/proc/helisnake-nodir/x.json",
     "cannot make its directory /proc/helisnake-nodir: No such file or directory"),
    ("--log", "/proc/helisnake-nodir/x.csv", "cannot make its directory /proc/helisnake-nodir: No such file or directory"),
    ("--capture", "/proc/helisnake-nodir/x.txt",
     "cannot make its directory /proc/helisnake-nodir: No such file or directory"),
    ("--log", "/dev/full", "No space left on device"),
    ("--capture", "/dev/full", "No space left on device"),
    ("--summary-json", "/dev/full", "No space left on device"),
    ("--log", "", "empty file name"),
])
def test_unwritable_output_is_refused_before_any_motion(monkeypatch, capsys, option, name, why):
    opened = []
    monkeypatch.setattr(climb_cmd, "Climber", lambda *a, **k: opened.append(1), raising=False)
    from helisnake.link import client
    monkeypatch.setattr(client.BridgeClient, "open", classmethod(lambda *a, **k: opened.append(1)))
    rc = main(["climb", "--height", "0.1", option, name])
    err = one_line(capsys.readouterr().err)
    assert rc == 1 and not opened
    assert err == f"helisnake: error: cannot write {option} {name}: {why}\n" if name else why in err


def test_timestamps_count_from_the_start_of_the_run(monkeypatch, tmp_path):
    """A wall clock counts from boot; the run's times must start near 0 whatever the clock."""
    from helisnake.link.client import BridgeClient

    real_init = BridgeClient.__init__

    def init(self, port, *a, **kw):
        real_init(self, port, *a, **kw)
        inner = self.clock

        class Boot:  # the clock of a machine up for 983 s
            def now(self):
                return inner.now() + 983.0

            def sleep(self, s):
                inner.sleep(s)

        self.clock = self._t.clock = Boot()
        self._t.last_tx = self._t.last_rx = self.clock.now()

    monkeypatch.setattr(BridgeClient, "__init__", init)
    log, cap = tmp_path / "l.csv", tmp_path / "c.txt"
    assert main(climb_argv(tmp_path, "--log", str(log), "--capture", str(cap))) == 0
    s = json.loads((tmp_path / "s.json").read_text())
    assert s["phases"][0]["start_s"] == pytest.approx(0.0, abs=0.01)
    assert s["phases"][-1]["end_s"] == pytest.approx(s["duration_s"], abs=0.01) and s["duration_s"] < 60
    rows = log.read_text().splitlines()[1:]
    assert 0 <= float(rows[0].split(",")[0]) < 1 and float(rows[-1].split(",")[0]) < 60
    first = [ln for ln in cap.read_text().splitlines() if not ln.startswith("#")][0]
    assert 0 <= float(first.split()[0]) < 1


def exe() -> str:
    path = Path(sys.executable).parent / "helisnake"
    assert path.exists()
    return str(path)


def test_real_broken_pipe_and_sigterm_in_a_subprocess(tmp_path):
    """The real thing, as a user's shell does it: `climb | head -2`, then `kill`."""
    s1 = tmp_path / "pipe.json"
    p = subprocess.Popen([exe(), "climb", "--height", "0.3", "--summary-json", str(s1)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    for _ in range(2):
        p.stdout.readline()
    p.stdout.close()  # `head -2` exits
    err = p.stderr.read()
    assert p.wait(timeout=120) == 1
    assert one_line(err).startswith("helisnake: error: cannot write stdout") and "left in hold" in err
    s = json.loads(s1.read_text())
    assert s["in_hold"] and s["faults"][0]["kind"] == "output" and not s["reached"]

    s2 = tmp_path / "term.json"
    p = subprocess.Popen([exe(), "climb", "--height", "1", "--port", "sim://?realtime=1",
                          "--summary-json", str(s2)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        if " climb " in p.stdout.readline():
            break
    p.send_signal(signal.SIGTERM)
    out, err = p.communicate(timeout=60)
    assert p.returncode == 1
    assert "stopped by SIGTERM" in one_line(err)
    s = json.loads(s2.read_text())
    assert s["in_hold"] and s["faults"][0]["kind"] == "interrupted"
    assert s["phases"][-1]["name"] == "hold" and s["phases"][-2]["name"] == "climb"
    assert s["phases"][0]["start_s"] < 1.0  # from the start of the run, not the machine's boot


def test_a_second_signal_does_not_cut_the_hold_short(monkeypatch, tmp_path, capsys, world):
    """An impatient double Ctrl-C: the second one, during the HOLD, is not a traceback
    and does not stop the HOLD from being sent."""
    def twice(c):
        os.kill(os.getpid(), signal.SIGINT)
        os.kill(os.getpid(), signal.SIGINT)

    mid_climb(monkeypatch, twice)
    rc = main(climb_argv(tmp_path))
    err = one_line(capsys.readouterr().err)
    assert rc == 130 and "stopped by SIGINT (Ctrl-C)" in err
    assert json.loads((tmp_path / "s.json").read_text())["in_hold"]
    assert_held(world)


def test_summary_that_cannot_be_written_at_the_end_is_one_line(monkeypatch, tmp_path, capsys, world):
    fill_mid_climb(monkeypatch, "--summary-json")
    rc = main(climb_argv(tmp_path))
    err = one_line(capsys.readouterr().err)
    assert rc == 1 and "cannot write --summary-json" in err and "No space left on device" in err
    assert_held(world)
