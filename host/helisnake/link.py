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
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import serial

from helisnake import protocol
from helisnake import protocol_spec as spec
from helisnake.clock import Clock, RealClock
from helisnake.dxl import READ, STALL_TORQUE_NM, dxl_bps
from helisnake.errors import ConfigError, HelisnakeError
from helisnake.latency import check_latency_timer
from helisnake.protocol_spec import Msg, NackReason, PassthroughResult, StatusFlags, TelemetryFlags
from helisnake.robot import RAD_S_PER_RPM, Robot, default_robot
from helisnake.servo_map import (POSITION_CENTRE, UNITS_PER_RAD, from_signbit10, goal_positions,
                                 joint_speed_command, wheel_commands)

LOAD_FULL_SCALE = 1023
BITS_PER_BYTE = 10         # 8N1 on the host link
BUS_BITS_PER_BYTE = 11     # the bridge's own allowance per bus byte
SERVO_READ_BYTES = 8 + 14  # READ instruction + 8-byte status reply
RETURN_DELAY_MAX_S = 254 * 2e-6
BRIDGE_TX_BACKLOG = 160 + 64  # bytes a reply may queue behind: the core's TX buffer + the HAL's ring
FRAME_OVERHEAD = len(protocol.frame_from_payload(0, Msg.HEARTBEAT, b""))  # wire bytes around a payload


# ---------------------------------------------------------------- errors
class LinkError(HelisnakeError):
    """Something went wrong on the host <-> bridge link."""


class LinkLost(LinkError):
    """The bridge stopped answering."""


class HandshakeRefused(LinkError):
    """Host and bridge cannot talk: different protocol spec or firmware version."""


class BridgeNack(LinkError):
    """The bridge refused a message. `reason` is a NackReason, `detail` its detail byte."""

    def __init__(self, message: str, msg_id: int, reason: int, detail: int) -> None:
        super().__init__(message)
        self.msg_id = msg_id
        self.reason = reason
        self.detail = detail


class BridgeReset(LinkError):
    """The bridge restarted and lost the session; the client opened a new one, but
    streamed commands sent in between were dropped."""


class ServoNoReply(LinkError):
    """A PASSTHROUGH instruction got no (valid) status packet from the servo."""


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
class ServoState:
    """One servo's telemetry in SI units. For joint servos position/speed/torque are
    in the joint's frame (the robot's sign and offset applied); for wheel servos they
    are the wheel's (position is the servo shaft angle, speed rolls the link along +x).
    """

    index: int               # servo table index
    id: int
    kind: str                # "joint" or "wheel"
    answered: bool
    bad_checksum: bool
    error: int               # Dynamixel error bits (0x20 overload, ...)
    position: float          # rad
    speed: float             # rad/s
    torque: float            # N·m, Present Load × stall torque (an estimate)
    voltage: float           # V
    temperature: float       # °C
    time: float              # s, client clock when it arrived


@dataclass(frozen=True)
class BridgeStatus:
    """The bridge's STATUS counters."""

    session: bool
    failsafe: bool
    config_defaulted: bool
    frames_ok: int
    crc_errors: int
    framing_errors: int
    overruns: int
    frames_lost: int
    servo_timeouts: int
    servo_errors: int
    failsafes: int
    nacks: int
    time: float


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


def _nack_text(msg_id: int, reason: int, detail: int) -> str:
    try:
        m = protocol.message_spec(msg_id)
        name = m.name
    except protocol.ProtocolError:
        m, name = None, f"0x{msg_id:02X}"
    try:
        why = NackReason(reason).name
    except ValueError:
        why = f"reason {reason}"
    if reason in (NackReason.OUT_OF_RANGE, NackReason.BAD_CONFIG) and m and detail < len(m.fields):
        what = f"field {m.fields[detail].name!r}"
    elif reason == NackReason.UNKNOWN_SERVO:
        what = f"servo index {detail} is not in the bridge's servo table"
    elif reason == NackReason.BAD_LENGTH:
        what = f"expected payload length {detail}" if detail else "payload length does not match"
    elif reason == NackReason.UNKNOWN_MSG:
        what = f"message id 0x{detail:02X}"
    elif reason == NackReason.NO_SESSION:
        what = "no HELLO since the bridge reset"
    elif reason == NackReason.BUSY:
        what = "bridge queue full"
    else:
        what = f"detail {detail}"
    return f"bridge refused {name}: {why} ({what})"


