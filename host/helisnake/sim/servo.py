"""Virtual Dynamixel Protocol 1.0 servos: DX-117 (joints) and RX-28 (wheels).

A servo is its control table plus a motion model, advanced by an explicit dt so
that it runs under any clock (simavr cycles, a virtual clock, real time). It
answers decoded instruction packets with status packets; framing, timing and
baud matching live in :mod:`helisnake.sim.bus`.

Behaviour follows the ROBOTIS e-manual for the AX/RX/DX generation:
- writes to read-only or non-existent addresses, and out-of-range values, get
  the range error bit (0x08) and change nothing;
- a goal outside [CW, CCW] angle limit gets the angle-limit bit (0x02) and the
  servo stops at the limit;
- wheel mode (both angle limits 0) exists on the RX-28 only. A DX-117 stores
  the zero limits like any others, so every goal is then out of range: it drives
  to 0 and reports angle-limit errors;
- errors named in the Shutdown register (default overheating and overload)
  switch torque off, as the real servo does;
- writing Goal Position or Moving Speed enables torque.

Speed: the present-value registers are filled in when something reads them,
and a step that cannot change a servo (holding still, or turning at a steady
wheel speed) only notes the time, so a bus of mostly idle servos costs little.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

from helisnake.model import thermal
from helisnake.servo.dxl import (  # noqa: F401  (BROADCAST_ID, SYNC_WRITE: for tests that build packets)
    ACTION, ALARM_LED, BAUD, BROADCAST_ID, CCW_LIMIT, CCW_MARGIN, CCW_SLOPE, CW_LIMIT, CW_MARGIN, CW_SLOPE,
    EEPROM_END, FIRMWARE, GOAL_POSITION, ID, LED, LOCK, MAX_TORQUE, MAX_VOLTAGE, MIN_VOLTAGE, MODEL,
    MODEL_DX117, MODEL_RX28, MOVING, MOVING_SPEED, PING, PRESENT_LOAD, PRESENT_POSITION, PRESENT_SPEED,
    POSITION_UNITS, PRESENT_TEMPERATURE, PRESENT_VOLTAGE, PUNCH, READ, REG_WRITE, REGISTERED, RESET, RETURN_DELAY, SHUTDOWN,
    STATUS_RETURN_LEVEL, SYNC_WRITE, TABLE_SIZE, TEMP_LIMIT, TORQUE_ENABLE, TORQUE_LIMIT, WRITE, dxl_bps,
    register_width,
)
from helisnake.servo.mapping import UNITS_PER_RAD

# Error bits
ERR_VOLTAGE, ERR_ANGLE, ERR_OVERHEAT, ERR_RANGE = 0x01, 0x02, 0x04, 0x08
ERR_CHECKSUM, ERR_OVERLOAD, ERR_INSTRUCTION = 0x10, 0x20, 0x40

# address -> (writable, max value or None) of this servo model; widths are dxl.register_width's
_ACCESS: dict[int, tuple[bool, int | None]] = {
    MODEL: (False, None), FIRMWARE: (False, None), ID: (True, 253),
    BAUD: (True, 254), RETURN_DELAY: (True, 254),
    CW_LIMIT: (True, 1023), CCW_LIMIT: (True, 1023),
    TEMP_LIMIT: (True, 150), MIN_VOLTAGE: (True, 250), MAX_VOLTAGE: (True, 250),
    MAX_TORQUE: (True, 1023), STATUS_RETURN_LEVEL: (True, 2),
    ALARM_LED: (True, 127), SHUTDOWN: (True, 127),
    TORQUE_ENABLE: (True, 1), LED: (True, 1),
    CW_MARGIN: (True, 254), CCW_MARGIN: (True, 254),
    CW_SLOPE: (True, 254), CCW_SLOPE: (True, 254),
    GOAL_POSITION: (True, 1023), MOVING_SPEED: (True, 2047), TORQUE_LIMIT: (True, 1023),
    PRESENT_POSITION: (False, None), PRESENT_SPEED: (False, None),
    PRESENT_LOAD: (False, None), PRESENT_VOLTAGE: (False, None),
    PRESENT_TEMPERATURE: (False, None), REGISTERED: (False, None),
    MOVING: (False, None), LOCK: (True, 1), PUNCH: (True, 1023),
}
_REGISTERS: dict[int, tuple[int, bool, int | None]] = {a: (register_width(a), *acc) for a, acc in _ACCESS.items()}
# byte address -> (register start, byte offset)
_BYTE_OWNER = {a + i: (a, i) for a, (w, _, _) in _REGISTERS.items() for i in range(w)}

RPM_PER_SPEED_UNIT = 0.111
NO_LOAD_RPM = 85.0              # at the rated supply (model/thermal.py)


@functools.cache
def _registers_in(addr: int, n: int) -> frozenset[int] | None:
    """Registers a write of n bytes at addr touches; None when a byte is no register's."""
    owners = [_BYTE_OWNER.get(a) for a in range(addr, addr + n)]
    return None if None in owners else frozenset(o[0] for o in owners)


