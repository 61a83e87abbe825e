"""The host's link to the bridge: one client over any pyserial port or URL.

    with BridgeClient.open("sim://") as link:          # or /dev/ttyUSB0, COM3, simavr://...
        link.configure()                               # servo table from the robot, if it differs
        link.update(joint_angles, wheel_speeds)        # rad (n-1, 3), rad/s (n,)
        states = link.read_telemetry()                 # list[ServoState], SI units
        link.hold()

Everything is single-threaded and takes its time from ``port.clock`` when the
port has one (``sim://`` runs on virtual time) and from the monotonic wall
clock otherwise; nothing else distinguishes a simulator from hardware.

Liveness. The bridge's failsafe stops the wheels when no valid frame arrives
for its watchdog time (250 ms by default). The client feeds it from the
caller's own loop: every call that sends a frame counts, and `poll()` or
`sleep()` send a HEARTBEAT when the link has been quiet for a fifth of the
watchdog. There is deliberately no background thread: a control loop that
hangs must let the failsafe trip. When nothing has been heard from the
bridge for `link_timeout`, `poll()` probes it with GET_STATUS; a probe (or
any request) that goes unanswered after its retries raises LinkLost.

Replies. Requests that need a reply are retried `retries` times; each try
waits for the frames' time on the wire at the port's baud rate (and, for
PASSTHROUGH and READ, the bus transactions at the bus baud) plus a fixed
`reply_margin` for USB and OS latency. NACKs raise BridgeNack; NACKs of
streamed motion messages arrive later and are raised by the next call.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import serial

from helisnake.errors import ConfigError
from helisnake.link import timing
from helisnake.link.clock import Clock, RealClock
from helisnake.link.errors import (BridgeNack, BridgeReset, HandshakeRefused, LinkError, LinkGarbled, LinkLost,
                                   ServoNoReply)
from helisnake.link.latency import check_latency_timer
from helisnake.link.telemetry import (BridgeStatus, RangeReading, ServoState, bridge_status, range_reading,
                                      servo_state)
from helisnake.link.transport import GARBLED_MIN, Capture, FrameTransport, Match, garbled_text
from helisnake.model.robot import Robot, default_robot
from helisnake.protocol import codec
from helisnake.protocol import spec
from helisnake.protocol.spec import Msg, NackReason, PassthroughResult
from helisnake.servo.dxl import dxl_bps
from helisnake.servo.mapping import goal_positions, joint_speed_command, wheel_commands

__all__ = ["BridgeClient", "BridgeConfig", "BridgeStatus", "DxlStatus", "Identity", "ServoState"]


# ---------------------------------------------------------------- values
@dataclass(frozen=True)
class Identity:
    """What the bridge said in IDENTIFY."""

    fw_version: tuple[int, int, int]
    spec_hash: int
    bus_baud: int            # Dynamixel baud value; bus_bps is the line rate
    watchdog: float          # s
    reset_cause: int
    n_joints: int
    n_wheels: int
    ids: tuple[int, ...]     # servo table: joint ids, then wheel ids

    @property
    def bus_bps(self) -> float:
        return dxl_bps(self.bus_baud)


@dataclass(frozen=True)
class BridgeConfig:
    """The bridge's stored configuration (CONFIG / CONFIG_INFO), SI where it has units."""

    bus_baud: int            # Dynamixel baud value
    watchdog: float          # s
    telemetry_mask: int      # bit i = servo table index i
    telemetry_period: float  # s, 0 = no background telemetry
    joint_speed: int         # DX-117 Moving Speed units used when a command carries none
    n_joints: int
    n_wheels: int
    ids: tuple[int, ...]


@dataclass(frozen=True)
class DxlStatus:
    """A servo's status packet relayed by PASSTHROUGH."""

    id: int
    error: int
    params: bytes
    packet: bytes




def _reply_name(m: spec.MessageSpec) -> str:
    """The message a request waits for: ACK, or its own reply message."""
    return "ACK" if m.reply == "ack" else m.reply


