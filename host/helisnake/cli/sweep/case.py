"""One case of a sweep: the real `helisnake climb` on `sim://?plant=physics`, judged by the twin.

The world is the URL (robot file, pole diameter, μ, taper, mass); the controller is told
only what a user would tell `climb` (the robot file, the pole diameter as measured, the
friction, taper and mass the user measured, pitch, speed, height, grip settings). The climb
command's own steps plan it, open the port, climb and hold; the case then watches the
world `hold_watch` seconds more, so a slow slide after the hold shows.

Outcome classes (ground truth, the twin's): climbed (reached the height, no fault, never
slid), refused (the planner refused up front: nothing moved), held (a fault ended the
climb in hold, and the robot stayed within `slide_limit`), slid (the robot's centre of
mass fell more than `slide_limit` below the highest it had been: slid or fell). With
`probe_refused`, a refused case is also run with the refusal ignored: `twin_outcome`
says what the twin did then (for every other case it equals `outcome`), and the measured
columns are that climb's. Fault times are seconds on the link's clock from the port opening.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import io
import json
import math
import os
import socket
import tempfile
import time
import urllib.parse
from pathlib import Path
from typing import Any

from helisnake.controller.health import FaultKind
from helisnake.errors import HelisnakeError

OUTCOMES = ("climbed", "refused", "held", "slid")
TIMING = ("wall_s", "cpu_s", "worker")  # columns that differ between two runs of one case


class Interrupted(HelisnakeError):
    """The case was stopped by a signal: not a finished case, no row."""


@functools.cache
def code_version() -> str:
    """helisnake's version and a hash of its source: rows of other code are not this code's."""
    from helisnake import __version__

    root = Path(__file__).resolve().parents[2]
    h = hashlib.sha256()
    for f in sorted(root.rglob("*")):
        if f.suffix in (".py", ".toml", ".c", ".h") and "__pycache__" not in f.parts:
            h.update(str(f.relative_to(root)).encode())
            h.update(f.read_bytes())
    return f"{__version__}+{h.hexdigest()[:12]}"


def case_key(case: dict[str, Any], version: str) -> str:
    """Stable: the same parameters under the same code give the same key, on any machine."""
    text = json.dumps({"case": case, "code": version}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def world_url(case: dict[str, Any], robot_file: str) -> str:
    from helisnake.sim.world import OPTIONS

    query = {"plant": "physics", "robot": robot_file}
    query |= {o.name: repr(float(case[o.name])) for o in OPTIONS if o.name in case and o.name not in query}
    return "sim://?" + urllib.parse.urlencode(query)


def climb_argv(case: dict[str, Any], port: str, robot_file: str, diameter: float | None = None) -> list[str]:
    """`helisnake climb` as the user types it for this case (`diameter`, m: told this one instead)."""
    from helisnake.cli.sweep.spec import CONTROLLER, CONTROLLER_WORDS, told_diameter

    told = told_diameter(case) if diameter is None else diameter
    argv = ["climb", "--port", port, "--robot", robot_file, "--pole-diameter", repr(told),
            "--mu", repr(float(case.get("mu", 0.9))), "--taper", repr(float(case.get("taper", 0.0)))]
    if "mass" in case:  # the world scales the robot's masses; the user weighs the robot
        from helisnake.model.robot import load_robot

        robot = load_robot(robot_file)
        argv += ["--mass", repr(float(case["mass"]) * robot.links * robot.link_mass)]
    for name, o in CONTROLLER.items():
        if name in case and name != "pole_diameter":
            argv += [o.flag, repr(float(case[name]))]
    if "compliance_slope" in case:
        argv += ["--compliance-slope", str(case["compliance_slope"])]
    for name, c in CONTROLLER_WORDS.items():
        if name in case:
            argv += [c.flag, case[name]]
    if case.get("open_loop_grip"):
        argv.append("--open-loop-grip")
    return argv


class _Watch:
    """An observer beside the climb's own: the largest slide and the faults' times."""

    def __init__(self, recorder: Any, t0: float) -> None:
        self.recorder, self.t0 = recorder, t0
        self.peak = -math.inf
        self.slide = 0.0
        self.released = False
        self.faults: list[dict[str, Any]] = []

    def see(self, state: Any, t: float, fault: Any = None) -> None:
        if state is not None and getattr(state, "released", True):
            self.released = True
            self.peak = max(self.peak, state.height)
            self.slide = max(self.slide, self.peak - state.height)
        if fault is not None and not any(f["message"] == fault.message for f in self.faults):
            self.faults.append({"t_s": round(t - self.t0, 4), "kind": str(fault.kind), "message": fault.message})

    def __call__(self, c: Any) -> None:
        self.see(self.recorder.plant_state, c.t, c.fault)

    def close(self, summary: dict[str, Any]) -> None:
        pass


def _climb(case: dict[str, Any], robot_file: str, refuse: bool) -> dict[str, Any]:
    """The climb command's own steps; what the twin saw. HelisnakeError: refused up front."""
    from helisnake.cli import build_parser, climb_cmd
    from helisnake.sim.port import simulated

    args = build_parser().parse_args(climb_argv(case, world_url(case, robot_file), robot_file))
    job = climb_cmd._plan(args, refuse=refuse)
    with contextlib.ExitStack() as stack:
        climb_cmd._open_outputs(args, stack, job)
        link = climb_cmd._open_link(args, stack, job)
        watch = _Watch(job.recorder, link.clock.now())
        job.ros.append(watch)
        result = climb_cmd._climb(args, link, job)
        if isinstance(result, int) or any(f.kind == FaultKind.INTERRUPTED for f in result.faults):
            raise Interrupted("stopped by a signal")
        for f in result.faults:  # faults the climber ended on after its last cycle
            watch.see(None, link.clock.now(), f)
        end = link.clock.now() + case["hold_watch"]
        sim = simulated(link.port)
        while link.clock.now() < end and sim is not None and job.hook is not None:
            link.sleep(0.05)  # the world goes on while the robot holds
            with sim.lock:
                state = job.hook.state
            watch.see(state, link.clock.now())
        summary = job.recorder.summary(result)
    torque = job.recorder.max_joint_torque
    speed = job.recorder.measured_speed
    slid = not watch.released or watch.slide > case["slide_limit"]
    return {
        "outcome": "slid" if slid else "climbed" if result.ok else "held",
        "reached": bool(result.reached),
        "in_hold": bool(result.in_hold),
        "climbed_m": float(summary["climbed_m"]),
        "plant_speed_m_s": float(speed) if math.isfinite(speed) else math.nan,
        "largest_slide_m": float(watch.slide) if watch.released else math.nan,
        "peak_torque_roll_nm": float(torque[0]) if torque is not None else math.nan,
        "peak_torque_pitch_nm": float(torque[1]) if torque is not None else math.nan,
        "peak_torque_yaw_nm": float(torque[2]) if torque is not None else math.nan,
        "first_fault": watch.faults[0]["kind"] if watch.faults else "",
        "first_fault_t_s": watch.faults[0]["t_s"] if watch.faults else math.nan,
        "faults_json": json.dumps(watch.faults),
        "measured_pole_m": float(job.measured) if math.isfinite(job.measured) else math.nan,
    }


