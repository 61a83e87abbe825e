"""`helisnake sweep report`: the answers a sweep's rows hold, as pictures and a summary.

- envelope-X-Y.png: the twin's outcome at each case over two swept parameters (one panel
  per value of the others, when few), the planner's boundary (go | refuse) drawn over it;
- confusion.png: the planner's verdict against the twin's outcome;
- SUMMARY.md: counts, the confusion matrix, the unsafe disagreements (the planner said go,
  the twin slid or fell), the cost per case.
"""

from __future__ import annotations

import itertools
import math
import statistics
from collections import Counter
from pathlib import Path
from typing import Any

from helisnake.cli.sweep.store import read
from helisnake.errors import ConfigError

TWIN = ("climbed", "held", "slid", "not run")  # the twin's outcomes, the columns of the confusion
COLOURS = {"climbed": "#2ca02c", "held": "#1f77b4", "slid": "#d62728", "not run": "#b0b0b0"}
LABELS = {"climbed": "climbed", "held": "held safely (fault, hold)", "slid": "slid or fell",
          "not run": "not run (no plan)"}
# a swept column's axis label, in the spec's units
AXES = {
    "pole_diameter": "pole diameter at the floor (m)", "mu": "wheel-on-pole friction μ",
    "taper": "taper (m of diameter per m)", "mass": "mass (× the robot's)",
    "diameter_error": "error in the diameter told (m)",
    "diameter_error_share": "error in the diameter told (share)", "pitch": "helix pitch (°)",
    "speed": "climb speed (m/min)", "height": "climb height (m)", "squeeze": "squeeze (m)",
    "wrap_speed": "wrap speed (°/s)", "rate": "control rate (Hz)", "max_load": "max load (% of stall)",
    "compliance_slope": "compliance slope", "links": "links", "link_length": "link length (m)",
    "wheel_radius": "wheel radius (m)",
}
MAX_PANELS = 6


def write_report(results: str | Path, out: str | Path) -> list[str]:
    """Write the report's files into `out`; the lines to print."""
    rows, meta = read(results)
    if not rows:
        raise ConfigError(f"{results}: no rows yet")
    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as e:
        raise ConfigError(f"cannot write -o {out}: {e.strerror or e}") from None
    swept = [k for k in meta.get("swept", []) if k in AXES and len({r[k] for r in rows}) > 1]
    written = []
    for x, y in itertools.combinations(swept, 2):
        written.append(_envelope(rows, x, y, [k for k in swept if k not in (x, y)], out, meta["name"]))
    written.append(_confusion_png(rows, out / "confusion.png", meta["name"]))
    summary = out / "SUMMARY.md"
    summary.write_text(_summary(rows, meta, written))
    return [f"wrote {p}" for p in [*written, summary]]


def confusion(rows: list[dict[str, Any]]) -> dict[tuple[bool, str], int]:
    """(planner go?, twin outcome) -> cases."""
    c = Counter((bool(r["planner_go"]), r["twin_outcome"]) for r in rows)
    return {(go, t): c[(go, t)] for go in (True, False) for t in TWIN}


