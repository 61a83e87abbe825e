"""What the pictures must show a robotics engineer (issue 11): the plot's coil at one
scale on all axes with a legend of its links and a warning under one turn; the report's
slip on its own axis, every line in a legend, phase bands named, the run's inputs in
the title."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from helisnake.cli import main  # noqa: E402
from helisnake.model.robot import default_robot  # noqa: E402
from helisnake.planner import plan  # noqa: E402


def test_plot_coil_is_drawn_at_one_scale_with_a_legend_of_its_links():
    from helisnake.viz.plot import plan_figure

    fig = plan_figure(plan(default_robot(), math.radians(15), pole_diameter=0.145, climb_speed=1 / 60))
    ax3d = fig.axes[0]
    spans = np.array([np.ptp(ax3d.get_xlim()), np.ptp(ax3d.get_ylim()), np.ptp(ax3d.get_zlim())])
    box = np.array(ax3d.get_box_aspect())
    assert np.allclose(box / box[0], spans / spans[0], rtol=1e-6), "axes drawn at different scales"
    labels = [t.get_text() for t in ax3d.get_legend().get_texts()]
    assert [f"link {i}" for i in range(1, 8)] == [t for t in labels if t.startswith("link ")][:7]
    texts = " ".join(t.get_text() for t in fig.texts)
    assert "1.39 turns" in texts and "warning" not in texts
    for ax in fig.axes[:2]:   # one unit style: quantity [unit]
        for label in (ax.get_xlabel(), ax.get_ylabel()):
            assert "(m)" not in label and ("[m]" in label or not label)


def test_plot_warns_when_the_coil_makes_under_one_turn(tmp_path, capsys):
    out = tmp_path / "c.png"
    assert main(["plot", "-o", str(out), "--pitch", "60"]) == 0
    assert out.exists()
    assert "warning: the coil makes 0.795 turns" in capsys.readouterr().err
    from helisnake.viz.plot import plan_figure

    fig = plan_figure(plan(default_robot(), math.radians(60), pole_diameter=0.145, min_turns=0.0))
    assert any("only 0.79 of a turn" in t.get_text() for t in fig.texts)


@pytest.fixture(scope="module")
def run_files(tmp_path_factory):
    d = tmp_path_factory.mktemp("run")
    log, summary = d / "climb.csv", d / "climb.json"
    assert main(["climb", "--pole-diameter", "0.145", "--height", "0.05", "--squeeze", "0.002", "--log", str(log),
                 "--summary-json", str(summary)]) == 0
    return log, summary


def test_report_shows_slip_on_its_own_axis_and_every_line_in_a_legend(run_files):
    from helisnake.viz.report import report_figure

    log, _ = run_files
    fig, _ = report_figure(log)
    by_label = {ax.get_ylabel(): ax for ax in fig.axes}
    assert "slip [m/s]" in by_label and "speed [m/min]" in by_label
    speed_ax, slip_ax = by_label["speed [m/min]"], by_label["slip [m/s]"]
    assert speed_ax is not slip_ax and slip_ax.get_shared_x_axes().joined(slip_ax, speed_ax)
    for ax in fig.axes:
        lines = [ln.get_label() for ln in ax.get_lines() if not ln.get_label().startswith("_")]
        legend = ax.get_legend()
        shown = {t.get_text() for t in legend.get_texts()} if legend else set()
        assert set(lines) <= shown, f"{ax.get_ylabel()}: {set(lines) - shown} not in the legend"


def test_report_names_every_phase_band_and_the_run_inputs(run_files):
    from helisnake.viz.report import report_figure

    log, summary = run_files
    fig, _ = report_figure(log)
    names = {t.get_text() for ax in fig.axes for t in ax.texts} | {
        t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts()}
    for phase in ("wrap", "grip", "climb", "hold"):   # the phases with cycles in the log
        assert phase in names, phase
    title = fig._suptitle.get_text()
    inputs = json.loads(summary.read_text())["inputs"]
    assert inputs["pole_diameter_m"] == 0.145 and inputs["squeeze_m"] == 0.002
    assert re.search(r"pole Ø 0\.145 m, φ 15°, 1 m/min to 0\.05 m, squeeze 0\.002 m", title), title
