"""`helisnake climb` with the grip analysis and the monitor: refused before motion, or held with the reason."""

import json
from importlib import resources

from helisnake.cli import main


def test_refused_before_anything_moves(tmp_path, capsys):
    summary = tmp_path / "s.json"
    rc = main(["climb", "--height", "0.1", "--pole-diameter", "0.145", "--mu", "0.05", "--summary-json", str(summary)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1 and len(err) == 1
    # W / (0.75 μ) = 3.01 kg · 9.81 m/s² / (0.75 · 0.05) = 787 N
    assert err[0].startswith("helisnake: error: friction 0.05 cannot hold 3.0 kg at 15°: the coil must "
                             "press 787 N, it can press at most ")
    assert not summary.exists()  # the port was never opened
    assert main(["climb", "--height", "0.1", "--pole-diameter", "0.145", "--squeeze", "0"]) == 1
    assert "it presses 0 N (squeeze 0 mm" in capsys.readouterr().err


def test_wrong_wheel_sign_in_the_robot_file(tmp_path, capsys):
    """The world is the paper's robot; the robot file given to climb has every wheel's sign inverted."""
    text = resources.files("helisnake").joinpath("data/paper_robot.toml").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("[[wheels]]\nid = ", "[[wheels]]\nsign = -1\nid = "))
    summary = tmp_path / "s.json"
    rc = main(["climb", "--port", "sim://", "--robot", str(bad), "--height", "0.5",
               "--summary-json", str(summary)])
    out = capsys.readouterr().out
    s = json.loads(summary.read_text())
    assert rc == 1 and s["in_hold"] and not s["reached"]
    assert s["faults"][0]["kind"] == "wheel_sign"
    assert "its sign in the robot file (-1) is likely wrong" in out
    settle = next(p for p in s["phases"] if p["name"] == "settle")
    assert settle["end_s"] - settle["start_s"] <= 3.0  # held before the wheels turned
    assert s["phases"][-1]["name"] == "hold"
