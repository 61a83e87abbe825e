"""The grip analysis' calibration sweep (bench/calib.toml, issue 16 §4) as committed: its results
are complete, their verdicts are this code's, and bench/SWEEP.md shows what they say.

A change to the grip analysis or the planner's verdict that is not judged again against the
twin fails here: run `helisnake sweep bench/calib.toml -o bench/calib/closed.parquet` (and
bench/calib-open.toml) again and paste bench/calib/judge.py's report into bench/SWEEP.md.
"""
from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest
from helisnake.cli.sweep import store

REPO = Path(__file__).resolve().parents[2]
CALIB = REPO / "bench" / "calib"
SAMPLE = 16  # judging-half cases whose verdict is recomputed (a quarter of a second each)


def _judge():
    spec = importlib.util.spec_from_file_location("judge", CALIB / "judge.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def judge():
    return _judge()


@pytest.fixture(scope="module")
def rows():
    return store.read(CALIB / "closed.parquet")[0]


def test_one_row_per_case_of_the_spec_and_the_halves_split_them(judge, rows):
    n = len(judge.cases())
    assert n >= 300 and len(rows) == n
    assert sorted(judge.indexed(rows)) == list(range(n))
    fit, held_out = judge.halves(n)
    assert not fit & held_out and len(fit | held_out) == n and abs(len(fit) - len(held_out)) <= 1
    assert judge.halves(n) == (fit, held_out)  # seeded: the same split every time


def test_the_recorded_verdicts_are_this_codes(judge, rows):
    """The planner's go/refuse recorded in the committed results, recomputed now on a seeded
    sample of the judging half: a planner that says otherwise has not been judged on the twin."""
    by = judge.indexed(rows)
    cases = judge.cases()
    _, held_out = judge.halves(len(cases))
    pick = np.random.default_rng(0).choice(sorted(held_out), SAMPLE, replace=False)
    for i in pick:
        now = judge.verdict(cases[int(i)])
        assert now["planner_go"] == by[int(i)]["planner_go"], (i, now["refusal"], by[int(i)]["refusal"])


def test_sweep_md_shows_the_committed_results(judge, rows):
    opened = store.read(CALIB / "open.parquet")[0]
    text = (REPO / "bench" / "SWEEP.md").read_text(encoding="utf-8")
    assert judge.report(rows, opened) in text, \
        "bench/SWEEP.md differs from the results: paste `python bench/calib/judge.py ...`'s report"