def _planner(case: dict[str, Any], robot_file: str, diameter: float | None = None) -> dict[str, Any]:
    """The planner's verdict and margins, up front, as `climb` computes them (on the pole
    `diameter`, m, when given: as the climb plans again on the pole it felt)."""
    from helisnake.cli import build_parser
    from helisnake.cli.plan_cmd import grip_from_args
    from helisnake.model.robot import load_robot
    from helisnake.planner import plan

    args = build_parser().parse_args(climb_argv(case, "sim://", robot_file, diameter))
    try:
        grip = grip_from_args(args, plan(load_robot(robot_file), math.radians(args.pitch),
                                         pole_diameter=args.pole_diameter))
    except HelisnakeError as e:
        return {"planner_go": False, "refusal": str(e), "planner_grip_margin": math.nan,
                "planner_torque_margin": math.nan, "planner_normal_n": math.nan,
                "planner_squeeze_m": math.nan, "planner_slope": 0}
    refusal = grip.refusal()
    return {"planner_go": refusal is None, "refusal": refusal or "",
            "planner_grip_margin": float(grip.analysis.grip_margin),
            "planner_torque_margin": float(grip.strained.joint_stall_margin),
            "planner_normal_n": float(grip.analysis.normal_available),
            "planner_squeeze_m": float(grip.squeeze), "planner_slope": int(grip.slope)}


