"""The climb as ROS 2 topics: one set of standard messages for the MCAP file and the live view.

Topics (types are stock ROS 2, so `ros2 bag` and Foxglove need no plugin):
- /joint_states  sensor_msgs/JointState, per cycle: the 25 servos measured, in
  model joint space (SI: rad, rad/s, N·m). Names are the URDF's driven joints
  (export/urdf.py). A wheel's position is its measured speed integrated since
  the start (an RX-28 in wheel mode reports no usable angle). NaN until a
  servo's first telemetry.
- /joint_goals   sensor_msgs/JointState, per cycle: joint goal angles; wheel
  commanded speed (velocity) and its integral (position).
- /tf            tf2_msgs/TFMessage, per cycle: odom → base_link (host estimate,
  below) and every moving URDF joint, as robot_state_publisher would publish
  them from /joint_states, so the link frames are the URDF's (= model FK).
- /tf_static (world → pole, world → odom, base_link → link_1 and the URDF's
  fixed joints), /robot_description (std_msgs/String, the URDF): once at the start;
  /pole (visualization_msgs/MarkerArray, in `world`): once, when the pole the climb is
  planned on is known: at the start when it was given, after the wrap measured it when it
  was left out (`ClimbTopics.planned`; a pole the wrap refused is drawn by none).
- /clock         rosgraph_msgs/Clock, per cycle, when the time is simulated.
- /climb/phase   std_msgs/String, per cycle.
- /diagnostics   diagnostic_msgs/DiagnosticArray, per cycle: level ERROR with
  the fault's message on a fault, OK otherwise; its values are the CSV log's
  row (controller/log.py), full precision, so a recording carries the log.
- /climb/height  std_msgs/Float64MultiArray, per cycle: the climb's height (fused with
  the height sensor, else odometry), its standard deviation, the latest sensor reading
  as a height, odometry, and 1 when the height is measured, 0 when it is odometry
  (controller/height.py). NaN where unknown.
- /climb/grip     std_msgs/Float64MultiArray, per cycle once the coil is wrapped: the grip
  the controller feels (controller/grip_sense.py): normal force N, pole diameter m, carried
  mass kg, the most loaded joint's share of stall, and the squeeze commanded m.
- /climb/summary std_msgs/String (JSON), once at the end.
- Simulation only, the plant's ground truth: /plant/link_poses
  (geometry_msgs/PoseArray in `world`, once the plant has a pose for
  them: the kinematic plant when coiled, the twin once let go) and /plant/state (JointState naming the coil's
  screw: coil_height m and coil_angle rad, the climb speed as coil_height's
  velocity), /plant/slip (std_msgs/Float64MultiArray: slip m/s, slip ratio,
  grip margin) and, from a plant that measures forces (the twin),
  /plant/joint_torques (JointState efforts, N·m at each joint servo).

Frames follow REP-103 and REP-105: `world` is fixed, on the pole's axis at the
floor, z up along the pole; `odom` (fixed to `world`: the controller's estimate
starts there) → `base_link` is what the controller believes (the host does not
see the plant: the base link's planned coil pose, screwed up the pole by the
climb's height (measured with a height sensor, else odometry) at the wheels'
pitch, θ = h / (r_pole tan φ)); `base_link` → `link_1` → ... is the URDF's chain.
`pole` is the model's own frame (y up the axis), a static child of `world`, kept
for what is written in it. The plant's ground truth (/plant/*) is in `world`,
beside the estimate. Stamps are the run's start stamp (Unix time on a wall-clock
port, simulated seconds on a simulator's clock) plus the time since the start of
the run; when that clock is simulated (sim://, simavr://?speed=fast), /clock
(rosgraph_msgs/Clock) carries it each cycle, so `ros2 bag play --clock` and nodes
with use_sim_time follow it.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from helisnake.controller.climber import ClimbPlan, Cycle
from helisnake.controller.log import COLUMNS
from helisnake.controller.recorder import GroundTruth, log_row
from helisnake.export.urdf import tree_urdf
from helisnake.link import ServoState
from helisnake.export.bodies import BodyTree, body_tree
from helisnake.model.helix import LinkFrames, link_frames, make_helix
from helisnake.model.robot import Robot

POLE_FRAME = "pole"  # the model's world, y up the pole
WORLD_FRAME, ODOM_FRAME, BASE_FRAME = "world", "odom", "base_link"
# world from the model's frame: +90° about x turns the model's y (up the pole) onto z
MODEL_TO_WORLD = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
IDENTITY = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}
JOINT_STATES, JOINT_GOALS, TF, TF_STATIC = "/joint_states", "/joint_goals", "/tf", "/tf_static"
ROBOT_DESCRIPTION, POLE, PHASE, DIAGNOSTICS, SUMMARY = (
    "/robot_description", "/pole", "/climb/phase", "/diagnostics", "/climb/summary")
HEIGHT = "/climb/height"
HEIGHT_FIELDS = ("height_m", "height_sigma_m", "range_height_m", "odometry_m", "measured")
PLANT_PREFIX = "/plant/"  # ground truth: simulation only
PLANT_POSES, PLANT_STATE, PLANT_SLIP = PLANT_PREFIX + "link_poses", PLANT_PREFIX + "state", PLANT_PREFIX + "slip"
PLANT_TORQUES = PLANT_PREFIX + "joint_torques"
CLOCK = "/clock"
GRIP = "/climb/grip"
GRIP_FIELDS = ("normal_force_n", "pole_diameter_m", "carried_mass_kg", "torque_share", "squeeze_m")
JOINT_STATE_T, TF_T, STRING_T = "sensor_msgs/msg/JointState", "tf2_msgs/msg/TFMessage", "std_msgs/msg/String"
MARKERS_T, DIAG_T = "visualization_msgs/msg/MarkerArray", "diagnostic_msgs/msg/DiagnosticArray"
POSES_T, ARRAY_T = "geometry_msgs/msg/PoseArray", "std_msgs/msg/Float64MultiArray"
CLOCK_T = "rosgraph_msgs/msg/Clock"
TOPIC_TYPES: dict[str, str] = {
    JOINT_STATES: JOINT_STATE_T, JOINT_GOALS: JOINT_STATE_T, TF: TF_T, TF_STATIC: TF_T,
    ROBOT_DESCRIPTION: STRING_T, POLE: MARKERS_T, PHASE: STRING_T, DIAGNOSTICS: DIAG_T,
    SUMMARY: STRING_T, HEIGHT: ARRAY_T, GRIP: ARRAY_T, PLANT_POSES: POSES_T, PLANT_STATE: JOINT_STATE_T,
    PLANT_SLIP: ARRAY_T, PLANT_TORQUES: JOINT_STATE_T, CLOCK: CLOCK_T,
}
PLANT_SLIP_FIELDS = ("slip_m_s", "slip_ratio", "grip_margin")
DIAG_NAME = "helisnake/climb"
OK, ERROR = 0, 2  # diagnostic_msgs/DiagnosticStatus levels
NAN = math.nan


@dataclass(frozen=True)
class Message:
    topic: str
    type: str  # ROS 2 type name, e.g. sensor_msgs/msg/JointState
    data: dict[str, Any]  # fields by name, as mcap_ros2's encoder takes them
    t_ns: int  # ns since the start of the run


@dataclass(frozen=True)
class Snapshot:
    """What one control cycle leaves to record; taken on the control thread, built anywhere."""

    cycle: Cycle
    servos: tuple[ServoState, ...]
    truth: GroundTruth | None = None
    truth_frames: LinkFrames | None = None


class ServoTable(Protocol):
    """Where the latest telemetry is: the link (BridgeClient.servos)."""

    servos: Mapping[int, ServoState]


def quaternion(r: np.ndarray) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation matrix, w >= 0 (Shepperd: the largest diagonal term keeps it exact)."""
    t = float(np.trace(r))
    d = np.diag(r)
    k = int(np.argmax(d))
    if t > d[k]:
        w = 0.5 * math.sqrt(1.0 + t)
        q = [(r[2, 1] - r[1, 2]) / (4 * w), (r[0, 2] - r[2, 0]) / (4 * w), (r[1, 0] - r[0, 1]) / (4 * w), w]
    else:
        i, j, m = k, (k + 1) % 3, (k + 2) % 3
        # 1 + 2 d_k − t >= 1 + d_k >= 2/3 here (t <= d_k, and the largest diagonal of a
        # rotation is at least −1/3): no clamp needed
        s = 0.5 * math.sqrt(1.0 + r[i, i] - r[j, j] - r[m, m])
        v = {i: s, j: (r[j, i] + r[i, j]) / (4 * s), m: (r[m, i] + r[i, m]) / (4 * s)}
        q = [v[0], v[1], v[2], (r[m, j] - r[j, m]) / (4 * s)]
    if q[3] < 0:
        q = [-v for v in q]
    return float(q[0]), float(q[1]), float(q[2]), float(q[3])


