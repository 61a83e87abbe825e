"""The twin: the robot on its pole as a MuJoCo rigid-body simulation, behind the virtual servos.

Installed as a bus stepper (sim.bus.VirtualBus.steppers), like the kinematic
plant. Each call advances the physics in fixed steps to the bus time; at every
step the servo laws (servos.py) turn the register image (Goal Position, Moving
Speed, Compliance 26–29, Punch, Torque Limit, Torque Enable) into actuator
torques, and after the batch Present Position, Speed and Load are written back
from the physics state. The world's robot (its wiring signs and offsets, its
masses) is the one this twin was built with, never the controller's.

Placement ("as a person would hold it"): until released, the robot is in the
person's hands: the physics does not run and the joint servos move on their own
kinematic model, as on the bench. The person lets go when the shape the joints
hold is a coil that touches the pole (its nearest wheel at or inside the
surface: the grip's squeeze has begun), or when the goals have stood still for
RELEASE_STEADY_S with the joints coiled (a coil too loose for the pole is let
go too, and falls). At
release the coil is placed with its screw axis on the pole axis, link 0 at
coil angle 0, PLACE_HEIGHT up, every joint at the angle its servo reports. The
hands still carry the weight while the grip's squeeze builds; once the wheels
press hard enough for friction to carry HOLD_FACTOR times the weight (μ·ΣN ≥
HOLD_FACTOR·m·g), or the goals have stood still for WEIGHT_STEADY_S, gravity
is ramped in over GRAVITY_RAMP_S, as the hands take their support away. A person
waits for the grip to be done: a closed-loop grip (controller/squeeze.py) tightens
its goals by a position unit every 0.2–1 s, so goals still for half a second are not
yet a finished grip; still for WEIGHT_STEADY_S they are (the grip felt and sufficient,
or a grip that will not get there: its coil is let go too, and slides).
Told (`await_word`, as `helisnake climb` does), the hands do what a person told by the
climb does: they carry the weight until the grip phase reports the grip felt and
sufficient (`let_go`), whatever the goals do or the contacts press, and they put a coil on
the pole only when it touches it or on the word (a closing by feel pauses: still goals are no
sign); never told, they never let go (a refused pole, a grip that did not reach its need:
the robot stays held).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from helisnake.model.kinematics import forward_kinematics
from helisnake.model.robot import AXES, Robot
from helisnake.servo.compliance import ComplianceLaw
from helisnake.servo.dxl import (CCW_LIMIT, CCW_MARGIN, CCW_SLOPE, CW_LIMIT, CW_MARGIN, CW_SLOPE,
                                 GOAL_POSITION, MOVING_SPEED, POSITION_UNITS, PUNCH, TORQUE_ENABLE,
                                 TORQUE_FULL_SCALE, TORQUE_LIMIT, register_width)
from helisnake.servo.mapping import POSITION_CENTRE, UNITS_PER_RAD
from helisnake.sim.bus import VirtualBus
from helisnake.sim.physics import servos as law
from helisnake.model import thermal
from helisnake.sim.physics.heat import Heat
from helisnake.sim.physics.mjcf import GRAVITY, Names, scene_model
from helisnake.sim.physics.tuning import CONTACT_TIME, TIMESTEP, Tuning
from helisnake.sim.physics.pole import Pole
from helisnake.sim.plant import place_on_pole
from helisnake.sim.servo import VirtualServo

RELEASE_STEADY_S = 0.5  # s of unchanged goals after which a coiled robot is let go anyway
PLACE_HEIGHT = 0.15  # m, link 0's contact point above the floor at release
GRAVITY_RAMP_S = 0.5  # s over which gravity is ramped in
RELEASE_CHECK_S = 0.02  # s between looks at the held shape (a person is slower than that)
HOLD_FACTOR = 1.5  # the hands let the weight go once friction could carry this many times it
WEIGHT_STEADY_S = 1.2  # s of unchanged goals after which the hands let the weight go anyway
# Told to wait for the word, the hands also steady the coil, as a person's do: a damper on the
# base link's free motion (N·s/m, N·m·s/rad) until let go. Without it a coil in no gravity floats
# and a stiff squeeze (slope 4) rings on the pole at 23–75 N, where with the hands it settles.
HANDS_DAMPING = (300.0, 30.0)
# helisnake's frames have the pole along y; the twin's world has it along z (up)
TO_WORLD = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])

# The register spans the servo laws read, [start, end) addresses: angle limits to Torque Limit,
# and Punch. Two spans, so that the present values between them (rewritten after every
# batch) do not count as a change of the image.
REGISTER_SPANS = ((CW_LIMIT, TORQUE_LIMIT + register_width(TORQUE_LIMIT)), (PUNCH, PUNCH + register_width(PUNCH)))

Index = slice | np.ndarray  # into qpos, qvel, ctrl, ...: a slice where the addresses run consecutively


@dataclass(frozen=True)
class Addresses:
    """Where the robot's parts sit in the compiled model's arrays. Joint entries are in the
    servo table's order (joint by joint, AXES order), axle entries link by link."""

    joint_qpos: Index  # each joint servo's hinge angle
    joint_dof: Index  # its velocity and damping
    joint_actuator: Index  # its motor
    axle_qpos: Index  # each link's axle angle
    axle_dof: Index  # its velocity
    axle_actuator: Index  # its velocity actuator (the wheel servo's speed loop)
    base_body: int  # link 0, the free body the robot's ground truth is measured on
    pole_geom: int
    wheel_geoms: frozenset[int]  # the wheels' contact geoms

    @classmethod
    def of(cls, m: mujoco.MjModel, robot: Robot) -> Addresses:
        joints = [Names.joint(k, a) for k in range(robot.links - 1) for a in AXES]
        axles = [Names.axle(i) for i in range(robot.links)]
        return cls(
            joint_qpos=_index([m.jnt_qposadr[m.joint(n).id] for n in joints]),
            joint_dof=_index([m.jnt_dofadr[m.joint(n).id] for n in joints]),
            joint_actuator=_index([m.actuator(n).id for n in joints]),
            axle_qpos=_index([m.jnt_qposadr[m.joint(n).id] for n in axles]),
            axle_dof=_index([m.jnt_dofadr[m.joint(n).id] for n in axles]),
            axle_actuator=_index([m.actuator(n).id for n in axles]),
            base_body=m.body(Names.link(0)).id,
            pole_geom=m.geom(Names.POLE).id,
            wheel_geoms=frozenset(m.geom(Names.wheel(i, j)).id for i in range(robot.links)
                                  for j in range(robot.wheels_per_link)))