def unsafe(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The planner said go and the twin slid or fell."""
    return [r for r in rows if r["planner_go"] and r["twin_outcome"] == "slid"]


def _plt() -> Any:
    try:
        import matplotlib
    except ImportError:
        raise ConfigError("sweep report needs matplotlib: pip install 'helisnake[plot]'") from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _envelope(rows: list[dict[str, Any]], x: str, y: str, rest: list[str], out: Path, name: str) -> Path:
    plt = _plt()
    from matplotlib.lines import Line2D

    combos = sorted({tuple(r[k] for k in rest) for r in rows})
    if len(combos) > MAX_PANELS:  # too many to draw apart: one panel, the others overlaid
        combos, rest = [()], []
    cols = min(len(combos), 3)
    nrows = math.ceil(len(combos) / cols)
    fig, axes = plt.subplots(nrows, cols, figsize=(max(5.2 * cols, 9.0), 4.4 * nrows + 0.9), squeeze=False,
                             sharex=True, sharey=True)
    xs_all = sorted({r[x] for r in rows})
    ys_all = sorted({r[y] for r in rows})
    for ax, combo in zip(axes.flat, combos, strict=False):
        sel = [r for r in rows if tuple(r[k] for k in rest) == combo]
        for outcome in TWIN:
            pts = [r for r in sel if r["twin_outcome"] == outcome]
            ax.scatter([r[x] for r in pts], [r[y] for r in pts], s=140, marker="s", c=COLOURS[outcome],
                       edgecolors="k", linewidths=0.5, zorder=3)
        refused = [r for r in sel if not r["planner_go"]]
        ax.scatter([r[x] for r in refused], [r[y] for r in refused], s=40, marker="x", c="k",
                   linewidths=1.2, zorder=4)
        _boundary(ax, sel, x, y)
        ax.set_title(", ".join(f"{AXES[k].split(' (')[0]} {v:g}{_unit(k)}" for k, v in zip(rest, combo,
                     strict=True)) or f"{len(sel)} cases", fontsize=10)
        ax.grid(True, alpha=0.3)
    for ax in axes.flat[len(combos):]:
        ax.axis("off")
    for ax in axes[-1]:
        ax.set_xlabel(AXES[x])
    for ax in axes[:, 0]:
        ax.set_ylabel(AXES[y])
    _pad(axes[0, 0], xs_all, ys_all)
    handles = [Line2D([], [], marker="s", ls="", ms=10, mfc=COLOURS[o], mec="k", label=f"twin: {LABELS[o]}")
               for o in TWIN if any(r["twin_outcome"] == o for r in rows)]
    handles += [Line2D([], [], marker="x", ls="", ms=7, c="k", label="planner refuses (shaded side)"),
                Line2D([], [], c="k", lw=2, label="planner's boundary (go | refuse)")]
    fig.legend(handles=handles, loc="lower center", ncol=min(len(handles), 3), frameon=False, fontsize=9)
    fig.suptitle(f"{name}: the twin's outcome over {AXES[x].split(' (')[0]} × {AXES[y].split(' (')[0]}")
    fig.tight_layout(rect=(0, 0.8 / (4.4 * nrows + 0.9), 1, 1))
    path = out / f"envelope-{x}-{y}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _unit(key: str) -> str:
    label = AXES[key]
    unit = label[label.find("(") + 1:-1] if "(" in label else ""
    return "" if not unit or " " in unit else (unit if unit in ("°", "%") else f" {unit}")


def _pad(ax: Any, xs: list[float], ys: list[float]) -> None:
    for values, setter in ((xs, ax.set_xlim), (ys, ax.set_ylim)):
        lo, hi = min(values), max(values)
        pad = (hi - lo) * 0.08 or abs(lo) * 0.1 or 1.0
        setter(lo - pad, hi + pad)


def _boundary(ax: Any, rows: list[dict[str, Any]], x: str, y: str) -> None:
    """The line between the planner's go and refuse, through the cases (a triangulation of them,
    so grids and scattered sequences alike)."""
    go = [1.0 if r["planner_go"] else 0.0 for r in rows]
    if len(rows) < 3 or len(set(go)) < 2:
        return
    import matplotlib.tri as mtri

    xs = [float(r[x]) for r in rows]
    ys = [float(r[y]) for r in rows]
    # scaled, so the triangles are even when the axes' units differ by orders of magnitude
    sx = (max(xs) - min(xs)) or 1.0
    sy = (max(ys) - min(ys)) or 1.0
    try:
        tri = mtri.Triangulation([v / sx for v in xs], [v / sy for v in ys])
    except (ValueError, RuntimeError):  # all on one line: no area to split
        return
    tri.x, tri.y = tri.x * sx, tri.y * sy
    ax.tricontourf(tri, go, levels=[-0.5, 0.5], colors=["k"], alpha=0.07, zorder=1)  # refuse side
    ax.tricontour(tri, go, levels=[0.5], colors="k", linewidths=2, zorder=5)


def _confusion_png(rows: list[dict[str, Any]], path: Path, name: str) -> Path:
    plt = _plt()
    m = confusion(rows)
    fig, ax = plt.subplots(figsize=(7.2, 3.4))
    grid = [[m[(go, t)] for t in TWIN] for go in (True, False)]
    ax.imshow(grid, cmap="Greys", vmin=0, vmax=max(max(g) for g in grid) * 2.5 or 1, aspect="auto")
    for i, go in enumerate((True, False)):
        for j, t in enumerate(TWIN):
            bad = go and t == "slid"
            ax.text(j, i, str(m[(go, t)]), ha="center", va="center", fontsize=15,
                    color="#d62728" if bad and m[(go, t)] else "k", weight="bold" if bad else "normal")
    ax.set_xticks(range(len(TWIN)), [LABELS[t] for t in TWIN], fontsize=9)
    ax.set_yticks((0, 1), ("planner: go", "planner: refuses"))
    ax.set_xlabel("the twin (ground truth)")
    ax.set_title(f"{name}: the planner against the twin, {len(rows)} cases (red: unsafe)", fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _summary(rows: list[dict[str, Any]], meta: dict[str, Any], pictures: list[Path]) -> str:
    m = confusion(rows)
    safe = ("climbed", "held")
    judged = [r for r in rows if r["twin_outcome"] != "not run"]
    agree = sum(1 for r in judged if bool(r["planner_go"]) == (r["twin_outcome"] == "climbed"))
    safe_agree = sum(1 for r in judged if bool(r["planner_go"]) == (r["twin_outcome"] in safe))
    outcomes = Counter(r["outcome"] for r in rows)
    bad = unsafe(rows)
    cautious = [r for r in rows if not r["planner_go"] and r["twin_outcome"] == "climbed"]
    cpu = [r["cpu_s"] for r in rows]
    wall = [r["wall_s"] for r in rows]
    swept = [k for k in meta.get("swept", []) if k in rows[0]]
    lines = [
        f"# Sweep `{meta['name']}`", "",
        f"{len(rows)} of {meta['cases']} cases, helisnake {meta['code']} (spec {meta['spec']}). "
        f"Swept: {', '.join(swept) or 'nothing'}.", "",
        "Outcome of the real climb: " + ", ".join(f"{k} {outcomes[k]}" for k in
                                                  ("climbed", "refused", "held", "slid") if outcomes[k]) + ".",
        "", "## Planner against twin", "",
        "| | " + " | ".join(LABELS[t] for t in TWIN) + " |", "|---|" + "---:|" * len(TWIN),
    ]
    for go in (True, False):
        lines.append(f"| planner {'go' if go else 'refuses'} | " + " | ".join(str(m[(go, t)]) for t in TWIN) + " |")
    lines += ["", f"Agreement (go where the twin climbed, refuse where it did not): {agree} of "
              f"{len(judged)} ({agree / max(1, len(judged)):.1%})."
              + (" Refused cases were climbed on the twin with the refusal ignored (`probe_refused`)."
                 if any(r["probe_refused"] for r in rows) else "")
              + " Not run: no plan at all (the coil or the bridge cannot be made).", "",
              f"Safety agreement (go where the twin climbed or held safely, refuse where it slid or "
              f"fell): {safe_agree} of {len(judged)} ({safe_agree / max(1, len(judged)):.1%}).", "",
              f"## Unsafe disagreements: {len(bad)}", "",
              "The planner said go and the twin slid or fell more than the spec's slide limit."]
    if bad:
        lines += ["", "| " + " | ".join(swept) + " | grip margin | largest slide (m) | first fault |",
                  "|" + "---|" * (len(swept) + 3)]
        for r in bad:
            lines.append("| " + " | ".join(f"{r[k]:g}" if isinstance(r[k], float) else str(r[k]) for k in swept)
                         + f" | {r['planner_grip_margin']:.2f} | {r['largest_slide_m']:.3f} | "
                           f"{r['first_fault'] or '-'} |")
    lines += ["", f"Over-cautious (refused, the twin climbed it): {len(cautious)}. "
              f"Held safely after a fault (not slid) in {sum(1 for r in rows if r['twin_outcome'] in safe[1:])} "
              "cases.", "", "## Cost", "",
              f"Per case: CPU median {statistics.median(cpu):.2f} s (max {max(cpu):.2f} s), wall median "
              f"{statistics.median(wall):.2f} s; {sum(cpu) / 3600:.3f} CPU-hours in all.", "",
              "## Pictures", ""]
    lines += [f"![{p.stem}]({p.name})" for p in pictures]
    return "\n".join(lines) + "\n"
