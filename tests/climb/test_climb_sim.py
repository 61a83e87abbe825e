"""The paper's experiment on sim://, and every fault ending in hold with its reason."""

import pytest

from tests.climb.conftest import run_cli


def phases(summary):
    return [p["name"] for p in summary["phases"]]


def test_full_climb_reproduces_1_m_per_min_slipping_only_by_the_grips_shape(climb, capsys):
    rc, s, log = climb("sim://", 1.0)
    out = capsys.readouterr().out
    assert rc == 0, out
    # the grip analysis' recommended squeeze is applied by default
    assert phases(s) == ["connect", "check", "wrap", "grip", "settle", "climb", "hold"]
    assert s["faults"] == [] and s["in_hold"] and s["reached"]
    # odometry stops at 1 m; the plant, slipping within the spread below, no shorter than that
    assert s["climbed_m"] >= 1.0 * (1 - _grip_radius_spread())
    assert s["mean_climb_speed_m_per_min"] == pytest.approx(1.0, rel=0.02)
    # the kinematic plant holds the commanded grip rigidly: with its ends ramped
    # (model.grip.squeeze_profile) that coil is no helix, its wheels touch at radii 70.5 to
    # 73.4 mm, and one screw cannot roll them all at one wheel speed; slip stays within that
    # spread (a squeeze at every joint, a true helix, slipped only by the 0.29° quantisation)
    assert s["plant"]["max_slip_ratio"] < _grip_radius_spread()
    assert "climb speed measured in the plant" in out


def _grip_radius_spread():
    """(max − min) / min of the wheel contacts' radii of the recommended grip coil, placed on the pole."""
    import math

    import numpy as np

    from helisnake.controller.shape import shape_trajectory
    from helisnake.model.grip import squeeze_profile
    from helisnake.model.kinematics import forward_kinematics
    from helisnake.model.robot import default_robot
    from helisnake.sim.plant import place_on_pole
    robot, r = default_robot(), 0.1275
    grip = shape_trajectory(robot, math.radians(15), 1 / r, 1 / (r - 0.002), 1.0,
                            profile=squeeze_profile(robot.links - 1)).final
    coil = place_on_pole(forward_kinematics(np.eye(3), np.zeros(3), grip, robot.link_length), robot.wheel_offset)
    c = coil.contacts(robot.wheel_offset)
    rho = np.hypot(c[:, 0], c[:, 2])
    return float((rho.max() - rho.min()) / rho.min())


def test_log_and_report(climb, tmp_path):
    rc, s, log = climb("sim://", 0.05)
    assert rc == 0
    png = tmp_path / "r.png"
    assert run_cli("report", str(log), "-o", str(png)) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_grip_and_descend_round_trip(climb):
    rc, s, _ = climb("sim://", 0.05, "--squeeze", "0.002", "--descend")
    assert rc == 0
    assert phases(s) == ["connect", "check", "wrap", "grip", "settle", "climb", "hold", "descend", "hold",
                         "release", "unwrap", "hold"]
    assert s["plant"] is not None and abs(s["final_height_m"]) < 0.01  # the plant's height, back down
    # what was climbed, not the net height ("climbed -0.001 m")
    assert s["climbed_m"] == pytest.approx(0.05, abs=0.01)


@pytest.mark.parametrize("url, kind, words", [
    ("sim://?silent=7&silent_at=6", "servo_timeout", "joint 3 roll (id 7) did not answer"),
    ("sim://?overload=23&overload_at=6", "overload", "wheel 3 (id 23) error 0x20: overload"),
    ("sim://?bridge_silent=6", "link_lost", "link lost during climb"),
])
def test_fault_mid_climb_ends_in_hold_with_the_reason(climb, url, kind, words):
    rc, s, _ = climb(url, 0.5)
    assert rc == 1
    assert s["faults"][0]["kind"] == kind
    assert words in s["faults"][0]["message"]
    assert phases(s)[-1] == "hold"
    assert not s["reached"]
    assert 0.0 < s["climbed_m"] < 0.5
    if kind != "link_lost":
        assert s["in_hold"]