@dataclass(frozen=True)
class Wiring:
    """The world's robot's servo wiring, flattened to the servo table's order: servo angle =
    sign · joint angle + offset (rad)."""

    joint_sign: np.ndarray
    joint_offset: np.ndarray
    wheel_sign: np.ndarray

    @classmethod
    def of(cls, robot: Robot) -> Wiring:
        return cls(robot.joint_signs.ravel(), robot.joint_offsets.ravel(), robot.wheel_signs.copy())

    def units(self, q: np.ndarray) -> np.ndarray:
        """Joint angles (rad, the joints' frame) to servo position units."""
        return POSITION_CENTRE + (self.joint_sign * q + self.joint_offset) * UNITS_PER_RAD

    def angles(self, units: np.ndarray) -> np.ndarray:
        """Servo position units back to joint angles (rad)."""
        return self.joint_sign * ((units - POSITION_CENTRE) / UNITS_PER_RAD - self.joint_offset)


@dataclass(frozen=True)
class Drive:
    """What one register image asks of the actuators (see servos.py), set up once per image."""

    goal: np.ndarray  # units, each joint's Goal Position inside its angle limits
    stride: np.ndarray  # units the joint's profile may move per physics step
    compliance: ComplianceLaw  # the joints' duty from their position error
    joint_stall: np.ndarray  # N·m, the joints' stall torque in the joints' frame (signed)
    joint_torque_limit: np.ndarray  # registers, Torque Limit (0 with torque off)
    wheel_torque_limit: np.ndarray
    wheel_speed: np.ndarray  # rad/s, each wheel's commanded speed in the joints' frame