# ---------------------------------------------------------------- the client
class BridgeClient:
    """A session with the bridge over an open pyserial port (see the module docstring)."""

    def __init__(self, port: serial.SerialBase, robot: Robot | None = None, *,
                 spec_hash: int = spec.SPEC_HASH,
                 fw_version: tuple[int, int] = (spec.FW_VERSION_MAJOR, spec.FW_VERSION_MINOR),
                 retries: int = 3, reply_margin: float = 0.020, link_timeout: float = 0.5,
                 capture: Callable[[float, str, bytes], None] | None = None) -> None:
        self.port = port
        self.robot = robot if robot is not None else default_robot()
        self.clock: Clock = getattr(port, "clock", None) or RealClock()
        self.spec_hash = spec_hash
        self.fw_version = fw_version
        self.retries = retries
        self.reply_margin = reply_margin
        self.link_timeout = link_timeout
        self.capture = capture
        self.identity: Identity | None = None
        self.status: BridgeStatus | None = None
        self.servos: dict[int, ServoState] = {}     # latest telemetry by table index
        self.failsafe_events = 0                    # unsolicited failsafe STATUS frames seen
        self._enc = protocol.FrameEncoder()
        self._dec = protocol.FrameDecoder()
        self._heartbeat = 0.05
        self._last_tx = self._last_rx = self.clock.now()
        self._nacks: list[BridgeNack] = []
        self._inbox: list[tuple[protocol.Frame, protocol.Message]] = []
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
        return self._lost_before_reset + self._dec.frames_lost

    @property
    def _byte_s(self) -> float:
        return BITS_PER_BYTE / float(self.port.baudrate)

    @property
    def tx_backlog(self) -> float:
        """Seconds of written bytes still waiting for the line (0 when the port cannot tell).
        A control loop that keeps this growing sends more than the host baud carries."""
        try:
            return self.port.out_waiting * self._byte_s
        except (AttributeError, NotImplementedError, serial.SerialException):
            return 0.0

    @property
    def counters(self) -> dict[str, int]:
        """Host-side receive counters: frames_ok, crc_errors, framing_errors, overruns, frames_lost."""
        return self._dec.counters()

    # ------------------------------------------------------------ handshake
    def connect(self) -> Identity:
        """HELLO → IDENTIFY. HandshakeRefused on a spec-hash or firmware-version mismatch."""
        self.port.reset_input_buffer()
        self._write(b"\x00")  # ends whatever partial frame the bridge holds
        self._dec = protocol.FrameDecoder()
        self._inbox.clear()
        self._nacks.clear()
        nack: list[BridgeNack] = []

        def done(frame: protocol.Frame, m: protocol.Message) -> bool:
            if m.name == "NACK" and m.msg_id == Msg.HELLO:
                if m.reason != NackReason.SPEC_MISMATCH:
                    raise BridgeNack(_nack_text(m.msg_id, m.reason, m.detail), m.msg_id, m.reason, m.detail)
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
        self._table_ok = ident.ids == self._robot_ids()
        return ident

    def _robot_ids(self) -> tuple[int, ...]:
        return tuple(int(i) for i in self.robot.joint_ids.ravel()) + tuple(int(i) for i in self.robot.wheel_ids)

    # ------------------------------------------------------------ configuration
    def configure(self, *, bus_baud: int | None = None, watchdog: float | None = None,
                  telemetry_mask: int = 0, telemetry_period: float = 0.0,
                  joint_speed: int = spec.JOINT_SPEED_DEFAULT, force: bool = False) -> bool:
        """Store a CONFIG with the robot's servo table. Skipped (returns False) when the
        bridge already holds this table, bus baud and watchdog, unless `force`."""
        ident = self._need_session()
        ids = self._robot_ids()
        bus_baud = ident.bus_baud if bus_baud is None else bus_baud
        watchdog = ident.watchdog if watchdog is None else watchdog
        if (not force and ids == ident.ids and bus_baud == ident.bus_baud
                and math.isclose(watchdog, ident.watchdog) and not telemetry_period):
            return False
        n_j, n_w = self.robot.joint_ids.size, self.robot.wheel_ids.size
        self.request("CONFIG", bus_baud=bus_baud, watchdog_ms=round(watchdog * 1000),
                     telemetry_mask=telemetry_mask, telemetry_period_ms=round(telemetry_period * 1000),
                     joint_speed=joint_speed, n_joints=n_j, n_wheels=n_w, ids=list(ids))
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
        self._send_payload(Msg.UPDATE, _pack_update(goals.ravel(), wheels))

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
        mask = sum(1 << i for i in indices)
        fields: dict[str, Any] = {"mask": mask, "goal": [int(g) for g in goals]}
        if speed is not None:
            fields.update(flags=1, speed=[joint_speed_command(self.robot, speed)] * len(fields["goal"]))
        self.send("SET_JOINTS", **fields)

    def set_wheels(self, wheel_speeds: np.ndarray | float, indices: Sequence[int] | None = None) -> None:
        """Wheel speeds rad/s for the wheels at wheel `indices` (all when None)."""
        self._check_table()
        cmds = np.broadcast_to(wheel_commands(self.robot, wheel_speeds), (self.robot.links,))
        idx = list(range(self.robot.links)) if indices is None else list(indices)
        self.send("SET_WHEELS", mask=sum(1 << i for i in idx), speed=[int(cmds[i]) for i in idx])

    def drive(self, wheel_speed: float) -> None:
        """One speed (rad/s, + rolls along +x) for every wheel: the climb's one input.
        The wheel signs must agree, since DRIVE sends one register value to all."""
        self._check_table()
        signs = self.robot.wheel_signs
        if wheel_speed and not np.all(signs == signs[0]):
            raise ConfigError("drive(): wheel servos have mixed signs in the robot description; "
                              "use set_wheels() or update() instead")
        cmd = wheel_commands(self.robot, np.full(self.robot.links, wheel_speed))
        self._send_payload(Msg.DRIVE, int(cmd[0]).to_bytes(2, "little"))

    # ------------------------------------------------------------ requests
    def hold(self) -> None:
        """Safe state on a pole: wheels to 0, joints keep their goal; torque untouched. Waits for the ACK."""
        self.request("HOLD")

    def torque(self, enable: bool, indices: Sequence[int] | None = None) -> None:
        """Switch torque on or off for table `indices` (all servos when None). Waits for the ACK.
        Off drops a robot that hangs on a pole: only on explicit request."""
        ident = self._need_session()
        idx = range(len(ident.ids)) if indices is None else indices
        self.request("TORQUE", enable=int(bool(enable)), mask=sum(1 << i for i in idx))

    def read_telemetry(self, indices: Sequence[int] | None = None) -> list[ServoState]:
        """READ the servos at table `indices` (all when None) and wait for every TELEMETRY.
        A servo that did not answer comes back with answered=False."""
        ident = self._need_session()
        want = list(range(len(ident.ids))) if indices is None else sorted(set(indices))
        got: dict[int, ServoState] = {}
        for _ in range(self.retries + 1):
            missing = [i for i in want if i not in got]
            if not missing:
                break
            t0 = self.clock.now()
            self.request("READ", mask=sum(1 << i for i in missing))
            deadline = t0 + self._read_time(len(missing))

            def arrived(frame: protocol.Frame, m: protocol.Message) -> bool:
                if m.name == "TELEMETRY" and m.index in missing:
                    got[m.index] = self.servos[m.index]
                return all(i in got for i in missing)

            self._wait(arrived, deadline)
        lost = [i for i in want if i not in got]
        if lost:
            raise LinkLost(f"bridge on {self.port.port} did not deliver telemetry for servo "
                           f"index(es) {lost} after {self.retries + 1} READ attempts")
        return [got[i] for i in want]

    def request_telemetry(self, indices: Sequence[int] | None = None) -> None:
        """Start a READ without waiting: the TELEMETRY lands in `servos` as poll() sees it."""
        ident = self._need_session()
        idx = range(len(ident.ids)) if indices is None else indices
        self.send("READ", mask=sum(1 << i for i in idx))

    def passthrough(self, servo_id: int, instruction: int, params: bytes = b"",
                    baud: int | None = None) -> DxlStatus | None:
        """Relay one Dynamixel instruction; `baud` is a Dynamixel baud value (None: the
        bus baud). Returns the status packet, None when none is due (broadcast, or the
        status return level), ServoNoReply when the servo stays silent or garbles it."""
        bval = 0xFF if baud is None else baud
        if baud is not None:
            bus_value = baud
        else:   # the configured bus baud; before a handshake, the bridge's default
            bus_value = self.identity.bus_baud if self.identity else spec.BUS_BAUD_DEFAULT
        bps = dxl_bps(bus_value)
        reply_len = 6 + (params[1] if instruction == READ and len(params) == 2 else 0)
        bus_s = (6 + len(params) + reply_len) * BUS_BITS_PER_BYTE / bps * 1.25 + RETURN_DELAY_MAX_S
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

    # ------------------------------------------------------------ liveness
    def poll(self) -> None:
        """Handle what has arrived, feed the bridge's watchdog, probe a quiet bridge.
        Raises a pending BridgeNack of a streamed message, or LinkLost."""
        self._pump(None)
        now = self.clock.now()
        if now - self._last_rx >= self.link_timeout:
            self.request("GET_STATUS")  # raises LinkLost when unanswered
        elif now - self._last_tx >= self._heartbeat:
            self._send_payload(Msg.HEARTBEAT, b"")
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
        """Send any to-bridge message without waiting; returns its sequence number."""
        m = protocol.message_spec(msg)
        try:
            payload = protocol.encode_payload(m.id, **fields)
        except protocol.ProtocolError as e:
            raise LinkError(f"cannot send {m.name}: {e}") from e
        return self._send_payload(m.id, payload)

    def request(self, msg: str, extra: float = 0.0, **fields: Any) -> protocol.Message:
        """Send a message that expects a reply (ACK, or its reply message), with retries.
        `extra` adds time (s) the bridge needs before it can answer."""
        m = protocol.message_spec(msg)
        if m.reply in ("none", "nack"):
            raise LinkError(f"{m.name} gets no reply; use send()")
        return self._request(m.name, None, self._reply_time(_reply_name(m)) + extra, **fields)

    # ------------------------------------------------------------ internals
    def _need_session(self) -> Identity:
        if self.identity is None:
            raise LinkError("no session: call connect() first")
        return self.identity

    def _check_table(self) -> None:
        ident = self._need_session()
        if not self._table_ok:
            raise ConfigError(
                f"the bridge's servo table {list(ident.ids)} is not the robot's "
                f"{list(self._robot_ids())} ({self.robot.source}); call configure() first")

    def _reply_time(self, reply: str) -> float:
        """Wire time of the longest request, of what the bridge may still have to send
        first, and of the reply frame, plus the margin."""
        reply_wire = protocol.message_spec(reply).max_len + FRAME_OVERHEAD
        return (spec.MAX_WIRE + BRIDGE_TX_BACKLOG + reply_wire) * self._byte_s + self.reply_margin

    def _read_time(self, n: int) -> float:
        ident = self._need_session()
        bus = n * (SERVO_READ_BYTES * BUS_BITS_PER_BYTE / ident.bus_bps * 1.25 + RETURN_DELAY_MAX_S)
        host = n * (protocol.message_spec("TELEMETRY").max_len + FRAME_OVERHEAD) * self._byte_s
        return bus + 2 * host + self.reply_margin

    def _write(self, data: bytes) -> None:
        try:
            self.port.write(data)
        except serial.SerialException as e:
            raise LinkLost(f"write to {self.port.port} failed: {e}") from e
        self._last_tx = self.clock.now()

    def _send_payload(self, msg_id: int, payload: bytes) -> int:
        seq = self._enc.seq
        wire = protocol.frame_from_payload(seq, msg_id, payload)
        self._enc.seq = (seq + 1) & 0xFF
        self._write(wire)
        if self.capture:
            self.capture(self._last_tx, "tx", wire)
        return seq

    def _request(self, name: str, done: Callable[[protocol.Frame, protocol.Message], bool] | None,
                 timeout: float, **fields: Any) -> protocol.Message:
        m = protocol.message_spec(name)
        reply = _reply_name(m)
        for _ in range(self.retries + 1):
            seq = self.send(name, **fields)
            reset = []

            def match(frame: protocol.Frame, msg: protocol.Message) -> bool:
                if msg.name in ("ACK", "NACK") and msg.seq == seq and msg.msg_id == m.id:
                    if msg.name == "ACK":
                        return True
                    if msg.reason == NackReason.NO_SESSION and self.identity is not None:
                        reset.append(msg)
                        return True
                    if done is None:
                        raise BridgeNack(_nack_text(m.id, msg.reason, msg.detail),
                                         m.id, msg.reason, msg.detail)
                return done(frame, msg) if done else msg.name == reply

            got = self._wait(match, self.clock.now() + timeout)
            if reset:
                self._reopen()  # the bridge restarted: new session, then this request again
                continue
            if got is not None:
                return got
        raise LinkLost(f"bridge on {self.port.port} is silent: no {reply} to {m.name} after "
                       f"{self.retries + 1} tries of {timeout * 1000:.0f} ms each; check power, "
                       f"cable and baud rate ({self.port.baudrate} bit/s)")

    def _wait(self, match: Callable[[protocol.Frame, protocol.Message], bool],
              deadline: float) -> protocol.Message | None:
        """Handle incoming frames until `match` accepts one (returned) or the deadline."""
        while True:
            for frame, msg in self._take_inbox():
                if match(frame, msg):
                    return msg
            left = deadline - self.clock.now()
            if left <= 0:
                return None
            self._pump(left)

    def _take_inbox(self) -> list[tuple[protocol.Frame, protocol.Message]]:
        items, self._inbox = self._inbox, []
        return items

    def _pump(self, timeout: float | None) -> None:
        """Read what is there (or wait up to `timeout` s for the first byte) and dispatch it."""
        port = self.port
        try:
            n = port.in_waiting
            if not n and timeout:
                port.timeout = timeout
                data = port.read(1)
                port.timeout = 0
                n = port.in_waiting
                data += port.read(n) if n else b""
            else:
                data = port.read(n) if n else b""
            if data and data[-1] != 0 and timeout:
                # inside a frame: its remaining bytes are due within one frame time
                port.timeout = timeout
                data += port.read_until(b"\x00", spec.MAX_WIRE)
                port.timeout = 0
        except serial.SerialException as e:
            raise LinkLost(f"read from {port.port} failed: {e}") from e
        if not data:
            return
        now = self.clock.now()
        for frame in self._dec.feed(data):
            self._last_rx = now
            if self.capture:
                self.capture(now, "rx", protocol.frame_from_payload(frame.seq, frame.msg_id, frame.payload))
            try:
                msg = frame.message()
            except protocol.ProtocolError:
                continue  # counted as good framing; a payload we cannot read is ignored
            self._dispatch(frame, msg, now)

    def _dispatch(self, frame: protocol.Frame, msg: protocol.Message, now: float) -> None:
        name = msg.name
        if name == "TELEMETRY":
            self.servos[msg.index] = self._servo_state(msg, now)
        elif name == "STATUS":
            f = msg.flags
            s = BridgeStatus(bool(f & StatusFlags.SESSION), bool(f & StatusFlags.FAILSAFE),
                             bool(f & StatusFlags.CONFIG_DEFAULTED), msg.frames_ok, msg.crc_errors,
                             msg.framing_errors, msg.overruns, msg.frames_lost, msg.servo_timeouts,
                             msg.servo_errors, msg.failsafes, msg.nacks, now)
            if s.failsafe and (self.status is None or s.failsafes > self.status.failsafes):
                self.failsafe_events += 1
            self.status = s
        elif name == "NACK" and protocol.message_spec(msg.msg_id).reply == "nack":
            self._nacks.append(BridgeNack(_nack_text(msg.msg_id, msg.reason, msg.detail),
                                          msg.msg_id, msg.reason, msg.detail))
            return
        self._inbox.append((frame, msg))
        del self._inbox[:-64]  # bounded: unclaimed replies of long-finished requests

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
        lost = self._dec.frames_lost
        ident = self.connect()
        self._lost_before_reset += lost
        return ident

    def _servo_state(self, m: protocol.Message, now: float) -> ServoState:
        ident = self.identity
        n_j = ident.n_joints if ident else self.robot.joint_ids.size
        i = m.index
        servo_angle = (m.position - POSITION_CENTRE) / UNITS_PER_RAD
        rpm_units = from_signbit10(m.speed)
        load = from_signbit10(m.load) / LOAD_FULL_SCALE * STALL_TORQUE_NM
        if i < n_j and i < self.robot.joint_ids.size:
            kind = "joint"
            jk = divmod(i, 3)
            sign = self.robot.joint_signs[jk]
            pos = sign * (servo_angle - self.robot.joint_offsets[jk])
            speed = sign * rpm_units / self.robot.joint_units_per_rpm * RAD_S_PER_RPM
        else:
            kind = "wheel"
            w = i - n_j
            sign = self.robot.wheel_signs[w] if 0 <= w < self.robot.links else 1.0
            pos = servo_angle
            speed = sign * rpm_units / self.robot.wheel_units_per_rpm * RAD_S_PER_RPM
        flags = m.flags
        return ServoState(i, m["id"], kind, bool(flags & TelemetryFlags.ANSWERED),
                          bool(flags & TelemetryFlags.BAD_CHECKSUM), m.error, float(pos), float(speed),
                          float(sign * load), m.voltage / 10.0, float(m.temperature), now)


def _pack_update(goals: np.ndarray, wheels: np.ndarray) -> bytes:
    """UPDATE payload (n_joints, n_wheels, goals u16..., speeds u16...), values already range-checked."""
    body = np.concatenate((goals, wheels)).astype("<u2").tobytes()
    return bytes((goals.size, wheels.size)) + body
