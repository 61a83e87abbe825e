"""Every output file's missing directories are made, by every command, as `plot`, `report`
and `sweep -o` make theirs (cli/outputs.py make_parent); a directory that cannot be made
is one line naming it, and nothing moves."""

from __future__ import annotations

import json

import pytest

from helisnake.cli import main

CLIMB = ["climb", "--port", "sim://", "--height", "0.005"]


@pytest.mark.parametrize("option, name", [("--record", "r.mcap"), ("--log", "l.csv"),
                                          ("--summary-json", "s.json"), ("--capture", "c.txt")])
def test_a_climbs_outputs_go_into_directories_it_makes(tmp_path, capsys, option, name):
    out = tmp_path / "not" / "yet" / name
    assert main([*CLIMB, option, str(out)]) == 0, capsys.readouterr().err
    data = out.read_bytes()
    assert data  # written, not just created
    if name.endswith(".mcap"):
        assert data[:8] == b"\x89MCAP0\r\n"
    if name.endswith(".json"):
        assert json.loads(data)["finished"]


def test_export_makes_its_directory(tmp_path, capsys):
    out = tmp_path / "models" / "robot.urdf"
    assert main(["export", "urdf", "-o", str(out)]) == 0
    assert out.read_text().lstrip().startswith("<?xml") and "<robot" in out.read_text()


@pytest.mark.parametrize("argv", [
    [*CLIMB, "--record", "{d}/x.mcap"],
    [*CLIMB, "--log", "{d}/x.csv"],
    ["export", "urdf", "-o", "{d}/x.urdf"],
    ["plot", "-o", "{d}/x.png"],
])
def test_a_directory_that_cannot_be_made_is_one_line(tmp_path, capsys, argv):
    blocker = tmp_path / "file"
    blocker.write_text("a file where the directory would go")
    d = blocker / "sub"
    code = main([a.format(d=d) for a in argv])
    out, err = capsys.readouterr()
    assert code == 1 and err.count("\n") == 1 and "Traceback" not in err, err
    assert f"cannot make its directory {d}: Not a directory" in err
    assert "climbed" not in out  # refused before any motion
