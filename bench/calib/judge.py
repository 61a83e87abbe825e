"""Judge the grip analysis against a calibration sweep (bench/calib.toml): the seeded split
into a fit half and a judging half, the planner's verdict on each case, and both confusion
matrices, as bench/SWEEP.md shows them.

    python bench/calib/judge.py RESULTS.parquet [--open OPEN.parquet] [--trust TRUST.parquet] [--rules]

The verdicts are those the sweep recorded (`planner_go`); `verdict` recomputes one with the
code as it stands, as the sweep's case does: up front on the told diameter, and with the pole
felt (`--given-pole feel`) on the diameter the wrap measured (tests/sweep/test_calibration.py
checks that the committed results are this code's). `--rules` also judges candidate verdict
rules on the same twin outcomes: a rule changes what the planner says, not what the twin does.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
SPEC = ROOT / "bench" / "calib.toml"
SPLIT_SEED = 16  # the split's own seed (numpy default_rng): which cases fit, which judge
KEYS = ("pole_diameter", "mu", "mass", "taper", "diameter_error_share", "pitch")
TWIN = ("climbed", "refused", "held", "slid")
SLIDE_LIMIT = 0.02  # m: the spec's; "slid" is a fall of the centre of mass beyond it


def cases() -> list[dict[str, Any]]:
    from helisnake.cli.sweep.spec import load_spec

    return load_spec(SPEC).cases()


def halves(n: int, seed: int = SPLIT_SEED) -> tuple[set[int], set[int]]:
    """The case indices (the sampler's order) of the fit half and the judging half."""
    order = np.random.default_rng(seed).permutation(n)
    return set(order[: n // 2].tolist()), set(order[n // 2:].tolist())


def _ident(row: dict[str, Any]) -> tuple[float, ...]:
    return tuple(round(float(row[k]), 6) for k in KEYS)


def indexed(rows: list[dict[str, Any]]) -> dict[int, dict[str, Any]]:
    """Each row under its case's index in the sampler's order."""
    where = {_ident(c): i for i, c in enumerate(cases())}
    return {where[_ident(r)]: r for r in rows}


def verdict(case: dict[str, Any], row: dict[str, Any] | None = None) -> dict[str, Any]:
    """The planner's verdict on a case, as the sweep's case computes it (the code as it stands):
    up front on the told diameter; a pole felt (`row`: what the climb measured), then on the
    diameter the wrap measured too."""
    from helisnake.cli.sweep.case import _planner, felt_verdict

    with tempfile.TemporaryDirectory() as tmp:
        f = Path(tmp) / "robot.toml"
        f.write_text(case["robot_toml"], encoding="utf-8")
        out = _planner(case, str(f))
        if case.get("given_pole") == "feel" and row is not None and out["planner_go"] \
                and row["twin_outcome"] != "not run":
            out |= felt_verdict(case, str(f), row)
        return out


def truth(row: dict[str, Any]) -> str:
    """The twin's verdict: climbed, held (safely), slid (or fell); a refused case is what the
    twin did with the refusal ignored (probe_refused)."""
    return row["twin_outcome"]


def confusion(pairs: list[tuple[bool, str]]) -> dict[str, Any]:
    """Planner go/refuse against the twin's outcome; agreement: go where the twin climbed,
    refuse where it did not; unsafe: go where it slid."""
    c = Counter(pairs)
    judged = [(g, t) for g, t in pairs if t in ("climbed", "held", "slid")]
    agree = sum(1 for g, t in judged if g == (t == "climbed"))
    return {"table": c, "n": len(judged), "agree": agree,
            "unsafe": sum(1 for g, t in judged if g and t == "slid"),
            "go": sum(1 for g, _ in judged if g), "climbed": sum(1 for _, t in judged if t == "climbed")}


def markdown(title: str, conf: dict[str, Any]) -> str:
    c = conf["table"]
    cols = ("climbed", "held", "slid", "not run")
    lines = [f"**{title}** ({conf['n']} cases judged)", "",
             "| planner | twin climbed | held safely (fault, hold, < 2 cm) | slid or fell (> 2 cm) | not run |",
             "|---|---:|---:|---:|---:|"]
    for go, label in ((True, "holds (go)"), (False, "refuses")):
        lines.append(f"| {label} | " + " | ".join(str(c.get((go, t), 0)) for t in cols) + " |")
    n = conf["n"]
    lines += ["", (f"Agreement {conf['agree']} of {n} ({100.0 * conf['agree'] / max(n, 1):.1f} %); "
              f"unsafe (holds, slid > 2 cm) {conf['unsafe']}.")]
    return "\n".join(lines)


def placed_diameter(row: dict[str, Any]) -> float:
    """m: the world's pole where the robot is put on it (the diameter a user should tell)."""
    from helisnake.sim.physics.twin import PLACE_HEIGHT

    return float(row["pole_diameter"] + row["taper"] * PLACE_HEIGHT)


def judged_diameter(case: dict[str, Any], row: dict[str, Any]) -> float:
    """m: the diameter the planner's last verdict is on: the felt one when the pole was felt."""
    from helisnake.cli.sweep.spec import told_diameter

    felt = row.get("measured_pole_m", math.nan)
    return float(felt) if case.get("given_pole") == "feel" and math.isfinite(felt) else told_diameter(case)


def grip_plan(case: dict[str, Any], diameter: float) -> Any:
    """The planner's Plan and GripPlan for the case's climb on a pole of `diameter` (m), as `climb` makes them."""
    from helisnake.cli import build_parser
    from helisnake.cli.plan_cmd import grip_from_args
    from helisnake.cli.sweep.case import climb_argv
    from helisnake.model.robot import load_robot
    from helisnake.planner import plan

    with tempfile.TemporaryDirectory() as tmp:
        f = Path(tmp) / "robot.toml"
        f.write_text(case["robot_toml"], encoding="utf-8")
        args = build_parser().parse_args(climb_argv(case, "sim://", str(f), diameter))
        p = plan(load_robot(str(f)), math.radians(args.pitch), pole_diameter=args.pole_diameter)
        return p, grip_from_args(args, p)


BANDS = ((-0.10, -0.03), (-0.03, -0.01), (-0.01, 0.01), (0.01, 0.03), (0.03, 0.10))


def _in_band(r: dict[str, Any], lo: float, hi: float) -> bool:
    e = r["diameter_error_share"]
    return lo <= e < hi or (hi == BANDS[-1][1] and e == hi)


def by_error(rows: list[dict[str, Any]], title: str) -> str:
    """The twin's outcome (and the planner's "holds" that slid) by the error in the diameter told."""
    lines = [f"**{title}** (share of the diameter; {len(rows)} cases)", "",
             "| diameter error | cases | climbed | held safely | slid or fell | planner holds, slid |",
             "|---|---:|---:|---:|---:|---:|"]
    for lo, hi in BANDS:
        band = [r for r in rows if _in_band(r, lo, hi)]
        c = Counter(truth(r) for r in band)
        unsafe = sum(1 for r in band if r["planner_go"] and truth(r) == "slid")
        lines.append(f"| {lo:+.0%} … {hi:+.0%} | {len(band)} | {c['climbed']} | {c['held']} | {c['slid']} | {unsafe} |")
    return "\n".join(lines)


def felt_error(rows: list[dict[str, Any]]) -> str:
    """The pole the wrap measured (est) against the world's where the robot is put (plant)."""
    err = np.array([r["measured_pole_m"] / placed_diameter(r) - 1.0 for r in rows
                    if math.isfinite(r.get("measured_pole_m", math.nan))])
    if not err.size:
        return ""
    a = np.abs(err)
    return (f"The pole measured by the wrap (est) against the world's where the robot is put (plant), "
            f"{err.size} cases: median |error| {100 * np.median(a):.1f} %, 90th percentile "
            f"{100 * np.quantile(a, 0.9):.1f} %, at most {100 * a.max():.1f} % "
            f"({100 * err.min():+.1f} … {100 * err.max():+.1f} %).")


def report(rows: list[dict[str, Any]], open_rows: list[dict[str, Any]] | None,
           trust_rows: list[dict[str, Any]] | None = None) -> str:
    """bench/SWEEP.md's calibration section: both halves' confusion, the outcome by diameter
    error (felt, and trusted), the felt pole's error, closed against open loop, the cost."""
    by = indexed(rows)
    all_cases = cases()
    fit, _ = halves(len(all_cases))
    out = []
    pairs: dict[str, list[tuple[bool, str]]] = {"fit": [], "judge": []}
    for i, row in sorted(by.items()):
        pairs["fit" if i in fit else "judge"].append((bool(row["planner_go"]), truth(row)))
    for name, title in (("fit", "Fit half"), ("judge", "Judging half")):
        out.append(markdown(title, confusion(pairs[name])))
    out.append(by_error(rows, "The twin's outcome by the error in the diameter told, the pole felt"))
    felt = felt_error(rows)
    if felt:
        out.append(felt)
    if trust_rows is not None:
        out.append(by_error(trust_rows, "The same cases trusting the told diameter (bench/calib-trust.toml)"))
    if open_rows is not None:  # on the cases run both ways (an open-loop sweep may be partial)
        ob = indexed(open_rows)
        both = sorted(set(ob) & set(by))
        closed = sum(1 for i in both if truth(by[i]) == "climbed")
        opened = sum(1 for i in both if truth(ob[i]) == "climbed")
        c_out = Counter(truth(ob[i]) for i in both)
        out.append(f"Climbed on the twin (the recommended grip, refusal ignored), on the {len(both)} cases run "
                   f"both ways: closed loop {closed}, open loop {opened}"
                   + (f" ({closed / opened:.2f}×)" if opened else "")
                   + f". Open loop, the others: held {c_out['held']}, slid or fell {c_out['slid']}.")
    cpu = sorted(r["cpu_s"] for r in rows)
    out.append(f"Cost: {len(rows)} cases, CPU per case median {cpu[len(cpu) // 2]:.2f} s (max {cpu[-1]:.2f} s), "
               f"{sum(cpu) / 3600:.2f} CPU-hours in all.")
    return "\n\n".join(out) + "\n"


# Candidate verdict rules: the recorded verdict, and the joints' torque margin against stall at the
# squeeze loop's target force (model/regulated_grip.py: what the loop holds) at least S, and the most the coil presses within stall at least X times the need
# W / (μ · use). (S, X) is chosen on the fit half alone: the fewest unsafe, then the best
# agreement, then the loosest; the judging half only judges it.
RULE_STALL = (1.0, 1.1, 1.2, 1.3, 1.4, 1.5, 1.6, 1.8, 2.0)
RULE_FORCE = (1.0, 1.25, 1.5, 2.0, 2.5, 3.0, 4.0)


def features(case: dict[str, Any], row: dict[str, Any]) -> tuple[bool, float, float]:
    """(the recorded verdict, the joints' torque margin against stall at the squeeze loop's target
    force, the most the coil presses within stall over the need) on the diameter the verdict is on."""
    from helisnake.model.regulated_grip import regulated

    p, g = grip_plan(case, judged_diameter(case, row))
    held = regulated(p.robot, p.helix.radius, g.strained)
    return bool(row["planner_go"]), float(held.joint_stall_margin), float(g.normal_max / g.analysis.normal_required)


def rule_go(f: tuple[bool, float, float], stall: float, force: float) -> bool:
    return f[0] and f[1] >= stall and f[2] >= force


def derive(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The rule chosen on the fit half, and every candidate's confusion on both halves."""
    by = indexed(rows)
    fit, judge = halves(len(cases()))
    all_cases = cases()
    feat = {i: features(all_cases[i], by[i]) for i in by}
    table = {}
    for st in RULE_STALL:
        for fo in RULE_FORCE:
            table[(st, fo)] = {name: confusion([(rule_go(feat[i], st, fo), truth(by[i])) for i in sorted(by) if i in part])
                               for name, part in (("fit", fit), ("judge", judge))}
    best = min(table, key=lambda k: (table[k]["fit"]["unsafe"], -table[k]["fit"]["agree"], k[0], k[1]))
    return {"table": table, "best": best, "features": feat}


def rules_table(rows: list[dict[str, Any]]) -> str:
    """The candidate rules on the fit half, the one chosen there, and both its confusion matrices."""
    d = derive(rows)
    table, (st, fo) = d["table"], d["best"]

    def pct(c: dict[str, Any]) -> str:
        return f"{100 * c['agree'] / max(c['n'], 1):.1f} %"

    lines = [("**Candidate verdicts** (the recorded verdict, and the joints' torque margin against stall at "
              "the squeeze loop's target force ≥ S, and the most the coil presses within stall ≥ X times the "
              "need; chosen on the fit half: the fewest unsafe, then the best agreement, then the loosest)"), "",
             "| S | X | fit: agreement | fit: unsafe | fit: go |",
             "|---:|---:|---:|---:|---:|"]
    for (s_, x), c in table.items():
        if x == RULE_FORCE[0] or s_ == RULE_STALL[0] or (s_, x) == (st, fo):
            f = c["fit"]
            lines.append(f"| {s_:g} | {x:g} | {pct(f)} | {f['unsafe']} | {f['go']} |")
    chosen = table[(st, fo)]
    lines += ["", f"Chosen on the fit half: S = {st:g}, X = {fo:g}.", "",
              markdown("Fit half, the chosen rule", chosen["fit"]), "",
              markdown("Judging half, the chosen rule", chosen["judge"])]
    return "\n".join(lines) + "\n"


def convergence(coarse: list[dict[str, Any]], fine: list[dict[str, Any]]) -> str:
    """The same cases at the chosen step and at half of it: verdicts identical, climb speeds."""
    a, b = indexed(coarse), indexed(fine)
    both = sorted(set(a) & set(b))
    same = [i for i in both if truth(a[i]) == truth(b[i])]
    lines = [(f"Verdicts identical at the step and at half of it: {len(same)} of {len(both)} "
             f"({100.0 * len(same) / max(len(both), 1):.1f} %).")]
    flips = [f"{i}: {truth(a[i])} → {truth(b[i])}" for i in both if i not in same]
    if flips:
        lines.append("Flipped (case: chosen step → half): " + "; ".join(flips) + ".")
    speeds = [(i, a[i]["plant_speed_m_s"], b[i]["plant_speed_m_s"]) for i in both
              if truth(a[i]) == truth(b[i]) == "climbed"]
    if speeds:
        dev = [100.0 * (y / x - 1.0) for _, x, y in speeds]
        lines.append(f"Climb speed (plant) of the {len(speeds)} cases climbed at both: half step against "
                     f"the chosen one " + ", ".join(f"{d:+.1f} %" for d in dev) + ".")
    return "\n".join(lines) + "\n"


def sensitivity(rows: list[dict[str, Any]], key: str, default: float,
                baseline: list[dict[str, Any]] | None = None) -> str:
    """Each world's outcome as `key` varies: the same in each, or the flips. `baseline`: the
    same worlds with the twin's own settings, as `key` = `default`."""
    worlds: dict[tuple[float, float], dict[float, dict[str, Any]]] = {}
    for r in rows:
        worlds.setdefault((r["pole_diameter"], r["mu"]), {})[r[key]] = r
    for r in baseline or []:
        if (r["pole_diameter"], r["mu"]) in worlds:
            worlds[(r["pole_diameter"], r["mu"])][default] = r
    lines = ["| pole (m) | μ | " + " | ".join(f"{key} {v:g}" for v in sorted(next(iter(worlds.values())))) + " |",
             "|---:|---:|" + "---|" * len(next(iter(worlds.values())))]
    flips = 0
    for (d, mu), by in sorted(worlds.items()):
        cells = [f"{r['outcome']} ({r['plant_speed_m_s'] * 60:.3f} m/min)" if r["outcome"] == "climbed"
                 else r["outcome"] for _, r in sorted(by.items())]
        flips += len({r["outcome"] for r in by.values()}) > 1
        lines.append(f"| {d:g} | {mu:g} | " + " | ".join(cells) + " |")
    lines.append(f"\nOutcome flipped in {flips} of {len(worlds)} worlds.")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    from helisnake.cli.sweep import store

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("results")
    ap.add_argument("--open", help="the same sweep open loop (bench/calib-open.toml)")
    ap.add_argument("--trust", help="the same sweep trusting the told diameter (bench/calib-trust.toml)")
    ap.add_argument("--rules", action="store_true", help="also the candidate verdict rules (recomputes the plans)")
    ap.add_argument("--half-step", metavar="FINE.parquet", help="the same cases at half the step (bench/calib-step.toml)")
    ap.add_argument("--sensitivity", nargs=2, metavar=("KEY", "SENS.parquet"), help="a sensitivity sweep's table")
    ap.add_argument("--baseline", metavar="SENS.parquet", help="its worlds at the twin's own settings (servo_margin 1)")
    a = ap.parse_args(argv)
    rows, _ = store.read(a.results)
    if a.sensitivity:
        from helisnake.sim.world import OPTIONS

        key = a.sensitivity[0]
        default = next(o.default for o in OPTIONS if o.name == key)
        base = [r for r in store.read(a.baseline)[0] if r["servo_margin"] == 1.0] if a.baseline else None
        print(sensitivity(store.read(a.sensitivity[1])[0], key, default, base), end="")
        return 0
    if a.half_step:
        print(convergence(rows, store.read(a.half_step)[0]), end="")
        return 0
    print(report(rows, store.read(a.open)[0] if a.open else None,
                 store.read(a.trust)[0] if a.trust else None), end="")
    if a.rules:
        print("\n" + rules_table(rows), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
