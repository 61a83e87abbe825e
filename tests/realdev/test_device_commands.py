"""Over the pseudo-terminal, as on a bench with a real bridge: the signals a user sends a
climb (each ends in hold; the bridge's own account of its servos is the check) and
`servo setup`, a person plugging in one servo per prompt. And no bridge command runs
without being told its port."""

from __future__ import annotations

import json
import os
import signal
from pathlib import Path

import pytest

from helisnake.cli import main
from helisnake.cli.port_arg import PORT_ENV
from tests.realdev.conftest import Command

CLIMB = ("--pole-diameter", "0.145", "--pitch", "15", "--speed", "1")


@pytest.mark.parametrize("sig, status", [(signal.SIGINT, 130), (signal.SIGTERM, 1)])
def test_a_signal_mid_climb_ends_in_hold_on_the_device(bridge, tmp_path, sig, status):
    b = bridge()
    summary = tmp_path / "s.json"
    cmd = Command("climb", "--port", b.path, *CLIMB, "--height", "1", "--summary-json", str(summary))
    cmd.read_until(" climb ", timeout=60)
    cmd.proc.send_signal(sig)
    assert cmd.finish() == status
    lines = cmd.err.splitlines()
    assert len(lines) == 1 and f"stopped by {sig.name}" in lines[0] and "left in hold" in lines[0], cmd.err
    s = json.loads(summary.read_text())
    assert s["in_hold"] and s["faults"][0]["kind"] == "interrupted" and not s["reached"]
    assert [p["name"] for p in s["phases"]][-2:] == ["climb", "hold"]
    servos = b.state()["servos"]  # the bridge's side: wheels stopped, every servo still holding
    assert len(servos) == 25 and all(sv["torque"] for sv in servos)
    assert all(sv["speed"] == 0 for sv in servos if sv["wheel_mode"])


def test_servo_setup_on_the_device_one_servo_per_prompt(bridge, tmp_path):
    """docs/bring-up.md §3 on a bench: an empty bus, a three-link robot file; at each prompt the
    person plugs in the servo asked for, then presses Enter."""
    b = bridge("servos=none")
    robot = tmp_path / "robot.toml"
    robot.write_text("links = 3\n")
    cmd = Command("servo", "setup", "--port", b.path, "--robot", str(robot), "--ids", "0-3", stdin=True)
    for n in range(1, 10):
        prompt = cmd.read_until("then press Enter ", timeout=60).splitlines()[-1]
        assert prompt.startswith(f"[{n}/9] connect the ")
        model = "dx117" if "DX-117" in prompt else "rx28"
        assert b.ask(f"plug {model}") == f"plugged {model}"
        cmd.send("\n")
    assert cmd.finish(timeout=180) == 0, cmd.err
    assert "robot checked: all 9 servos" in cmd.out
    assert not cmd.out.startswith("simulation:")
    servos = b.state()["servos"]
    assert sorted(sv["id"] for sv in servos) == [1, 2, 3, 4, 5, 6, 21, 22, 23]
    assert {sv["bps"] for sv in servos} == {1_000_000}
    assert [sv["id"] for sv in servos if sv["wheel_mode"]] == [21, 22, 23]


BRIDGE_COMMANDS = [
    ["climb", "--height", "0.1"],
    ["descend", "--height", "0.1"],
    ["servo", "scan"],
    ["servo", "ping"],
    ["servo", "setup", "--robot", "host/helisnake/data/paper_robot.toml"],
]


@pytest.mark.parametrize("argv", BRIDGE_COMMANDS, ids=lambda a: " ".join(a[:2]))
def test_a_bridge_command_without_a_port_is_one_line(monkeypatch, capsys, argv):
    monkeypatch.delenv(PORT_ENV, raising=False)
    assert main(argv) == 1
    out, err = capsys.readouterr()
    assert not out
    assert err.count("\n") == 1 and "give --port" in err and PORT_ENV in err, err


def test_the_port_comes_from_the_environment_and_a_simulator_says_so_first(monkeypatch, capsys):
    monkeypatch.setenv(PORT_ENV, "sim://?factory=1&model=rx28")
    assert main(["servo", "ping"]) == 0
    first, *rest = capsys.readouterr().out.splitlines()
    assert first.startswith("simulation: sim://?factory=1&model=rx28 is a simulated bridge")
    assert "1 virtual servos" in first and "RX-28" in rest[0]
    monkeypatch.setenv(PORT_ENV, "sim://?plant=kinematic")
    assert main(["climb", "--height", "0.005"]) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert first == ("simulation: sim://?plant=kinematic is a simulated bridge, nothing real moves "
                     "(world: kinematic plant, the paper's robot, pole 0.145 m)")


ELF = Path(__file__).resolve().parents[2] / "firmware/build/helisnake.elf"


@pytest.mark.skipif(not ELF.exists(), reason="needs `make firmware`")
def test_ctrl_c_mid_climb_on_simavr_in_real_time(tmp_path):
    """The same on the real firmware paced to the wall clock. Its emulation needs most of a
    core (test_wall_clock_climb.py): on a machine with more runnable processes than cores the
    ACK of the HOLD may come too late to be confirmed, which the line then says."""
    pytest.importorskip("helisnake.sim._simavr")
    summary = tmp_path / "s.json"
    cmd = Command("climb", "--port", "simavr://?speed=realtime", *CLIMB, "--height", "1",
                  "--summary-json", str(summary))
    cmd.read_until(" wrap ", timeout=60)
    cmd.proc.send_signal(signal.SIGINT)
    assert cmd.finish() == 130
    lines = cmd.err.splitlines()
    assert len(lines) == 1 and "stopped by SIGINT (Ctrl-C)" in lines[0], cmd.err
    s = json.loads(summary.read_text())
    assert s["finished"] and s["faults"][0]["kind"] == "interrupted" and s["phases"][-1]["name"] == "hold"
    if os.getloadavg()[0] <= (os.cpu_count() or 1):
        assert s["in_hold"] and "left in hold" in lines[0]