def signbit10(magnitude: float) -> int:
    """Signed quantity to the Dynamixel 0..2047 form: bit 10 set for CW (negative)."""
    m = min(1023, int(round(abs(magnitude))))
    return m | 0x400 if magnitude < 0 and m else m


@dataclass
class Faults:
    """Injected faults. `silent` drops every reply; `error_bits` are ORed into every status."""
    silent: bool = False
    error_bits: int = 0
    corrupt_checksum: bool = False


@dataclass
class VirtualServo:
    """One servo. `supply_v`, `temperature_c` and `external_load` (fraction of stall
    torque, + = CCW) are the environment; a plant may set `external_load`."""
    servo_id: int
    model: int = MODEL_DX117
    baud: int = 34
    supply_v: float = 16.0
    temperature_c: float = 32.0
    external_load: float = 0.0
    faults: Faults = field(default_factory=Faults)
    # a physics plant moves the output and writes position, speed and load itself; the
    # servo then keeps only its alarms and shutdown
    plant_driven: bool = False

    def __post_init__(self) -> None:
        if self.model not in (MODEL_DX117, MODEL_RX28):
            raise ValueError(f"model {self.model}: only DX-117 (117) and RX-28 (28) are modelled")
        if not 0 <= self.servo_id <= 253:
            raise ValueError(f"servo id {self.servo_id} outside 0..253")
        self._t = bytearray(TABLE_SIZE)  # present registers are filled in when read (_sync)
        self._steady: tuple | None = None  # inputs under which the last step held its speed
        self._drift_rate = 0.0             # position units/s meanwhile, owed for _drift_dt s
        self._drift_dt = 0.0
        self._factory(self.servo_id, self.baud)
        self.position = 512.0       # position units, float for smooth integration
        self.speed = 0.0            # signed speed units (+ = CCW)
        self._put(GOAL_POSITION, 512)  # at power-up the goal is the present position
        self._registered: list[tuple[int, bytes]] = []
        self._latched = 0           # shutdown errors, held until torque is re-enabled

    # --- control table -------------------------------------------------
    @property
    def table(self) -> bytearray:
        """The control table, present values brought up to date (writes go straight in)."""
        self._sync()
        self._steady = None
        return self._t

    def _factory(self, servo_id: int, baud: int) -> None:
        t = self._t
        t[:] = bytes(TABLE_SIZE)
        self._put(MODEL, self.model)
        t[FIRMWARE] = 0x18 if self.model == MODEL_RX28 else 0x12
        t[ID] = servo_id
        t[BAUD] = baud
        t[RETURN_DELAY] = 250
        self._put(CW_LIMIT, 0)
        self._put(CCW_LIMIT, 1023)
        t[TEMP_LIMIT] = 80
        t[MIN_VOLTAGE], t[MAX_VOLTAGE] = 60, 190
        self._put(MAX_TORQUE, 1023)
        t[STATUS_RETURN_LEVEL] = 2
        t[ALARM_LED] = t[SHUTDOWN] = 0x24
        t[CW_MARGIN] = t[CCW_MARGIN] = 1
        t[CW_SLOPE] = t[CCW_SLOPE] = 32
        self._put(TORQUE_LIMIT, 1023)
        self._put(PUNCH, 32)

    def _put(self, addr: int, value: int) -> None:
        width = _REGISTERS[addr][0]
        self._t[addr:addr + width] = int(value).to_bytes(width, "little")
        self._steady = None

    def get(self, addr: int) -> int:
        """Value of the register starting at addr."""
        width = _REGISTERS[addr][0]
        if addr + width > PRESENT_POSITION and addr <= MOVING:
            self._sync()
        return int.from_bytes(self._t[addr:addr + width], "little")

    def settings(self, addr: int, n: int) -> bytes:
        """The table's bytes addr..addr+n as they stand, without bringing the present values
        up to date: for a plant that reads the goal and compliance registers at every step."""
        return bytes(self._t[addr:addr + n])

    @property
    def id(self) -> int:
        return self._t[ID]

    @property
    def baud_value(self) -> int:
        """The Baud Rate register now (bps = 2e6 / (value + 1))."""
        return self._t[BAUD]

    @property
    def bps(self) -> float:
        return dxl_bps(self._t[BAUD])

    @property
    def return_delay_s(self) -> float:
        return self._t[RETURN_DELAY] * 2e-6

    @property
    def status_return_level(self) -> int:
        return self._t[STATUS_RETURN_LEVEL]

    @property
    def wheel_mode(self) -> bool:
        t = self._t
        return self.model == MODEL_RX28 and not (t[CW_LIMIT] | t[CW_LIMIT + 1] | t[CCW_LIMIT] | t[CCW_LIMIT + 1])

    @property
    def torque_enabled(self) -> bool:
        return bool(self._t[TORQUE_ENABLE])

    @property
    def position(self) -> float:
        """Present position in position units (0..1023 = 0..300°)."""
        if self._drift_dt:
            self._position = (self._position + self._drift_rate * self._drift_dt) % POSITION_UNITS
            self._drift_dt = 0.0
        return self._position

    @position.setter
    def position(self, value: float) -> None:
        self._position = value
        self._drift_dt = 0.0
        self._steady = None

    @property
    def speed_rad_s(self) -> float:
        """Present output speed, rad/s, + = CCW."""
        return self.speed * RPM_PER_SPEED_UNIT * 2 * math.pi / 60.0

    # --- alarms ----------------------------------------------------------
    @property
    def shut_down(self) -> bool:
        """An alarm named in Shutdown (18) has switched torque off, until it is re-enabled."""
        return bool(self._latched)

    def alarm_bits(self) -> int:
        t = self._t
        bits = self.faults.error_bits | self._latched
        if not t[MIN_VOLTAGE] <= self.supply_v * 10 <= t[MAX_VOLTAGE]:
            bits |= ERR_VOLTAGE
        if self.temperature_c > t[TEMP_LIMIT]:
            bits |= ERR_OVERHEAT
        if t[TORQUE_ENABLE] and abs(self.external_load) * 1023 > t[TORQUE_LIMIT] | t[TORQUE_LIMIT + 1] << 8:
            bits |= ERR_OVERLOAD
        return bits

    def _shutdown_check(self) -> None:
        tripped = self.alarm_bits() & self._t[SHUTDOWN]
        if tripped:
            self._latched |= tripped
            self._t[TORQUE_ENABLE] = 0
            self._steady = None

    # --- writes ------------------------------------------------------------
    def _write(self, addr: int, data: bytes) -> int:
        """Apply a WRITE; returns the error bits for it (nothing changes on a range error)."""
        if not data or addr + len(data) > TABLE_SIZE:
            return ERR_RANGE
        touched = _registers_in(addr, len(data))
        if touched is None:
            return ERR_RANGE
        image = bytearray(self._t)
        image[addr:addr + len(data)] = data
        for reg in touched:
            width, writable, vmax = _REGISTERS[reg]
            value = int.from_bytes(image[reg:reg + width], "little")
            if not writable or (self._t[LOCK] and reg < EEPROM_END):
                return ERR_RANGE
            if vmax is not None and value > vmax:
                return ERR_RANGE
        if MOVING_SPEED in touched and int.from_bytes(image[MOVING_SPEED:MOVING_SPEED + 2], "little") > 1023:
            # only the written image's wheel mode (both angle limits 0) allows a direction bit
            wheel = (self.model == MODEL_RX28 and int.from_bytes(image[CW_LIMIT:CW_LIMIT + 2], "little") == 0
                     and int.from_bytes(image[CCW_LIMIT:CCW_LIMIT + 2], "little") == 0)
            if not wheel:
                return ERR_RANGE
        if image != self._t:
            self._steady = None
            self._t[:] = image
        err = 0
        if TORQUE_ENABLE in touched and image[TORQUE_ENABLE] and self._latched:
            self._latched = 0
            self._steady = None
        if (GOAL_POSITION in touched or MOVING_SPEED in touched) and not self._t[TORQUE_ENABLE]:
            self._t[TORQUE_ENABLE] = 1
            self._steady = None
        if GOAL_POSITION in touched and not self.wheel_mode:
            if not self.get(CW_LIMIT) <= self.get(GOAL_POSITION) <= self.get(CCW_LIMIT):
                err |= ERR_ANGLE
        self._shutdown_check()
        return err

    # --- instruction handling ---------------------------------------------
    def handle(self, instruction: int, params: bytes, broadcast: bool = False) -> bytes | None:
        """Execute one decoded instruction; returns the status packet to send, or None."""
        err = 0
        data = b""
        reply_id = self.id   # a status answers with the id it was addressed to
        replies_at = 2  # status return level needed for a reply
        if instruction == PING:
            replies_at = 0
        elif instruction == READ:
            replies_at = 1
            if len(params) != 2:
                err = ERR_INSTRUCTION
            else:
                addr, n = params
                if addr + n > TABLE_SIZE or n == 0:
                    err = ERR_RANGE
                else:
                    self._sync()
                    data = bytes(self._t[addr:addr + n])
        elif instruction == WRITE:
            err = self._write(params[0], params[1:]) if len(params) >= 2 else ERR_INSTRUCTION
        elif instruction == REG_WRITE:
            if len(params) >= 2:
                self._registered = [(params[0], bytes(params[1:]))]
                self._t[REGISTERED] = 1
            else:
                err = ERR_INSTRUCTION
        elif instruction == ACTION:
            if self._t[REGISTERED]:
                for addr, d in self._registered:
                    err |= self._write(addr, d)
                self._registered = []
                self._t[REGISTERED] = 0
            else:
                err = ERR_INSTRUCTION
        elif instruction == RESET:
            reply = None if broadcast or self.faults.silent else self.status(servo_id=reply_id)
            self._factory(1, 34)  # factory reset: id 1, 57143 bit/s; the reply went out first
            self._put(GOAL_POSITION, int(round(self.position)) % POSITION_UNITS)
            self._sync()
            return reply
        else:
            err = ERR_INSTRUCTION
        if broadcast or self.faults.silent:
            return None
        if self.status_return_level < replies_at:
            return None
        return self.status(err, data, reply_id)

    def status(self, err: int = 0, data: bytes = b"", servo_id: int | None = None) -> bytes:
        sid = self.id if servo_id is None else servo_id
        body = bytes([sid, len(data) + 2, (err | self.alarm_bits()) & 0x7F]) + data
        chk = (~sum(body)) & 0xFF
        if self.faults.corrupt_checksum:
            chk ^= 0xFF
        return b"\xff\xff" + body + bytes([chk])

    # --- motion ------------------------------------------------------------
    def step(self, dt: float) -> None:
        """Advance the motion model by dt seconds."""
        if dt <= 0:
            return
        if self.plant_driven:
            self._shutdown_check()
            return
        # Most servos hold still, or turn as wheels at a constant speed, most of the
        # time: unless its table or environment has changed since, a servo whose
        # last step kept its speed does the same again, so only the time is noted.
        key = (self.speed, self.external_load, self.supply_v, self.temperature_c, self.faults.error_bits)
        if key == self._steady:
            self._drift_dt += dt
            return
        pos = self.position
        wheel = self._move(dt)
        if self.speed == key[0] and (wheel or self._position == pos and not key[0]):
            self._steady = key
            self._drift_rate = _units_per_s(self.speed) if wheel else 0.0
        else:
            self._steady = None

    def _move(self, dt: float) -> bool:
        """One step of the motion model; True when in wheel mode. This runs for
        every servo at every bus event: table bytes are read directly."""
        self._shutdown_check()
        t = self._t
        if not t[TORQUE_ENABLE]:
            self.speed = 0.0
            return False
        if self.model == MODEL_RX28 and not (t[CW_LIMIT] | t[CW_LIMIT + 1] | t[CCW_LIMIT] | t[CCW_LIMIT + 1]):
            cmd = t[MOVING_SPEED] | (t[MOVING_SPEED + 1] & 0x03) << 8   # + = CCW
            if t[MOVING_SPEED + 1] & 0x04:
                cmd = -cmd
            vmax = self.max_speed_units()
            self.speed = speed = max(-vmax, min(vmax, float(cmd)))
            if speed:
                self._position = (self._position + _units_per_s(speed) * dt) % POSITION_UNITS
            return True
        lo = t[CW_LIMIT] | t[CW_LIMIT + 1] << 8
        hi = t[CCW_LIMIT] | t[CCW_LIMIT + 1] << 8
        goal = min(max(t[GOAL_POSITION] | t[GOAL_POSITION + 1] << 8, lo), hi)
        err = goal - self._position
        if not err:                   # holding
            self.speed = 0.0
            return False
        vmax = self.max_speed_units()
        limit = t[MOVING_SPEED] | (t[MOVING_SPEED + 1] & 0x03) << 8
        v = min(float(limit), vmax) if limit else vmax
        stride = _units_per_s(v) * dt
        if abs(err) <= stride:
            self.speed = err / dt / _units_per_s(1.0)
            self._position = float(goal)
        else:
            self.speed = math.copysign(v, err)
            self._position += math.copysign(stride, err)
        return False

    def max_speed_units(self) -> float:
        """No-load speed at the present supply, in 0.111 rpm units."""
        return NO_LOAD_RPM * min(thermal.supply_scale(self.supply_v), 1.0) / RPM_PER_SPEED_UNIT

    def _sync(self) -> None:
        """Present-value registers from the model state, as of now (the last step)."""
        t = self._t
        self._put(PRESENT_POSITION, int(round(self.position)) % POSITION_UNITS)
        self._put(PRESENT_SPEED, signbit10(self.speed))
        load = self.external_load * 1023 if t[TORQUE_ENABLE] else 0.0
        self._put(PRESENT_LOAD, signbit10(load))
        t[PRESENT_VOLTAGE] = int(round(self.supply_v * 10)) & 0xFF
        t[PRESENT_TEMPERATURE] = int(round(self.temperature_c)) & 0xFF
        goal = t[GOAL_POSITION] | t[GOAL_POSITION + 1] << 8
        margin = max(t[CW_MARGIN], t[CCW_MARGIN])
        wheel = self.wheel_mode
        moving = wheel and self.speed != 0 or (
            not wheel and t[TORQUE_ENABLE] and abs(goal - self.position) > margin)
        t[MOVING] = 1 if moving else 0


def _units_per_s(speed_units: float) -> float:
    """Position units per second at a speed in 0.111 rpm units."""
    return speed_units * RPM_PER_SPEED_UNIT / 60.0 * 2.0 * math.pi * UNITS_PER_RAD


def dx117(servo_id: int, baud: int = 34, **kw) -> VirtualServo:
    return VirtualServo(servo_id, MODEL_DX117, baud, **kw)


def rx28(servo_id: int, baud: int = 34, wheel: bool = False, **kw) -> VirtualServo:
    s = VirtualServo(servo_id, MODEL_RX28, baud, **kw)
    if wheel:
        s._put(CCW_LIMIT, 0)
    return s
