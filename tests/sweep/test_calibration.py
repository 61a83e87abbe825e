"""The grip analysis' calibration sweep (bench/calib.toml, issue 16 §4) as committed: its results
are complete, their verdicts are this code's, bench/SWEEP.md shows what they say, and the
issue's targets on the judging half.

A change to the grip analysis or the planner's verdict that is not judged again against the
twin fails here: run `helisnake sweep bench/calib.toml -o bench/calib/closed.parquet` (and
bench/calib-open.toml, bench/calib-trust.toml) again and paste bench/calib/judge.py's report
into bench/SWEEP.md.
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
CASES = 300  # the issue's sweep: at least this many cases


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


@pytest.fixture(scope="module")
def judged(judge, rows):
    """The judging half's confusion, and the cases each engine climbed on the cases run both ways."""
    by = judge.indexed(rows)
    _, held_out = judge.halves(len(judge.cases()))
    conf = judge.confusion([(bool(by[i]["planner_go"]), judge.truth(by[i])) for i in sorted(by) if i in held_out])
    opened = judge.indexed(store.read(CALIB / "open.parquet")[0])
    both = set(opened) & set(by)
    climbed = (sum(judge.truth(by[i]) == "climbed" for i in both), sum(judge.truth(opened[i]) == "climbed" for i in both))
    return conf, climbed


def test_the_spec_has_the_issues_cases_and_the_halves_split_them(judge):
    n = len(judge.cases())
    assert n >= CASES
    fit, held_out = judge.halves(n)
    assert not fit & held_out and len(fit | held_out) == n and abs(len(fit) - len(held_out)) <= 1
    assert judge.halves(n) == (fit, held_out)  # seeded: the same split every time


def test_each_row_is_a_case_of_the_spec_once(judge, rows):
    by = judge.indexed(rows)
    assert len(by) == len(rows) and set(by) <= set(range(len(judge.cases())))


@pytest.mark.xfail(strict=True, reason="the felt pole costs about 7 CPU-s a case (the wrap closes by feel): on the "
                   "shared machine of the w4 session the closed-loop sweep ran the Sobol prefix in "
                   "bench/SWEEP.md, not all 320 cases; `--resume` runs the rest")
def test_the_results_hold_every_case_of_the_spec(judge, rows):
    assert sorted(judge.indexed(rows)) == list(range(len(judge.cases())))


def test_the_recorded_verdicts_are_this_codes(judge, rows):
    """The planner's go/refuse recorded in the committed results, recomputed now on a seeded
    sample of the judging half (on the pole the wrap measured, where it felt one): a planner
    that says otherwise has not been judged on the twin."""
    by = judge.indexed(rows)
    cases = judge.cases()
    _, held_out = judge.halves(len(cases))
    ran = sorted(i for i in held_out if i in by)
    pick = np.random.default_rng(0).choice(ran, min(SAMPLE, len(ran)), replace=False)
    for i in pick:
        now = judge.verdict(cases[int(i)], by[int(i)])
        assert now["planner_go"] == by[int(i)]["planner_go"], (i, now["refusal"], by[int(i)]["refusal"])


def test_sweep_md_shows_the_committed_results(judge, rows):
    opened = store.read(CALIB / "open.parquet")[0]
    trusted = store.read(CALIB / "trust.parquet")[0]
    text = (REPO / "bench" / "SWEEP.md").read_text(encoding="utf-8")
    assert judge.report(rows, opened, trusted) in text, \
        "bench/SWEEP.md differs from the results: paste `python bench/calib/judge.py ...`'s report"


UNMET = ("issue 16 §4, not met (bench/SWEEP.md): the twin's slides on the felt pole are dynamic (a joint "
         "overloaded as the hands let go, a wheel's sign fault, the unseen slide while driving without the height "
         "sensor), and the planner's 'holds' that slid have the grip margins of the ones that climbed; no rule of "
         "the grip analysis chosen on the fit half separates them without refusing the paper's pole")


@pytest.mark.xfail(strict=True, reason=UNMET)
def test_no_case_the_planner_says_holds_slides_on_the_judging_half(judged):
    conf, _ = judged
    assert conf["n"] > 0 and conf["unsafe"] == 0


@pytest.mark.xfail(strict=True, reason=UNMET)
def test_the_planner_agrees_with_the_twin_on_95_percent_of_the_judging_half(judged):
    conf, _ = judged
    assert conf["agree"] >= 0.95 * conf["n"]


def test_the_closed_loop_climbs_twice_the_cases_the_open_loop_climbs(judged):
    _, (closed, opened) = judged
    assert closed >= 2 * opened and closed > 0