@pytest.mark.skipif(not ELF.exists(), reason="needs `make firmware`")
def test_servo_setup_on_simavr_in_real_time_one_servo_per_prompt(tmp_path):
    """bring-up §3 on the real firmware paced to the wall clock: an empty bus, each prompt
    answered with Enter; the simulated bus gets the factory-fresh servo asked for (as sim://
    plugs one in), and the firmware's passthrough provisions it."""
    pytest.importorskip("helisnake.sim._simavr")
    robot = tmp_path / "robot.toml"
    robot.write_text("links = 3\n")
    cmd = Command("servo", "setup", "--port", "simavr://?speed=realtime&servos=none", "--robot", str(robot),
                  "--ids", "0-3", stdin=True)
    assert cmd.read_until("\n").startswith("simulation: simavr://?speed=realtime&servos=none is a simulated "
                                            "bridge")
    ids = []
    for n in range(1, 10):
        prompt = cmd.read_until("then press Enter ", timeout=60).splitlines()[-1]
        assert prompt.startswith(f"[{n}/9] connect the ")
        ids.append(int(prompt.split("(it becomes id ")[1].split(")")[0]))
        cmd.send("\n")
        done = cmd.read_until("read back\n", timeout=60)
        assert f": id {ids[-1]}, 1000000 bit/s (baud value 1)" in done, done
    assert cmd.finish(timeout=120) == 0, cmd.err
    assert sorted(ids) == [1, 2, 3, 4, 5, 6, 21, 22, 23]
    assert "robot checked: all 9 servos" in cmd.out and "at 1000000 bit/s" in cmd.out


@pytest.mark.skipif(not ELF.exists(), reason="needs `make firmware`")
def test_ctrl_c_during_servo_setup_on_simavr_in_real_time(tmp_path):
    pytest.importorskip("helisnake.sim._simavr")
    robot = tmp_path / "robot.toml"
    robot.write_text("links = 3\n")
    cmd = Command("servo", "setup", "--port", "simavr://?speed=realtime&servos=none", "--robot", str(robot),
                  "--ids", "0-3", stdin=True)
    cmd.read_until("[1/9] connect the ", timeout=60)
    cmd.send("\n")
    cmd.read_until("[2/9] connect the ", timeout=60)  # the first one provisioned, at the next prompt
    cmd.proc.send_signal(signal.SIGINT)
    assert cmd.finish() == 130
    assert cmd.err.count("\n") == 1 and "Traceback" not in cmd.err, cmd.err


# A wrong --host-baud on the device: a link fault, never the servos'. The pty's far end
# garbles bytes as two UARTs at different rates do (sim/pty_bridge.py Line): far off, the
# bridge never hears a frame and stays silent; a little off, frames arrive damaged (the
# line check: bytes per window against the bytes good frames account for).
SERVO_BLAME = ("did not answer", "did not reach", "servo_timeout", "servo_error", "overload", "error 0x")


@pytest.mark.parametrize("host_baud, says", [
    (57600, r"is silent: no IDENTIFY to HELLO .*check power, cable and baud rate \(57600 bit/s\)"),
    (255_300, r"do not decode: \d+ of \d+ outside good frames, so the line's rate is not the bridge's "
              r"\(the host's is 255300 bit/s, the firmware's default 250000: check --host-baud\)"),
    (255_150, r"do not decode: .*check --host-baud"),
])
def test_a_wrong_host_baud_is_a_link_fault_not_the_joints(bridge, tmp_path, host_baud, says):
    import re
    b = bridge()
    summary = tmp_path / "s.json"
    cmd = Command("climb", "--port", b.path, "--host-baud", str(host_baud), "--height", "0.05",
                  "--summary-json", str(summary))
    assert cmd.finish() == 1
    lines = cmd.err.splitlines()
    assert len(lines) == 1 and "link lost during" in lines[0] and re.search(says, lines[0]), cmd.err
    faults = json.loads(summary.read_text())["faults"]
    assert faults and {f["kind"] for f in faults} <= {"link_lost"}, faults
    assert not any(word in cmd.out + cmd.err for word in SERVO_BLAME), cmd.out[-600:]


def test_a_joint_that_does_not_answer_is_still_the_joints(bridge, tmp_path):
    """The other side of the line check: a silent servo sends good frames (answered=False)."""
    b = bridge("silent=5&silent_at=3")
    summary = tmp_path / "s.json"
    cmd = Command("climb", "--port", b.path, "--height", "0.5", "--summary-json", str(summary))
    assert cmd.finish() == 1
    faults = json.loads(summary.read_text())["faults"]
    # mid-climb a fault; on a loaded machine the 3 s may pass before the check, which refuses it
    assert [f["kind"] for f in faults] in (["servo_timeout"], []), faults
    assert "(id 5) did not answer" in (faults[0]["message"] if faults else cmd.out + cmd.err), cmd.err
    assert "do not decode" not in cmd.out + cmd.err and "link lost" not in cmd.out + cmd.err