@dataclass(frozen=True)
class TwinState:
    """Ground truth of the twin at one instant (controller.recorder.GroundTruth). SI units."""

    t: float  # s, bus time
    released: bool  # the person has let go
    height: float  # m, rise of the robot's centre of mass since release
    v_z: float  # m/s, its vertical speed
    coil_angle: float  # rad, turn of link 0 about the pole axis since release
    slip: float  # m/s, RMS tangential velocity of the wheels' material points at their pole contacts
    slip_ratio: float  # slip / mean wheel rolling speed (0 when the wheels stand still)
    joint_torque: np.ndarray  # (n-1, 3) N·m at each joint servo's output (roll, pitch, yaw)
    wheel_torque: np.ndarray  # (n,) N·m at each wheel servo's output
    normal_force: float  # N, total wheel–pole normal force
    grip_margin: float  # 1 − Σ|f_t| / (μ Σ f_n) over wheel–pole contacts; 0: no grip; NaN before release
    winding_c: np.ndarray | None = None  # (n_servos,) °C, each servo's winding, table order
    case_c: np.ndarray | None = None  # (n_servos,) °C, its case (what Present Temperature reads)
    supply_v: float = math.nan  # V at the servos (the battery's terminal voltage)
    torque_off: tuple[int, ...] = ()  # table indices of servos an alarm has shut down


