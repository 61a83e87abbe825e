"""`climb --record` with --pole-diameter left out: the wrap measures the pole and the climb is
planned again on it, so the recording and the summary must carry the measured pole's plan, not
the wrap's provisional one (the thickest pole the robot can coil, 0.27 m, and no grip). The
MCAP is read back by rosbags (its own parser and CDR decoder, no code shared with the writer);
the references are what the run printed and the summary's measured pole, never the writer's own
values."""

import json
import math
import re

import numpy as np
import pytest

pytest.importorskip("rosbags")

from helisnake.cli import main  # noqa: E402
from helisnake.controller.pole_feel import pole_range  # noqa: E402
from helisnake.model.robot import default_robot  # noqa: E402

from tests.record.test_mcap import compose, read_bag  # noqa: E402

ROBOT = default_robot()
HEIGHT = 0.03  # m


@pytest.fixture(scope="module")
def felt(tmp_path_factory):
    """A climb on sim:// (the kinematic plant's 0.145 m pole) with the pole left out."""
    import contextlib
    import io

    d = tmp_path_factory.mktemp("felt")
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        rc = main(["climb", "--port", "sim://", "--height", str(HEIGHT), "--record", str(d / "c.mcap"),
                   "--summary-json", str(d / "s.json")])
    assert rc == 0, out.getvalue()[-2000:]
    summary = json.loads((d / "s.json").read_text())
    types, msgs = read_bag(d / "c.mcap")
    return out.getvalue(), summary, types, msgs


def test_the_pole_drawn_is_the_one_measured(felt):
    out, summary, _, msgs = felt
    measured = summary["pole"]["measured_m"]
    assert summary["pole"]["given_m"] is None
    assert measured == pytest.approx(0.145, rel=0.02)  # sim://'s own pole
    assert f"pole measured: {measured:.4f} m" in out
    provisional = pole_range(ROBOT, math.radians(15.0))[1]
    assert abs(provisional - measured) > 0.1  # the wrap's provisional pole is far from it
    (only,) = msgs["/pole"]  # drawn once, on the pole measured
    (marker,) = only[1].markers
    assert marker.scale.x == pytest.approx(measured, rel=1e-9)
    assert marker.scale.y == pytest.approx(measured, rel=1e-9)
    # stamped when it was measured: after the wrap began, before the climb's wheels turned
    phase_at = [(t, m.data) for t, m in msgs["/climb/phase"]]
    wrap = min(t for t, p in phase_at if p == "wrap")
    climb = min(t for t, p in phase_at if p == "climb")
    assert wrap <= only[0] <= climb
    assert marker.header.stamp.sec + 1e-9 * marker.header.stamp.nanosec == pytest.approx(only[0] * 1e-9, abs=1e-9)


def test_the_summary_inputs_carry_the_squeeze_planned_on_the_measured_pole(felt):
    out, summary, _, msgs = felt
    inputs = summary["inputs"]
    assert inputs["pole_diameter_m"] is None  # left out, as the user gave it
    # the grip line printed after "pole measured" (the re-plan's), to its 0.1 mm
    after = out.split("pole measured:")[1]
    printed = float(re.search(r"grip: squeeze (\d+\.\d) mm", after).group(1)) * 1e-3
    assert inputs["squeeze_m"] is not None and inputs["squeeze_m"] == pytest.approx(printed, abs=0.05e-3)
    assert json.loads(msgs["/climb/summary"][0][1].data) == summary


def test_the_coil_is_drawn_around_the_pole_measured(felt):
    """At the end (holding, coiled) every wheel's contact in /tf is on the measured pole's surface,
    give or take what the grip squeezes (2.5 times it, as test_mcap's test on a given pole, for
    the recommendation's 2-3 mm); on the provisional pole it would be 6 cm out."""
    _, summary, _, msgs = felt
    radius = summary["pole"]["measured_m"] / 2
    static = list(msgs["/tf_static"][0][1].transforms)
    tf = list(msgs["/tf"][-1][1].transforms) + static
    off = []
    for i in range(ROBOT.links):
        t = compose(tf, "world", f"link_{i + 1}")
        contact = t[:3, 3] - ROBOT.wheel_offset * t[:3, 1]
        off.append(math.hypot(contact[0], contact[1]) - radius)
    assert np.max(np.abs(off)) <= 2.5 * 3e-3 + 1e-3, off


def test_a_felt_pole_is_drawn_once_planned_and_the_coil_on_it():
    """ClimbTopics told the plan is provisional: no /pole at the start; `planned` draws the plan's
    pole, stamped when it was planned, and the base link's pose is on its coil from then on
    (the helix model's, by hand as test_topics_frames does)."""
    from helisnake.controller.climber import ClimbPlan
    from helisnake.model.helix import link_frames, make_helix
    from helisnake.record.topics import MODEL_TO_WORLD, POLE, TF, ClimbTopics, Snapshot
    from tests.record.test_topics_frames import cycle

    phi = math.radians(15.0)
    provisional = ClimbPlan(pole_diameter=0.27, pitch=phi, speed=1 / 60, height=0.3)
    measured = ClimbPlan(pole_diameter=0.1432, pitch=phi, speed=1 / 60, height=0.3, squeeze=0.002)
    topics = ClimbTopics(ROBOT, provisional, t0=100.0, simulated_time=False, felt=True)
    assert POLE not in [m.topic for m in topics.start()]
    (pole,) = topics.planned(measured, 12.5)
    assert pole.topic == POLE and pole.t_ns == round(112.5e9)
    (marker,) = pole.data["markers"]
    assert marker["scale"]["x"] == marker["scale"]["y"] == 0.1432
    (tf,) = [m for m in topics.cycle(Snapshot(cycle(13.0), ())) if m.topic == TF]
    base = next(x for x in tf.data["transforms"] if x["child_frame_id"] == "base_link")
    helix = make_helix(phi, ROBOT.links, ROBOT.link_length, pole_diameter=0.1432, wheel_offset=ROBOT.wheel_offset)
    p = base["transform"]["translation"]
    assert [p["x"], p["y"], p["z"]] == pytest.approx(MODEL_TO_WORLD @ link_frames(helix).midpoints[0], abs=1e-9)
    # a pole given (and trusted) is drawn at the start, as before
    assert POLE in [m.topic for m in ClimbTopics(ROBOT, measured, t0=0.0, simulated_time=False).start()]


def test_the_live_view_serves_the_pole_once_planned():
    """The live view's start-up topics, sent again every second to a viewer that connects late,
    take the measured pole once the climb is planned on it."""
    import time

    from helisnake.controller.climber import ClimbPlan
    from helisnake.record import live as mod
    from helisnake.record.topics import POLE

    class Table:
        servos: dict = {}

    phi = math.radians(15.0)
    view = mod.LiveView(0, ROBOT, ClimbPlan(0.27, phi, 1 / 60, 0.1), Table(), 0.0, felt=True)
    try:
        assert POLE not in [m.topic for m in view._static]  # noqa: SLF001
        view.planned(ClimbPlan(0.1432, phi, 1 / 60, 0.1, squeeze=0.002), 5.0)
        deadline = time.monotonic() + 5.0
        while POLE not in [m.topic for m in view._static] and time.monotonic() < deadline:  # noqa: SLF001
            time.sleep(0.01)
        (pole,) = [m for m in view._static if m.topic == POLE]  # noqa: SLF001
        assert pole.data["markers"][0]["scale"]["x"] == 0.1432
    finally:
        view.close()