def test_host_silent_trips_the_firmware_failsafe(monkeypatch, climb):
    """The host stalls (no frame for longer than the watchdog) mid-climb: the bridge
    stops the wheels on its own and the host reports the failsafe."""
    from helisnake.controller import climber as mod

    real = mod.Climber._cycle
    stalled = []

    def stalling(self, period, send=True):
        if self._phase == "climb" and self.odometry > 0.02 and not stalled:
            stalled.append(True)
            self.link.clock.sleep(0.6)  # silent: no poll, no heartbeat
        return real(self, period, send)

    monkeypatch.setattr(mod.Climber, "_cycle", stalling)
    rc, s, _ = climb("sim://", 0.5)
    assert rc == 1
    assert s["faults"][0]["kind"] == "failsafe"
    assert s["in_hold"]
    assert s["climbed_m"] < 0.1


def test_wheel_in_joint_mode_fails_the_check_and_offers_the_fix(climb, monkeypatch):
    from helisnake.sim import inprocess

    real = inprocess.InProcessBoard.__init__

    def init(self, *a, **kw):
        real(self, *a, **kw)
        self.bus.servo(24)._put(8, 1023)  # CCW limit back: joint mode

    monkeypatch.setattr(inprocess.InProcessBoard, "__init__", init)
    from helisnake.controller.climber import CheckFailed
    with pytest.raises(CheckFailed, match=r"wheel 4 \(id 24\) is in joint mode .*helisnake servo wheel-mode --port sim:// --id 24"):
        climb("sim://", 0.1)


def test_bad_arguments_are_refused():
    from helisnake.errors import ConfigError
    with pytest.raises(ConfigError, match="--speed -1 m/min must be > 0"):
        run_cli("climb", "--speed", "-1", "--height", "1")
    with pytest.raises(ConfigError, match="--height 0 m must be > 0"):
        run_cli("climb", "--height", "0")


@pytest.mark.parametrize("deg_per_s", [30.0, 90.0])
def test_wrap_speed_reaches_the_joint_servos(climb, monkeypatch, deg_per_s):
    """--wrap-speed is the Moving Speed the DX-117s hold (the bus carried the bridge's
    default, 100, whatever the option said)."""
    import math

    from helisnake.model.robot import default_robot
    from helisnake.servo.mapping import joint_speed_command
    from helisnake.sim import port as sim_port

    ports = []
    real = sim_port.simulated
    monkeypatch.setattr(sim_port, "simulated", lambda port: ports.append(port) or real(port))
    rc, s, _ = climb("sim://?configured=1", 0.01, "--wrap-speed", str(deg_per_s))
    assert rc == 0
    want = joint_speed_command(default_robot(), math.radians(deg_per_s))
    assert want != 100
    assert {ports[0].bus.servo(i).get(32) for i in range(1, 19)} == {want}


@pytest.mark.parametrize("url", ["sim://?factory=1", "sim://?servos=none",
                                 "simavr://?servos=factory&speed=fast", "simavr://?servos=none&speed=fast"])