NOT_RUN = {"reached": False, "in_hold": True, "climbed_m": 0.0, "plant_speed_m_s": math.nan,
           "largest_slide_m": math.nan, "peak_torque_roll_nm": math.nan, "peak_torque_pitch_nm": math.nan,
           "peak_torque_yaw_nm": math.nan, "first_fault": "", "first_fault_t_s": math.nan,
           "faults_json": "[]", "measured_pole_m": math.nan}


def felt_verdict(case: dict[str, Any], robot_file: str, truth: dict[str, Any]) -> dict[str, Any]:
    """With `--given-pole feel` the climb plans again on the pole the wrap felt and refuses
    there what does not hold (a POLE fault, hold, the hands still on): the planner's verdict is
    the one up front on the told diameter and this one, on the measured diameter (`truth`:
    what the climb with the refusals ignored saw)."""
    if truth["first_fault"] == str(FaultKind.POLE):  # the pole itself refused (not round, too far off)
        message = json.loads(truth["faults_json"])[0]["message"]
        return {"planner_go": False, "refusal": message}
    if not math.isfinite(truth["measured_pole_m"]):
        return {}
    felt = _planner(case, robot_file, truth["measured_pole_m"])
    return felt if not felt["planner_go"] else {}


def run_case(case: dict[str, Any]) -> dict[str, Any]:
    """The case's row: its parameters, the planner's verdict, the twin's outcome, the costs."""
    wall, cpu = time.perf_counter(), time.process_time()
    with tempfile.TemporaryDirectory(prefix="helisnake-sweep-") as tmp, \
            contextlib.redirect_stdout(io.StringIO()):
        robot_file = os.path.join(tmp, "robot.toml")
        Path(robot_file).write_text(case["robot_toml"], encoding="utf-8")
        row = _planner(case, robot_file)
        feel = case.get("given_pole") == "feel"
        try:
            # feeling the pole: once, the refusals ignored (what the twin does when the verdict
            # is go is this very climb); the verdict then from the up-front and the felt plans
            truth = _climb(case, robot_file, refuse=not feel)
        except Interrupted:
            raise
        except HelisnakeError as e:  # refused up front, as `climb` refuses: nothing moved
            truth = {"outcome": "refused", **NOT_RUN}
            row["refusal"] = row["refusal"] or str(e)
            row["planner_go"] = False
        twin = truth["outcome"]
        if feel and twin == "refused":  # with the refusals ignored: no plan at all, no twin
            twin = "not run"
        elif feel:
            if row["planner_go"]:
                row |= felt_verdict(case, robot_file, truth)
            if not row["planner_go"]:
                truth["outcome"] = "refused"
        elif twin == "refused" and case["probe_refused"]:
            try:
                probe = _climb(case, robot_file, refuse=False)
                twin = probe["outcome"]
                truth |= {k: v for k, v in probe.items() if k != "outcome"}
            except Interrupted:
                raise
            except HelisnakeError:  # refused for more than its grip (no plan at all): no twin
                twin = "not run"
        # the temporary file's name differs from run to run; the rows must not
        for d in (row, truth):
            for k in ("refusal", "faults_json"):
                if k in d:
                    d[k] = d[k].replace(robot_file, f"robot {case['robot']}")
    return {**{k: v for k, v in case.items() if k != "robot_toml"}, **row, **truth,
            "twin_outcome": twin, "code_version": code_version(),
            "wall_s": time.perf_counter() - wall, "cpu_s": time.process_time() - cpu,
            "worker": f"{socket.gethostname()}:{os.getpid()}"}
