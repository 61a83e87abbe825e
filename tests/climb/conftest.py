"""Run the climb command in-process, with only the subcommands this part owns
registered, so these tests do not depend on other parts' CLI modules."""
import json

import pytest

from helisnake.cli import Parser
from helisnake.cli import climb_cmd, report_cmd


def run_cli(*argv: str) -> int:
    p = Parser(prog="helisnake")
    sub = p.add_subparsers(dest="command", required=True)
    climb_cmd.register(sub)
    report_cmd.register(sub)
    args = p.parse_args(list(argv))
    return int(args.func(args))


@pytest.fixture
def climb(tmp_path):
    """climb(url, height, *extra) -> (exit status, summary dict, log path)."""

    def go(url: str, height: float, *extra: str):
        summary, log = tmp_path / "summary.json", tmp_path / "climb.csv"
        rc = run_cli("climb", "--port", url, "--pole-diameter", "0.145", "--pitch", "15",
                     "--speed", "1", "--height", str(height), "--log", str(log),
                     "--summary-json", str(summary), *extra)
        return rc, json.loads(summary.read_text()), log

    return go