class Twin:
    """The stepper; see the module docstring. `state` is the ground truth now: reading it
    changes nothing, so how often it is read does not matter."""

    def __init__(self, robot: Robot, pole: Pole, bus: VirtualBus, mass_scale: float = 1.0,
                 timestep: float = TIMESTEP, ambient: float = thermal.DEFAULT_AMBIENT_C,
                 battery: thermal.BatterySpec = thermal.BatterySpec(), tuning: Tuning | None = None) -> None:
        self.robot, self.pole, self.bus = robot, pole, bus
        self.tuning = tuning = tuning or Tuning(step=timestep)
        timestep = tuning.step
        self.heat = Heat(robot.n_servos, ambient, battery)
        self.model = m = scene_model(robot, pole, mass_scale=mass_scale, timestep=timestep)
        if tuning.contact_time != CONTACT_TIME:
            m.geom_solref[:, 0] = tuning.contact_time
        self.data = mujoco.MjData(m)
        self.timestep = timestep
        self.at = at = Addresses.of(m, robot)
        self.wiring = Wiring.of(robot)
        self.mass = float(m.body_subtreemass[at.base_body])
        self._damping = m.dof_damping[at.joint_dof].copy()
        self._anchor = np.zeros(robot.links)  # rad, where each wheel's gearbox is stuck
        self._wheel_motor = np.zeros(robot.links)
        servos = [bus.servo(i) for i in robot.servo_ids]
        self.joint_servos: list[VirtualServo] = servos[:robot.n_joint_servos]
        self.wheel_servos: list[VirtualServo] = [servos[i] for i in robot.wheel_indices]
        self._servos = servos
        self._report_heat()
        self.t = 0.0  # s, the bus time reached
        self.released_at: float | None = None
        self._ramp_from: float | None = None  # when gravity started to come in
        self._on_word = False  # the hands wait to be told (await_word) ...
        self._told = False  # ... and have been (let_go)
        self._t_phys = 0.0
        self._goals_seen: tuple | bytes | None = None
        self._goals_since = 0.0
        self._setpoint = np.zeros(robot.n_joint_servos)  # units, each joint's profile position
        self._z0 = 0.0
        self._coil_angle = 0.0  # rad, link 0's turn about the pole since release, unwrapped
        self._coil_bearing = 0.0  # rad, link 0's bearing from the pole axis, in (−π, π]
        self._state: TwinState | None = None
        self._image = b""
        self._drive: Drive | None = None
        self._next_look = 0.0
        self._force6 = np.zeros(6)  # scratch for mj_contactForce
        self._velocity6 = np.zeros(6)  # scratch for mj_objectVelocity
        m.opt.gravity[:] = 0.0

    # ------------------------------------------------------------ stepping
    def __call__(self, dt: float) -> None:
        t_end = self.t + dt
        if self.released_at is None:
            self.heat.step(dt, np.zeros(len(self._servos)), np.zeros(len(self._servos)))
            self._report_heat()
            self.t = t_end
            if t_end >= self._next_look:
                self._next_look = t_end + RELEASE_CHECK_S
                self._maybe_release()
            return
        self._read_registers()
        d, m, ts = self.data, self.model, self.timestep
        if self._ramp_from is None and self._on_word:
            if self._told:
                self._ramp_from = self.t
                self.model.dof_damping[0:6] = 0.0  # the hands are off
        elif self._ramp_from is None:
            goals = self._drive.goal.tobytes()
            if goals != self._goals_seen:
                self._goals_seen, self._goals_since = goals, self.t
            elif self.t - self._goals_since >= WEIGHT_STEADY_S:
                self._ramp_from = self.t
            if self._ramp_from is None and \
                    self.pole.mu * self.state.normal_force >= HOLD_FACTOR * self.mass * GRAVITY:
                self._ramp_from = self.t
        stepped = False
        while self._t_phys + ts <= t_end + 1e-12:
            stepped = True
            ramp = -1.0 if self._ramp_from is None else (self._t_phys - self._ramp_from) / GRAVITY_RAMP_S
            if ramp < 1.0:
                m.opt.gravity[2] = -GRAVITY * max(ramp, 0.0)
            elif m.opt.gravity[2] != -GRAVITY:
                m.opt.gravity[2] = -GRAVITY
            self._control(ts)
            mujoco.mj_step(m, d)
            self._t_phys += ts
        self._heat_step(t_end - self.t)
        self.t = t_end
        if stepped:  # otherwise the physics state, and so every present value, is unchanged
            self._follow_coil_angle()
            self._write_present()

    def _heat_step(self, dt: float) -> None:
        """Heat every servo by the torque it delivers over dt, drain the battery, and report
        the case temperature and the supply as the servos' present values."""
        r, d, at = self.robot, self.data, self.at
        joint, wheel = self._joint_torques(), self._wheel_torques()
        load = np.concatenate([joint / r.joint_stall_torque, wheel / r.wheel_stall_torque])
        out = np.concatenate([joint * d.qvel[at.joint_dof], wheel * d.qvel[at.axle_dof]])
        self.heat.step(dt, load, out)
        self._report_heat()

    def _report_heat(self) -> None:
        for s, tc in zip(self._servos, self.heat.case.tolist(), strict=True):
            s.temperature_c = tc
            s.supply_v = self.heat.voltage

    def _follow_coil_angle(self) -> None:
        """Unwrap link 0's bearing about the pole into the coil angle. Done at every batch (a few
        ms: far less than half a turn), so the angle is a function of the run, not of the reads."""
        x0 = self.data.xpos[self.at.base_body]
        bearing = math.atan2(x0[1], x0[0])
        self._coil_angle += (bearing - self._coil_bearing + math.pi) % (2 * math.pi) - math.pi
        self._coil_bearing = bearing

    def _read_registers(self) -> None:
        """The registers the laws use, as the servos hold them now (read at every bus event:
        a write or a shutdown may have changed them)."""
        n_j = len(self.joint_servos)
        image = b"".join(s.settings(a, b - a) for s in self.joint_servos + self.wheel_servos
                         for a, b in REGISTER_SPANS)
        if image == self._image:
            return
        self._image = image
        table = np.frombuffer(image, dtype=np.uint8).reshape(len(self.joint_servos) + len(self.wheel_servos),
                                                             -1).astype(float)

        def reg(addr: int) -> np.ndarray:
            column = 0
            for a, b in REGISTER_SPANS:
                if a <= addr < b:
                    i = column + addr - a
                    return table[:, i] + 256.0 * table[:, i + 1] if register_width(addr) == 2 else table[:, i]
                column += b - a
            raise KeyError(addr)

        on = reg(TORQUE_ENABLE)
        tl = reg(TORQUE_LIMIT) * on
        speed = reg(MOVING_SPEED)
        tl_j = tl[:n_j]
        self._drive = Drive(
            goal=np.clip(reg(GOAL_POSITION), reg(CW_LIMIT), reg(CCW_LIMIT))[:n_j],
            stride=law.profile_stride(speed[:n_j], self.robot.joint_max_speed, self.timestep),
            compliance=ComplianceLaw(self.tuning.margin * reg(CW_MARGIN)[:n_j],
                                     self.tuning.margin * reg(CCW_MARGIN)[:n_j], reg(CW_SLOPE)[:n_j],
                                     reg(CCW_SLOPE)[:n_j], self.tuning.punch * reg(PUNCH)[:n_j], tl_j),
            joint_stall=self.wiring.joint_sign * self.robot.joint_stall_torque,
            joint_torque_limit=tl_j, wheel_torque_limit=tl[n_j:],
            wheel_speed=self.wiring.wheel_sign * law.signed_speed(speed[n_j:].astype(np.int64)) * on[n_j:])

    def _control(self, ts: float) -> None:
        """Actuator torques for the next step of ts s from the register image (see servos.py)."""
        d, r, at, drive = self.data, self.robot, self.at, self._drive
        volts = self.heat.torque_scale  # stall torque and no-load speed follow the supply
        self._setpoint = law.profile_step(self._setpoint, drive.goal, drive.stride)
        d.ctrl[at.joint_actuator] = volts * drive.joint_stall * drive.compliance.duty(
            self._setpoint - self.wiring.units(d.qpos[at.joint_qpos]))
        w = d.qvel[at.axle_dof]
        # the motor is symmetric, so its envelope has the same form in the joints' frame
        lo, hi = law.wheel_envelope(w, volts * r.wheel_stall_torque, volts * r.wheel_no_load_speed,
                                    drive.wheel_torque_limit)
        # A torque outside the envelope is kept in by moving the loop's setpoint, not by
        # clamping its force: a clamp would break the implicit step's derivative.
        self._wheel_motor = np.clip(law.WHEEL_KV * (drive.wheel_speed - w), lo, hi)
        hold, self._anchor = law.gearbox_hold(self._anchor, d.qpos[at.axle_qpos], r.wheel_holding_friction)
        d.ctrl[at.axle_actuator] = w + (self._wheel_motor + hold) / law.WHEEL_KV

    def _joint_torques(self) -> np.ndarray:
        """N·m at each joint's output, the joints' frame: the duty's torque less the back-EMF."""
        d = self.data
        return d.ctrl[self.at.joint_actuator] - self._damping * d.qvel[self.at.joint_dof]

    def _wheel_torques(self) -> np.ndarray:
        """N·m the wheel motors give, the joints' frame (the gearbox friction is not theirs)."""
        return self._wheel_motor.copy()

    def _write_present(self) -> None:
        d, r, at, wiring = self.data, self.robot, self.at, self.wiring
        p = wiring.units(d.qpos[at.joint_qpos])
        speed = wiring.joint_sign * d.qvel[at.joint_dof] / law.RAD_S_PER_UNIT
        cap = self._drive.joint_torque_limit / TORQUE_FULL_SCALE
        # Present Load is the servo's output duty: a share of the stall torque at this supply
        volts = self.heat.torque_scale
        load = np.clip(wiring.joint_sign * self._joint_torques() / (volts * r.joint_stall_torque), -cap, cap)
        for s, pos, v, f in zip(self.joint_servos, p.tolist(), speed.tolist(), load.tolist(), strict=True):
            s.position = min(max(pos, 0.0), POSITION_UNITS - 1.0)
            s.speed = v
            s.external_load = f
        wp = (POSITION_CENTRE + wiring.wheel_sign * d.qpos[at.axle_qpos] * UNITS_PER_RAD) % POSITION_UNITS
        ws = wiring.wheel_sign * d.qvel[at.axle_dof] / law.RAD_S_PER_UNIT
        # the duty is computed at the step's supply, which sags a little before it is reported
        wcap = self._drive.wheel_torque_limit / TORQUE_FULL_SCALE
        wl = np.clip(wiring.wheel_sign * self._wheel_torques() / (volts * r.wheel_stall_torque), -wcap, wcap)
        for s, pos, v, f in zip(self.wheel_servos, wp.tolist(), ws.tolist(), wl.tolist(), strict=True):
            s.position = pos
            s.speed = v
            s.external_load = f

    # ------------------------------------------------------------ placement
    def joint_angles_reported(self) -> np.ndarray:
        """(n-1, 3) rad: what the joint servos report, read through the world's wiring."""
        return self.wiring.angles(np.array([s.position for s in self.joint_servos])).reshape(-1, 3)

    def _maybe_release(self) -> None:
        self._look(place_anyway=False)

    def _look(self, place_anyway: bool) -> None:
        goals = tuple(s.get(GOAL_POSITION) for s in self.joint_servos)
        if goals != self._goals_seen:
            self._goals_seen, self._goals_since = goals, self.t
        q = self.joint_angles_reported()
        r = self.robot
        placed = place_on_pole(forward_kinematics(np.eye(3), np.zeros(3), q, r.link_length), r.wheel_offset)
        if placed is None:
            return
        c = placed.contacts(r.wheel_offset)
        gap = float(np.min(np.hypot(c[:, 0], c[:, 2]))) - self.pole.radius_at(PLACE_HEIGHT)
        # waiting for the word, a person holds a loose coil where it is (a closing by feel pauses)
        still = not self._on_word and self.t - self._goals_since >= RELEASE_STEADY_S
        if gap <= 0.0 or place_anyway or still:
            self.release(placed, q)

    def await_word(self) -> None:
        """From now on the hands carry the weight, and steady the coil, until `let_go`, not by
        their own rules."""
        self._on_word = True
        self.model.dof_damping[0:3] = HANDS_DAMPING[0]
        self.model.dof_damping[3:6] = HANDS_DAMPING[1]

    def let_go(self) -> None:
        """The grip is reported felt and sufficient: the hands take their support away (a coil
        not on the pole yet is put on it first, and falls if it does not hold)."""
        self._told = True
        if self.released_at is None:
            self._look(place_anyway=True)

    def release(self, placed, q: np.ndarray) -> None:
        """Put the coil `placed` (helisnake frames, pole along y) on the pole and let go."""
        m, d, at = self.model, self.data, self.at
        rot = TO_WORLD @ placed.rotations[0]
        pos = TO_WORLD @ placed.midpoints[0] + np.array([0.0, 0.0, PLACE_HEIGHT])
        d.qpos[0:3] = pos
        mujoco.mju_mat2Quat(d.qpos[3:7], rot.ravel())
        d.qpos[at.joint_qpos] = q.ravel()
        d.qpos[at.axle_qpos] = 0.0
        self._anchor[:] = 0.0
        d.qvel[:] = 0.0
        mujoco.mj_forward(m, d)
        self.released_at = self._t_phys = self.t
        self._setpoint = self.wiring.units(q.ravel())
        self._goals_seen = None
        for s in self.joint_servos + self.wheel_servos:
            s.plant_driven = True
        self._z0 = float(d.subtree_com[at.base_body][2])
        self._coil_bearing = math.atan2(pos[1], pos[0])
        self._coil_angle = 0.0

    # ------------------------------------------------------------ ground truth
    @property
    def state(self) -> TwinState:
        """The ground truth at self.t, measured once per instant (the physics does not change
        between steps, so neither does it)."""
        if self._state is None or self._state.t != self.t:
            self._state = self._measure()
        return self._state

    def _measure(self) -> TwinState:
        """Reads the physics state; writes only derived quantities (subtree velocities) and scratch."""
        r = self.robot
        n = r.links
        if self.released_at is None:
            return TwinState(self.t, False, 0.0, 0.0, 0.0, 0.0, 0.0, np.zeros((n - 1, 3)),
                             np.zeros(n), 0.0, math.nan, **self._heat_state())
        m, d, at = self.model, self.data, self.at
        mujoco.mj_subtreeVel(m, d)
        f6, v6 = self._force6, self._velocity6
        slip2, count, fn, ft = 0.0, 0, 0.0, 0.0
        for i in range(d.ncon):
            con = d.contact[i]
            g1, g2 = int(con.geom1), int(con.geom2)
            wheel = g2 if g1 == at.pole_geom else g1 if g2 == at.pole_geom else -1
            if wheel not in at.wheel_geoms:
                continue
            mujoco.mj_contactForce(m, d, i, f6)
            fn += f6[0]
            ft += math.hypot(f6[1], f6[2])
            mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_GEOM, wheel, v6, 0)
            wx, wy, wz, vx, vy, vz = v6.tolist()
            rx, ry, rz = (con.pos - d.geom_xpos[wheel]).tolist()
            vx, vy, vz = vx + wy * rz - wz * ry, vy + wz * rx - wx * rz, vz + wx * ry - wy * rx
            nx, ny, nz = con.frame[:3].tolist()
            vn = vx * nx + vy * ny + vz * nz
            slip2 += vx * vx + vy * vy + vz * vz - vn * vn
            count += 1
        slip = math.sqrt(slip2 / count) if count else 0.0
        rolling = float(np.mean(np.abs(d.qvel[at.axle_dof]))) * r.wheel_radius
        margin = 1.0 - ft / (self.pole.mu * fn) if fn > 1e-9 and self.pole.mu > 0 else 0.0
        return TwinState(
            t=self.t, released=True,
            height=float(d.subtree_com[at.base_body][2]) - self._z0,
            v_z=float(d.subtree_linvel[at.base_body][2]),
            coil_angle=self._coil_angle, slip=slip, slip_ratio=slip / rolling if rolling > 1e-9 else 0.0,
            joint_torque=self._joint_torques().reshape(-1, 3).copy(),
            wheel_torque=self._wheel_torques(),
            normal_force=fn, grip_margin=margin, **self._heat_state())

    def _heat_state(self) -> dict:
        h = self.heat
        off = tuple(i for i, s in enumerate(self._servos) if s.shut_down)
        return {"winding_c": h.winding.copy(), "case_c": h.case.copy(), "supply_v": h.voltage, "torque_off": off}


def _index(addresses: list[int]) -> Index:
    """A slice when the addresses run consecutively (either way), so that reading qpos, qvel
    and ctrl takes views instead of copies at every step; otherwise an index array."""
    a = [int(x) for x in addresses]
    step = a[1] - a[0] if len(a) > 1 else 1
    if step in (1, -1) and all(b - x == step for x, b in zip(a, a[1:])):
        stop = a[-1] + step
        return slice(a[0], None if stop < 0 else stop, step)
    return np.array(a)


def install(bus: VirtualBus, robot: Robot, pole: Pole, mass_scale: float = 1.0,
            ambient: float = thermal.DEFAULT_AMBIENT_C,
            battery: thermal.BatterySpec = thermal.BatterySpec(), tuning: Tuning | None = None) -> Twin:
    """Put a twin on `bus` and return it."""
    twin = Twin(robot, pole, bus, mass_scale, ambient=ambient, battery=battery, tuning=tuning)
    bus.steppers.append(twin)
    return twin