# ---------------------------------------------------------------- the client
class BridgeClient:
    """A session with the bridge over an open pyserial port (see the module docstring)."""

    def __init__(self, port: serial.SerialBase, robot: Robot | None = None, *,
                 spec_hash: int = spec.SPEC_HASH,
                 fw_version: tuple[int, int] = (spec.FW_VERSION_MAJOR, spec.FW_VERSION_MINOR),
                 retries: int = 3, reply_margin: float = 0.020, link_timeout: float = 0.5,
                 capture: Capture | None = None) -> None:
        self.port = port
        self.robot = robot if robot is not None else default_robot()
        self.clock: Clock = getattr(port, "clock", None) or RealClock()
        self.spec_hash = spec_hash
        self.fw_version = fw_version
        self.retries = retries
        self.reply_margin = reply_margin
        self.link_timeout = link_timeout
        self.identity: Identity | None = None
        self.status: BridgeStatus | None = None
        self.servos: dict[int, ServoState] = {}     # latest telemetry by table index
        self.failsafe_events = 0                    # unsolicited failsafe STATUS frames seen
        self.ranges: deque[RangeReading] = deque(maxlen=64)  # height sensor readings not yet taken
        self._t = FrameTransport(port, self.clock, self._dispatch, capture)
        self._heartbeat = 0.05
        self._nacks: list[BridgeNack] = []
        self._table_ok = False
        self._lost_before_reset = 0
        self.warning = check_latency_timer(str(port.port or ""))

    @classmethod
    def open(cls, url: str, robot: Robot | None = None, *, baudrate: int = spec.HOST_BAUD_DEFAULT,
             connect: bool = True, **kw: Any) -> BridgeClient:
        """Open `url` (a device path, COM port or pyserial URL) and, by default, shake hands."""
        try:
            port = serial.serial_for_url(url, baudrate=baudrate, timeout=0, write_timeout=None)
        except (serial.SerialException, ValueError) as e:
            raise LinkError(f"cannot open {url}: {e}") from e
        client = cls(port, robot, **kw)
        if connect:
            try:
                client.connect()
            except BaseException:
                port.close()
                raise
        return client

    def close(self) -> None:
        self.port.close()

    def __enter__(self) -> BridgeClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------ counters
    @property
    def frames_lost(self) -> int:
        """Bridge frames missing from the sequence numbers (a bridge restart renumbers
        its frames; the count carries over)."""
        return self._lost_before_reset + self._t.dec.frames_lost

    @property
    def counters(self) -> dict[str, int]:
        """Host-side receive counters: frames_ok, crc_errors, framing_errors, overruns, frames_lost."""
        return self._t.dec.counters()

    # ------------------------------------------------------------ handshake
    def connect(self) -> Identity:
        """HELLO → IDENTIFY. HandshakeRefused on a spec-hash or firmware-version mismatch."""
        self._t.restart()
        self._t.write(b"\x00")  # ends whatever partial frame the bridge holds
        self._nacks.clear()
        nack: list[BridgeNack] = []

        def done(frame: codec.Frame, m: codec.Message) -> bool:
            if m.name == "NACK" and m.msg_id == Msg.HELLO:
                if m.reason != NackReason.SPEC_MISMATCH:
                    raise BridgeNack.of(m.msg_id, m.reason, m.detail)
                nack.append(BridgeNack("spec mismatch", Msg.HELLO, m.reason, m.detail))
                return False  # IDENTIFY with the bridge's hash follows
            return m.name == "IDENTIFY"

        m = self._request("HELLO", done, self._reply_time("IDENTIFY"), spec_hash=self.spec_hash)
        ident = Identity((m.fw_major, m.fw_minor, m.fw_patch), m.spec_hash, m.bus_baud,
                         m.watchdog_ms / 1000.0, m.reset_cause, m.n_joints, m.n_wheels, tuple(m.ids))
        fw = ".".join(map(str, ident.fw_version))
        host_fw = ".".join(map(str, self.fw_version))
        if nack or ident.spec_hash != self.spec_hash:
            raise HandshakeRefused(
                f"protocol spec mismatch: bridge on {self.port.port} speaks spec hash "
                f"0x{ident.spec_hash:08X} (firmware {fw}), this host speaks 0x{self.spec_hash:08X} "
                f"({spec.SPEC_NAME} v{spec.SPEC_VERSION}); they were built from different "
                f"protocol/spec.toml: reflash the bridge (make flash) or install the matching host")
        major, minor = self.fw_version
        if ident.fw_version[0] != major or (major == 0 and ident.fw_version[1] != minor):
            raise HandshakeRefused(
                f"firmware version mismatch: bridge on {self.port.port} runs firmware {fw}, "
                f"this host needs {host_fw}.x: reflash the bridge (make flash)")
        self.identity = ident
        self._heartbeat = ident.watchdog / 5.0
        self._table_ok = ident.ids == self.robot.servo_ids
        return ident

    # ------------------------------------------------------------ configuration
    def configure(self, *, bus_baud: int | None = None, watchdog: float | None = None,
                  telemetry_mask: int = 0, telemetry_period: float = 0.0,
                  joint_speed: int = spec.JOINT_SPEED_DEFAULT,
                  return_delay: int = spec.RETURN_DELAY_DEFAULT, force: bool = False) -> bool:
        """Apply and save a CONFIG with the robot's servo table. Skipped (returns False) when
        the bridge already holds exactly this configuration (table, bus baud, watchdog, joint
        speed, telemetry), unless `force`. IDENTIFY does not carry the joint speed or the
        telemetry settings, so a matching IDENTIFY is confirmed with GET_CONFIG."""
        ident = self._need_session()
        ids = self.robot.servo_ids
        bus_baud = ident.bus_baud if bus_baud is None else bus_baud
        watchdog = ident.watchdog if watchdog is None else watchdog
        if (not force and ids == ident.ids and bus_baud == ident.bus_baud
                and math.isclose(watchdog, ident.watchdog)):
            stored = self.get_config()
            if (stored.joint_speed == joint_speed and stored.telemetry_mask == telemetry_mask
                    and math.isclose(stored.telemetry_period, telemetry_period, abs_tol=5e-4)):
                if self.get_status().config_unsaved:
                    self.request("SAVE_CONFIG")  # applied, but a reset would lose it
                return False
        n_j, n_w = self.robot.n_joint_servos, len(self.robot.wheel_indices)
        self.request("CONFIG", bus_baud=bus_baud, watchdog_ms=round(watchdog * 1000),
                     telemetry_mask=telemetry_mask, telemetry_period_ms=round(telemetry_period * 1000),
                     joint_speed=joint_speed, n_joints=n_j, n_wheels=n_w, return_delay=return_delay,
                     ids=list(ids))
        self.request("SAVE_CONFIG")  # CONFIG only applies it; the bridge writes only what differs
        self.identity = Identity(ident.fw_version, ident.spec_hash, bus_baud, watchdog,
                                 ident.reset_cause, n_j, n_w, ids)
        self._heartbeat = watchdog / 5.0
        self._table_ok = True
        return True

    def get_config(self) -> BridgeConfig:
        m = self.request("GET_CONFIG")
        return BridgeConfig(m.bus_baud, m.watchdog_ms / 1000.0, m.telemetry_mask,
                            m.telemetry_period_ms / 1000.0, m.joint_speed, m.n_joints, m.n_wheels,
                            tuple(m.ids))

    def get_status(self) -> BridgeStatus:
        self.request("GET_STATUS")
        assert self.status is not None
        return self.status

    # ------------------------------------------------------------ motion (streamed)
    def update(self, joint_angles: np.ndarray, wheel_speeds: np.ndarray | float) -> None:
        """Every servo in one frame (one SYNC_WRITE on the bus): joint angles (n-1, 3) rad
        in the robot's joint frame, wheel speeds (n,) or one value, rad/s."""
        self._check_table()
        goals = goal_positions(self.robot, np.asarray(joint_angles, dtype=float).reshape(-1, 3))
        wheels = np.broadcast_to(wheel_commands(self.robot, wheel_speeds), (self.robot.links,))
        self._t.send_payload(Msg.UPDATE, pack_update(goals.ravel(), wheels))

    def set_joints(self, joint_angles: np.ndarray, speed: float | None = None,
                   indices: Sequence[int] | None = None) -> None:
        """Goal angles (rad) for the joint servos at table `indices` (all when None);
        `speed` rad/s for all of them, or the configured default."""
        self._check_table()
        flat = np.asarray(joint_angles, dtype=float).ravel()
        if indices is None:
            goals = goal_positions(self.robot, flat.reshape(-1, 3)).ravel()
            indices = range(goals.size)
        else:
            full = np.zeros(self.robot.joint_ids.size)
            full[list(indices)] = flat
            goals = goal_positions(self.robot, full.reshape(-1, 3)).ravel()[list(indices)]
        fields: dict[str, Any] = {"mask": Robot.index_mask(indices), "goal": [int(g) for g in goals]}
        if speed is not None:
            fields.update(flags=1, speed=[joint_speed_command(self.robot, speed)] * len(fields["goal"]))
        self.send("SET_JOINTS", **fields)

    def set_wheels(self, wheel_speeds: np.ndarray | float, indices: Sequence[int] | None = None) -> None:
        """Wheel speeds rad/s for the wheels at wheel `indices` (all when None)."""
        self._check_table()
        cmds = np.broadcast_to(wheel_commands(self.robot, wheel_speeds), (self.robot.links,))
        idx = list(range(self.robot.links)) if indices is None else list(indices)
        self.send("SET_WHEELS", mask=Robot.index_mask(idx), speed=[int(cmds[i]) for i in idx])

    def drive(self, wheel_speed: float) -> None:
        """One speed (rad/s, + rolls along +x) for every wheel: the climb's one input.
        The wheel signs must agree, since DRIVE sends one register value to all."""
        self._check_table()
        signs = self.robot.wheel_signs
        if wheel_speed and not np.all(signs == signs[0]):
            raise ConfigError("drive(): wheel servos have mixed signs in the robot description; "
                              "use set_wheels() or update() instead")
        cmd = wheel_commands(self.robot, np.full(self.robot.links, wheel_speed))
        self.send("DRIVE", speed=int(cmd[0]))

    # ------------------------------------------------------------ requests
    def hold(self) -> None:
        """Safe state on a pole: wheels to 0, joints keep their goal; torque untouched. Waits for the ACK."""
        self.request("HOLD")

    def torque(self, enable: bool, indices: Sequence[int] | None = None) -> None:
        """Switch torque on or off for table `indices` (all servos when None). Waits for the ACK.
        Off drops a robot that hangs on a pole: only on explicit request."""
        self.request("TORQUE", enable=int(bool(enable)), mask=self._bridge_mask(indices))

    def read_telemetry(self, indices: Sequence[int] | None = None) -> list[ServoState]:
        """READ the servos at table `indices` (all when None) and wait for every TELEMETRY.
        A servo that did not answer comes back with answered=False."""
        ident = self._need_session()
        want = list(range(len(ident.ids))) if indices is None else sorted(set(indices))
        got: dict[int, ServoState] = {}
        rx0, junk0 = self._t.rx_bytes, self._t.undecoded()
        for _ in range(self.retries + 1):
            missing = [i for i in want if i not in got]
            if not missing:
                break
            t0 = self.clock.now()
            self.request("READ", mask=Robot.index_mask(missing))
            deadline = t0 + self._read_time(len(missing))

            def arrived(frame: codec.Frame, m: codec.Message) -> bool:
                if m.name == "TELEMETRY" and m.index in missing:
                    got[m.index] = self.servos[m.index]
                return all(i in got for i in missing)

            self._t.wait(arrived, deadline)
        lost = [i for i in want if i not in got]
        if lost and self._t.undecoded() - junk0 >= GARBLED_MIN:
            raise LinkGarbled(f"no telemetry for servo index(es) {lost}: " + garbled_text(
                self.port, self._t.undecoded() - junk0, self._t.rx_bytes - rx0))
        if lost:
            raise LinkLost(f"bridge on {self.port.port} did not deliver telemetry for servo "
                           f"index(es) {lost} after {self.retries + 1} READ attempts")
        return [got[i] for i in want]

    def request_telemetry(self, indices: Sequence[int] | None = None) -> None:
        """Start a READ without waiting: the TELEMETRY lands in `servos` as poll() sees it."""
        self.send("READ", mask=self._bridge_mask(indices))

    def passthrough(self, servo_id: int, instruction: int, params: bytes = b"",
                    baud: int | None = None) -> DxlStatus | None:
        """Relay one Dynamixel instruction; `baud` is a Dynamixel baud value (None: the
        bus baud). Returns the status packet, None when none is due (broadcast, or the
        status return level), ServoNoReply when the servo stays silent or garbles it."""
        bval = spec.PASSTHROUGH_BAUD_CONFIGURED if baud is None else baud
        if baud is not None:
            bus_value = baud
        else:   # the configured bus baud; before a handshake, the bridge's default
            bus_value = self.identity.bus_baud if self.identity else spec.BUS_BAUD_DEFAULT
        bps = dxl_bps(bus_value)
        bus_s = timing.passthrough_bus_time(instruction, params, bus_value)
        m = self.request("PASSTHROUGH", extra=bus_s, baud=bval, id=servo_id,
                         instruction=instruction, params=list(params))
        result, pkt = m.result, bytes(m.packet)
        if result == PassthroughResult.NO_REPLY_EXPECTED:
            return None
        if result == PassthroughResult.TIMEOUT:
            raise ServoNoReply(f"servo id {servo_id} did not answer at {bps:.0f} bit/s "
                               f"(no status packet within the bridge's reply timeout)")
        if result == PassthroughResult.BAD_CHECKSUM or len(pkt) < 6:
            raise ServoNoReply(f"servo id {servo_id}: status packet with a bad checksum "
                               f"({pkt.hex(' ')}); two servos with one id, or a baud mismatch?")
        return DxlStatus(pkt[2], pkt[4], pkt[5:-1], pkt)

    def enter_bootloader(self) -> None:
        """Hand the bridge to its bootloader. Only at a standstill: hold() first (its ACK
        means the stop has reached the bus). BridgeNack MOVING or BUSY otherwise, and
        NO_BOOTLOADER from a bridge without one (helisnake firmware update uses this)."""
        self.request("ENTER_BOOTLOADER")

    # ------------------------------------------------------------ liveness
    def poll(self) -> None:
        """Handle what has arrived, feed the bridge's watchdog, probe a quiet bridge.
        Raises a pending BridgeNack of a streamed message, or LinkLost."""
        self._t.pump(None)
        now = self.clock.now()
        if now - self._t.last_rx >= self.link_timeout:
            self.request("GET_STATUS")  # raises LinkLost when unanswered
        elif now - self._t.last_tx >= self._heartbeat:
            self._t.send_payload(Msg.HEARTBEAT, b"")
        self._raise_nacks()

    def sleep(self, seconds: float) -> None:
        """Let `seconds` pass on the client's clock while keeping the link alive."""
        end = self.clock.now() + seconds
        while True:
            self.poll()
            left = end - self.clock.now()
            if left <= 0:
                return
            self.clock.sleep(min(left, self._heartbeat))

    # ------------------------------------------------------------ generic messages
    def send(self, msg: str, **fields: Any) -> int:
        """Send any to-bridge message without waiting; returns its sequence number.
        One that needs a session (spec.toml `session`) is refused before a connect()."""
        m = codec.message_spec(msg)
        if m.session:
            self._need_session()
        try:
            payload = codec.encode_payload(m.id, **fields)
        except codec.ProtocolError as e:
            raise LinkError(f"cannot send {m.name}: {e}") from e
        return self._t.send_payload(m.id, payload)

    def request(self, msg: str, extra: float = 0.0, **fields: Any) -> codec.Message:
        """Send a message that expects a reply (ACK, or its reply message), with retries.
        `extra` adds time (s) the bridge needs before it can answer."""
        m = codec.message_spec(msg)
        if m.reply in ("none", "nack"):
            raise LinkError(f"{m.name} gets no reply; use send()")
        return self._request(m.name, None, self._reply_time(_reply_name(m)) + extra, **fields)

    # ------------------------------------------------------------ internals
    def _need_session(self) -> Identity:
        if self.identity is None:
            raise LinkError("no session: call connect() first")
        return self.identity

    def _bridge_mask(self, indices: Sequence[int] | None) -> int:
        """Mask of table `indices`; None: every servo of the bridge's table."""
        return Robot.index_mask(range(len(self._need_session().ids)) if indices is None else indices)

    def _check_table(self) -> None:
        ident = self._need_session()
        if not self._table_ok:
            raise ConfigError(
                f"the bridge's servo table {list(ident.ids)} is not the robot's "
                f"{list(self.robot.servo_ids)} ({self.robot.source}); call configure() first")

    def _reply_time(self, reply: str) -> float:
        return timing.reply_time(reply, self.port.baudrate, self.reply_margin)

    def _read_time(self, n: int) -> float:
        return timing.read_time(n, self._need_session().bus_bps, self.port.baudrate, self.reply_margin)

    def _request(self, name: str, done: Match | None, timeout: float, **fields: Any) -> codec.Message:
        m = codec.message_spec(name)
        reply = _reply_name(m)
        rx0, junk0 = self._t.rx_bytes, self._t.undecoded()
        for _ in range(self.retries + 1):
            seq = self.send(name, **fields)
            reset = []

            def match(frame: codec.Frame, msg: codec.Message) -> bool:
                if msg.name in ("ACK", "NACK") and msg.seq == seq and msg.msg_id == m.id:
                    if msg.name == "ACK":
                        return True
                    if msg.reason == NackReason.NO_SESSION and self.identity is not None:
                        reset.append(msg)
                        return True
                    if done is None:
                        raise BridgeNack.of(m.id, msg.reason, msg.detail)
                elif msg.name == "ACK" and done is None:
                    return False  # a late ACK of an earlier try or request answers nothing here
                return done(frame, msg) if done else msg.name == reply

            got = self._t.wait(match, self.clock.now() + timeout)
            if reset:
                self._reopen()  # the bridge restarted: new session, then this request again
                continue
            if got is not None:
                return got
        tries = f"no {reply} to {m.name} after {self.retries + 1} tries of {timeout * 1000:.0f} ms each"
        junk = self._t.undecoded() - junk0
        if junk >= GARBLED_MIN:
            raise LinkGarbled(f"{tries}: " + garbled_text(self.port, junk, self._t.rx_bytes - rx0))
        raise LinkLost(f"bridge on {self.port.port} is silent: {tries}; check power, "
                       f"cable and baud rate ({self.port.baudrate} bit/s)")

    def _dispatch(self, frame: codec.Frame, msg: codec.Message, now: float) -> bool:
        """Keep the latest telemetry and status; collect NACKs of streamed messages.
        Returns whether the message goes on to the inbox that requests wait on."""
        name = msg.name
        if name == "TELEMETRY":
            ident = self.identity
            n_j = ident.n_joints if ident else self.robot.n_joint_servos
            self.servos[msg.index] = servo_state(self.robot, msg, n_j, now)
        elif name == "RANGE":
            self.ranges.append(range_reading(msg, now))
            return False
        elif name == "STATUS":
            s = bridge_status(msg, now)
            if s.failsafe and (self.status is None or s.failsafes > self.status.failsafes):
                self.failsafe_events += 1
            self.status = s
        elif name == "NACK" and codec.message_spec(msg.msg_id).reply == "nack":
            self._nacks.append(BridgeNack.of(msg.msg_id, msg.reason, msg.detail))
            return False
        return True

    def _raise_nacks(self) -> None:
        if not self._nacks:
            return
        first, self._nacks = self._nacks[0], []
        if first.reason == NackReason.NO_SESSION and self.identity is not None:
            ident = self._reopen()
            raise BridgeReset(f"bridge on {self.port.port} restarted (reset cause 0x{ident.reset_cause:02X}) "
                              f"and dropped the commands sent since; a new session is open")
        raise first

    def _reopen(self) -> Identity:
        """A new session after a bridge restart, keeping the host-side counters."""
        lost = self._t.dec.frames_lost
        ident = self.connect()
        self._lost_before_reset += lost
        return ident


def pack_update(goals: np.ndarray, wheels: np.ndarray) -> bytes:
    """UPDATE payload (n_joints, n_wheels, goals u16..., speeds u16...) from range-checked
    values, in one numpy call: the climb sends one per cycle. Byte-equal to the generated
    encoder's (tests/link/test_pack.py)."""
    body = np.concatenate((goals, wheels)).astype("<u2").tobytes()
    return bytes((goals.size, wheels.size)) + body