def _axis_quaternion(axis: tuple[float, float, float], angle: float) -> dict[str, float]:
    s, c = math.sin(0.5 * angle), math.cos(0.5 * angle)
    return {"x": axis[0] * s, "y": axis[1] * s, "z": axis[2] * s, "w": c}


def _xyz(v: Any) -> dict[str, float]:
    return {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}


def _quat(q: tuple[float, float, float, float]) -> dict[str, float]:
    return {"x": q[0], "y": q[1], "z": q[2], "w": q[3]}


def _header(t_ns: int, frame: str = "") -> dict[str, Any]:
    return {"stamp": {"sec": t_ns // 1_000_000_000, "nanosec": t_ns % 1_000_000_000}, "frame_id": frame}


def _value(v: Any) -> str:
    return repr(v) if isinstance(v, float) else str(v)


class ClimbTopics:
    """Builds the messages of a climb of `robot` following `plan`; keeps the wheel integrals.
    `felt`: the plan's pole is the wrap's provisional one (left out, measured by feel): the
    pole marker and the coil's pose wait for `planned` with the plan on the measured pole."""

    def __init__(self, robot: Robot, plan: ClimbPlan, t0: float, simulated_time: bool,
                 felt: bool = False) -> None:
        self.robot = robot
        self.simulated_time = simulated_time  # publish /clock
        self.t0 = t0
        self.felt = felt
        self.tree: BodyTree = body_tree(robot)
        self.names = list(self.tree.servo_joints)
        self.n_joints = robot.n_joint_servos
        self._coil(plan)
        self._moving = [j for j in self.tree.joints if j.kind != "fixed"]
        self._index = {name: i for i, name in enumerate(self.names)}
        self._wheel_pos = np.zeros(robot.links)
        self._wheel_goal = np.zeros(robot.links)
        self._last_t: float | None = None

    def _coil(self, plan: ClimbPlan) -> None:
        """What the plan's pole decides: the base link's coil pose and the screw up the pole."""
        robot = self.robot
        self.plan = plan
        helix = make_helix(plan.pitch, robot.links, robot.link_length, pole_diameter=plan.pole_diameter,
                           wheel_offset=robot.wheel_offset)
        coil = link_frames(helix)
        self._base_rotation, self._base_midpoint = coil.rotations[0], coil.midpoints[0]
        self._rad_per_m = 1.0 / (helix.pole_radius * math.tan(plan.pitch))

    def planned(self, plan: ClimbPlan, t: float) -> list[Message]:
        """The climb planned again on the pole the wrap measured, `t` s into the run: from
        here the coil's pose is on it, and the pole marker drawing it (stamped `t`)."""
        self._coil(plan)
        self.felt = False
        return [Message(POLE, MARKERS_T, {"markers": [self._pole_marker(t)]}, self.t_ns(t))]

    def t_ns(self, t: float) -> int:
        """The stamp of `t` s into the run: the run's own stamp `t0` (Unix time on a wall
        clock, link.clock.stamp_origin) plus `t`."""
        return round((self.t0 + t) * 1e9)

    # ------------------------------------------------------------ once
    def start(self) -> list[Message]:
        t_ns = self.t_ns(0.0)
        frames = [self._transform(t_ns, WORLD_FRAME, POLE_FRAME, (0.0, 0.0, 0.0), _quat(quaternion(MODEL_TO_WORLD))),
                  self._transform(t_ns, WORLD_FRAME, ODOM_FRAME, (0.0, 0.0, 0.0), IDENTITY),
                  self._transform(t_ns, BASE_FRAME, self.tree.bodies[0].name, (0.0, 0.0, 0.0), IDENTITY)]
        fixed = frames + [self._transform(t_ns, j.parent, j.child, j.origin, IDENTITY)
                          for j in self.tree.joints if j.kind == "fixed"]
        return [
            Message(ROBOT_DESCRIPTION, STRING_T, {"data": tree_urdf(self.tree)}, t_ns),
            Message(TF_STATIC, TF_T, {"transforms": fixed}, t_ns),
        ] + ([] if self.felt else [Message(POLE, MARKERS_T, {"markers": [self._pole_marker(0.0)]}, t_ns)])

    def summary(self, t: float, summary: Mapping[str, Any]) -> Message:
        return Message(SUMMARY, STRING_T, {"data": json.dumps(summary)}, self.t_ns(t))

    def _pole_marker(self, t: float) -> dict[str, Any]:
        length = self.plan.height + 2.0 * self.robot.links * self.robot.link_length
        d = self.plan.pole_diameter
        return {
            "header": _header(self.t_ns(t), WORLD_FRAME), "ns": "pole", "id": 0, "type": 3, "action": 0,  # CYLINDER, ADD
            # a marker cylinder stands on its z, as the pole does in `world`
            "pose": {"position": {"x": 0.0, "y": 0.0, "z": 0.5 * length - self.robot.links * self.robot.link_length},
                     "orientation": IDENTITY},
            "scale": {"x": d, "y": d, "z": length},
            "color": {"r": 0.6, "g": 0.6, "b": 0.65, "a": 0.6},
            "frame_locked": True,
        }

    # ------------------------------------------------------------ per cycle
    def cycle(self, snap: Snapshot) -> list[Message]:
        c = snap.cycle
        t_ns = self.t_ns(c.t)
        dt = 0.0 if self._last_t is None else c.t - self._last_t
        self._last_t = c.t
        n = len(self.names)
        pos, vel, eff = np.full(n, NAN), np.full(n, NAN), np.full(n, NAN)
        for s in snap.servos:
            if 0 <= s.index < n:
                pos[s.index], vel[s.index], eff[s.index] = s.position, s.speed, s.torque
        wheel_speed = vel[self.n_joints:]
        self._wheel_pos += np.nan_to_num(wheel_speed) * dt
        self._wheel_goal += c.wheel_cmd * dt
        seen = np.isfinite(wheel_speed)
        pos[self.n_joints:] = np.where(seen, self._wheel_pos, NAN)
        goal_pos = np.concatenate([c.joint_goal.ravel(), self._wheel_goal])
        goal_vel = np.concatenate([np.full(self.n_joints, NAN), np.full(self.robot.links, c.wheel_cmd)])
        # The display needs a whole chain: a joint not read yet is drawn at its goal.
        shown = np.where(np.isfinite(pos), pos, goal_pos)
        row = log_row(c, snap.truth)
        fault = c.fault.message if c.fault else ""
        out = [
            Message(JOINT_STATES, JOINT_STATE_T, self._joint_state(t_ns, pos, vel, eff), t_ns),
            Message(JOINT_GOALS, JOINT_STATE_T, self._joint_state(t_ns, goal_pos, goal_vel, np.full(n, NAN)), t_ns),
            Message(TF, TF_T, {"transforms": self._transforms(
                t_ns, shown, c.height if math.isfinite(c.height) else c.odometry)}, t_ns),
            Message(HEIGHT, ARRAY_T, {
                "layout": {"dim": [{"label": ",".join(HEIGHT_FIELDS), "size": len(HEIGHT_FIELDS),
                                    "stride": len(HEIGHT_FIELDS)}], "data_offset": 0},
                "data": [c.height, c.height_sigma, c.range_height, c.odometry,
                         1.0 if c.height_source == "measured" else 0.0]}, t_ns),
            Message(PHASE, STRING_T, {"data": str(c.phase)}, t_ns),  # the plain name (PhaseName)
            Message(DIAGNOSTICS, DIAG_T, {"header": _header(t_ns), "status": [{
                "level": ERROR if fault else OK, "name": DIAG_NAME,
                "message": fault or str(c.phase), "hardware_id": self.robot.name,
                "values": [{"key": k, "value": _value(getattr(row, k))} for k in COLUMNS],
            }]}, t_ns),
        ]
        if c.grip is not None:
            k = len(GRIP_FIELDS)
            out.append(Message(GRIP, ARRAY_T, {
                "layout": {"dim": [{"label": ",".join(GRIP_FIELDS), "size": k, "stride": k}], "data_offset": 0},
                "data": [c.grip.normal_force, c.grip.pole_diameter, c.grip.carried_mass,
                         c.grip.torque_share, c.squeeze]}, t_ns))
        if snap.truth is not None:
            g = snap.truth
            out.append(Message(PLANT_STATE, JOINT_STATE_T, {
                "header": _header(t_ns, WORLD_FRAME), "name": ["coil_height", "coil_angle"],
                "position": [g.height, g.coil_angle], "velocity": [g.v_z, NAN], "effort": []}, t_ns))
            n_slip = len(PLANT_SLIP_FIELDS)
            out.append(Message(PLANT_SLIP, ARRAY_T, {
                "layout": {"dim": [{"label": ",".join(PLANT_SLIP_FIELDS), "size": n_slip, "stride": n_slip}],
                           "data_offset": 0},
                "data": [g.slip, g.slip_ratio, g.grip_margin]}, t_ns))
            if g.joint_torque is not None:
                out.append(Message(PLANT_TORQUES, JOINT_STATE_T, {
                    "header": _header(t_ns), "name": self.names[:self.n_joints], "position": [],
                    "velocity": [], "effort": np.asarray(g.joint_torque, dtype=float).ravel().tolist()}, t_ns))
        if snap.truth_frames is not None:
            f = snap.truth_frames
            out.append(Message(PLANT_POSES, POSES_T, {"header": _header(t_ns, WORLD_FRAME), "poses": [
                {"position": _xyz(MODEL_TO_WORLD @ f.midpoints[i]),
                 "orientation": _quat(quaternion(MODEL_TO_WORLD @ f.rotations[i]))}
                for i in range(len(f.midpoints))]}, t_ns))
        if self.simulated_time:
            out.append(Message(CLOCK, CLOCK_T, {"clock": _header(t_ns)["stamp"]}, t_ns))
        return out

    def _joint_state(self, t_ns: int, pos: np.ndarray, vel: np.ndarray, eff: np.ndarray) -> dict[str, Any]:
        return {"header": _header(t_ns), "name": self.names, "position": pos.tolist(),
                "velocity": vel.tolist(), "effort": eff.tolist()}

    def _transform(self, t_ns: int, parent: str, child: str, xyz: Any, rotation: dict[str, float]) -> dict[str, Any]:
        return {"header": _header(t_ns, parent), "child_frame_id": child,
                "transform": {"translation": _xyz(xyz), "rotation": rotation}}

    def _transforms(self, t_ns: int, q: np.ndarray, odometry: float) -> list[dict[str, Any]]:
        theta = odometry * self._rad_per_m
        c, s = math.cos(theta), math.sin(theta)
        screw = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])  # rotation θ about the pole's +y
        base_mid = screw @ self._base_midpoint + np.array([0.0, odometry, 0.0])
        out = [self._transform(t_ns, ODOM_FRAME, BASE_FRAME, MODEL_TO_WORLD @ base_mid,
                               _quat(quaternion(MODEL_TO_WORLD @ screw @ self._base_rotation)))]
        for j in self._moving:
            angle = q[self._index[j.mimic or j.name]]
            out.append(self._transform(t_ns, j.parent, j.child, j.origin, _axis_quaternion(j.axis, float(angle))))
        return out


def snapshot(c: Cycle, table: ServoTable, truth: GroundTruth | None = None,
             truth_frames: LinkFrames | None = None) -> Snapshot:
    """A Snapshot of this cycle: the telemetry copied, since the link keeps updating its table."""
    return Snapshot(c, tuple(table.servos.values()), truth, truth_frames)