def test_climb_on_a_bus_without_the_robot_gives_the_check_message(capsys, tmp_path, url):
    """It was a KeyError from the plant looking for servo 1 or 2."""
    import json

    from helisnake.cli import main

    if url.startswith("simavr"):
        pytest.importorskip("helisnake.sim._simavr")
    summary = tmp_path / "s.json"
    assert main(["climb", "--port", url, "--height", "0.1", "--summary-json", str(summary)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("helisnake: error: check failed:") and "Traceback" not in err
    assert "wheel 7 (id 27) did not answer" in err
    s = json.loads(summary.read_text())
    assert [p["name"] for p in s["phases"]] == ["connect", "check"] and not s["reached"]


@pytest.mark.parametrize("argv, says", [
    (["--pole-diameter", "10"], "the coil makes 0.0404 turns of the pole"),
    (["--pole-diameter", "0.145", "--pitch", "89.9"], "the coil makes 0.0029 turns"),
    (["--speed", "100"], "--speed 100 m/min: wheel servo 21: speed 1229.9 rpm"),
    (["--pole-diameter", "0.145", "--squeeze", "0.05"], "--squeeze 0.05 m (grip on a helix radius of 0.0775 m): link too long"),
    (["--pole-diameter", "0.145", "--squeeze", "0.02"], "--squeeze 0.02 m (grip on a helix radius of 0.1075 m): wheel offset 0.035 m: "
                            "the link body"),
    (["--wrap-speed", "-5"], "--wrap-speed -5 °/s must be >= 0.666 °/s (one Moving Speed unit) and <= 510 °/s"),
    (["--host-baud", "0"], "--host-baud 0 bit/s must be > 0"),
])
def test_a_climb_the_robot_cannot_follow_is_refused_before_any_motion(monkeypatch, capsys, argv, says):
    """`climb --speed 100` wrapped for 2.7 s before a ServoRangeError; `--pole-diameter 10`
    'succeeded' with a coil of 0.04 turns. Now: one line, and the port is never opened."""
    from helisnake.cli import main
    from helisnake.link import client

    opened = []
    monkeypatch.setattr(client.BridgeClient, "open", classmethod(lambda *a, **k: opened.append(1)))
    assert main(["climb", "--height", "0.1", *argv]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and says in err and "Error" not in err.replace("error:", ""), err
    assert not opened


def test_the_climber_itself_refuses_a_coil_under_one_turn():
    import math

    from helisnake.controller.climber import Climber, ClimbPlan
    from helisnake.errors import GeometryError
    from helisnake.model.robot import default_robot

    with pytest.raises(GeometryError, match="turns of the pole"):
        Climber(None, default_robot(), ClimbPlan(10.0, math.radians(15), 1 / 60, 0.3))


def test_odometry_keeps_up_with_the_plant(climb):
    """Round-robin telemetry reached the wheels 0.18 s after the climb began, and left
    their last climbing speeds in the mean for the first 0.1 s of hold: odometry lagged
    the plant and the climb overshot (0.305 m for 0.3 m). The rest was the held coil's
    pitch: goals in whole servo units make it 15.10°, not 15°, 0.66% more climb per turn."""
    import csv

    from helisnake.controller.climber import ClimbPlan

    rc, s, log = climb("sim://", 0.3)
    assert rc == 0
    rows = list(csv.DictReader(log.open()))
    climb_rows = [r for r in rows if r["phase"] == "climb"]
    hold_rows = [r for r in rows if r["phase"] == "hold"]
    # measured from the first cycle: the wheels ramp in over ClimbPlan.wheel_ramp, and
    # odometry counts them at their command there, not at a stale 0
    t0 = float(climb_rows[0]["t_s"])
    ramp = [r for r in climb_rows if float(r["t_s"]) < t0 + ClimbPlan.wheel_ramp]
    unit = 0.111 * 2 * 3.141592653589793 / 60  # rad/s, one Moving Speed unit
    assert all(abs(float(r["wheel_meas_rad_s"]) - float(r["wheel_cmd_rad_s"])) <= unit for r in ramp)
    assert float(ramp[-1]["wheel_meas_rad_s"]) > 1.2 > float(ramp[len(ramp) // 2]["wheel_meas_rad_s"]) > 0.4
    assert {float(r["wheel_meas_rad_s"]) for r in hold_rows} == {0.0}
    lag = max(abs(float(r["height_m"]) - float(r["odometry_m"])) for r in climb_rows)
    assert lag < 0.0003
    assert s["plant"] is not None and s["final_height_m"] == pytest.approx(0.3, abs=0.0005)


def test_a_robot_larger_than_the_bridges_servo_table_is_refused(tmp_path, capsys):
    from helisnake.cli import main

    robot = tmp_path / "nine.toml"
    robot.write_text("links = 9\n")
    assert main(["climb", "--robot", str(robot), "--height", "0.1", "--pole-diameter", "0.3"]) == 1
    err = capsys.readouterr().err
    assert "9 links need 24 joint and 9 wheel servos; the bridge drives at most 18 and 7" in err
