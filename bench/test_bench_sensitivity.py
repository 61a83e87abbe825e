"""The closed-loop grip's sensitivity, run again (issue 16 §5; sim/physics/README.md "Convergence
and sensitivity"): bench/sens-servo-margin.toml, sens-servo-punch.toml and sens-contact-time.toml
on the twin with this code, each world (three poles × two frictions, the planner's grip, a 0.1 m
climb, 3 s watched) at 0.7, 1 and 1.3 times the twin's joint deadband, punch and contact time.

Asserted: every world's outcome at every value is the committed one (bench/calib/sens-*.parquet,
the README's tables, whose targets tests/sweep/test_sensitivity.py asserts: no flip, no slide);
the flips and slides are printed. The fresh results are left in
build/bench/sens-*.parquet: after a change that moves them, commit them in bench/calib/ and paste
`python bench/calib/judge.py X --sensitivity KEY FILE [--baseline MARGIN.parquet]`'s tables into
the README. About 30 cases of 12-30 s on two workers: 6-15 min; the load average is printed.
"""
from __future__ import annotations

import os
import subprocess
from pathlib import Path

from tests.sweep.conftest import VENV_BIN
from tests.sweep.test_sensitivity import SWEEPS, worlds

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "build" / "bench"


def test_the_closed_loop_outcome_does_not_flip_and_is_the_committed_one():
    OUT.mkdir(parents=True, exist_ok=True)
    print(f"\nload average before: {os.getloadavg()[0]:.1f}")
    for name in SWEEPS.values():
        result = OUT / f"{name}.parquet"
        if result.exists():
            result.unlink()
        subprocess.run([str(VENV_BIN / "helisnake"), "sweep", str(REPO / "bench" / f"{name}.toml"),
                        "-o", str(result), "--workers", "2"], check=True, cwd=REPO)
    print(f"load average after: {os.getloadavg()[0]:.1f}")
    for key in SWEEPS:
        fresh = worlds(key, OUT)
        for world, outcomes in sorted(fresh.items()):
            print(f"{key:13s} pole {world[0]:g} m, μ {world[1]:g}: "
                  + ", ".join(f"{v:g} {o}" for v, o in sorted(outcomes.items())))
        flipped = [w for w, o in fresh.items() if len(set(o.values())) > 1]
        slid = [w for w, o in fresh.items() if "slid" in o.values()]
        print(f"{key}: flips in {len(flipped)} of {len(fresh)} worlds {flipped}; slides in {slid}")
        assert fresh == worlds(key), f"{key}: the twin's outcomes are not the committed ones"
