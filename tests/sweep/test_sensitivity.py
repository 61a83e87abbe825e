"""The closed-loop grip's sensitivity to what the twin's grip force rests on (issue 16 §5), as
committed: each of bench/sens-*.toml's results holds one row per case of its spec,
sim/physics/README.md shows their tables, and the targets: no world's outcome flips, and none
slides, when the joints' deadband, their punch or the contacts' softness is 0.7 or 1.3 times the
twin's own (not met: strict expected failures, with the reason).

A change to the squeeze loop, the grip estimator or the twin is not judged here until the sweeps
run again: `make bench-sensitivity` runs them (and checks this same claim on its fresh results);
commit its results as bench/calib/sens-*.parquet and paste bench/calib/judge.py --sensitivity's
tables into sim/physics/README.md.
"""
from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest
from helisnake.cli.sweep import store
from helisnake.cli.sweep.spec import load_spec
from helisnake.sim.world import OPTIONS

REPO = Path(__file__).resolve().parents[2]
CALIB = REPO / "bench" / "calib"
README = REPO / "host" / "helisnake" / "sim" / "physics" / "README.md"
# the varied world option → its spec (bench/NAME.toml) and results (bench/calib/NAME.parquet);
# the punch and contact sweeps take their cases at 1 from the margin sweep's (BASELINE)
SWEEPS = {"servo_margin": "sens-servo-margin", "servo_punch": "sens-servo-punch", "contact_time": "sens-contact-time"}
BASELINE = "servo_margin"


def _judge():
    spec = importlib.util.spec_from_file_location("judge", CALIB / "judge.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def default(key: str) -> float:
    return next(o.default for o in OPTIONS if o.name == key)


def results(key: str, where: Path = CALIB) -> list[dict]:
    return store.read(where / f"{SWEEPS[key]}.parquet")[0]


def worlds(key: str, where: Path = CALIB) -> dict[tuple[float, float], dict[float, str]]:
    """(pole, μ) → the twin's outcome at each value of `key`, the twin's own setting included,
    from the results in `where`."""
    by: dict[tuple[float, float], dict[float, str]] = {}
    rows = results(key, where)
    if key != BASELINE:
        rows = rows + [r | {key: default(key)} for r in results(BASELINE, where)
                       if r[BASELINE] == default(BASELINE)]
    for r in rows:
        by.setdefault((r["pole_diameter"], r["mu"]), {})[r[key]] = r["outcome"]
    return by


@pytest.mark.parametrize("key", SWEEPS)
def test_one_row_per_case_of_each_spec(key):
    cases = load_spec(REPO / "bench" / f"{SWEEPS[key]}.toml").cases()
    rows = results(key)
    assert sorted((c["pole_diameter"], c["mu"], c[key]) for c in cases) == \
        sorted((r["pole_diameter"], r["mu"], r[key]) for r in rows)
    assert len({r["code_version"] for r in rows}) == 1  # one code judged, not a mix of runs


@pytest.mark.parametrize("key", SWEEPS)
def test_the_readme_shows_the_committed_tables(key):
    base = [r for r in results(BASELINE) if r[BASELINE] == default(BASELINE)] if key != BASELINE else None
    assert _judge().sensitivity(results(key), key, default(key), base) in README.read_text(encoding="utf-8"), \
        f"sim/physics/README.md differs from bench/calib/{SWEEPS[key]}.parquet: paste judge.py --sensitivity's table"


# Not met (README "Convergence and sensitivity"): driving winds the coil up; the squeeze loop
# loosens for a wound joint below the grip's need, and the coil slides unseen
SLIDES = ("the squeeze loop loosens the grip below its need for a joint the driving wound up, and the coil "
          "slides with no fault: 0.17 m at μ 0.9 at every setting, the paper's pole at 0.7 times the deadband")


@pytest.mark.parametrize("key", [pytest.param("servo_margin", marks=pytest.mark.xfail(strict=True, reason=SLIDES)),
                                 "servo_punch", "contact_time"])
def test_no_worlds_outcome_flips_at_0_7_and_1_3_times(key):
    by = worlds(key)
    assert len(by) == 6 and all(len(v) == 3 for v in by.values())
    for outcomes in by.values():
        assert sorted(outcomes) == pytest.approx([0.7 * default(key), default(key), 1.3 * default(key)])
    flipped = {w: o for w, o in by.items() if len(set(o.values())) > 1}
    assert not flipped, f"{key}: outcomes flip in {flipped}"


@pytest.mark.parametrize("key", [pytest.param(k, marks=pytest.mark.xfail(strict=True, reason=SLIDES)) for k in SWEEPS])
def test_no_world_slides_at_any_setting(key):
    """Without the height sensor a slide is not seen, so none may happen (sweeps without the
    sensor; a slide is the centre of mass more than 2 cm below its highest, plant)."""
    slid = {w: o for w, o in worlds(key).items() if "slid" in o.values()}
    assert not slid, f"{key}: the twin slid more than 2 cm in {slid}"
