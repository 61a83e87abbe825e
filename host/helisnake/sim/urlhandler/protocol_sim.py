"""``sim://[?options]``: a serial port onto the bridge simulated in-process (the
firmware's portable core, natively compiled, with virtual servos on its bus;
see :mod:`helisnake.sim.inprocess`).

    serial.serial_for_url("sim://?servos=factory&model=rx28", baudrate=115200, timeout=0.1)

By default the board runs on virtual time: the port carries a ``clock``
(:class:`helisnake.link.clock.VirtualClock`) and the board moves forward only while
the host sleeps on that clock or waits in ``read()``, so runs are fast and
repeat exactly. With ``realtime`` the port's clock is the wall clock
(:class:`PacedClock`), and sleeping on it runs the board to the wall clock on the way, in
PACE_S steps, so the host's wait at a cycle's deadline does not end in running the whole
cycle's simulation at once (measured at 100 Hz: the catch-up after each sleep had made
cycles start up to 5 ms late). The port's baudrate is the host line rate. ``port.board`` is
the board and ``port.bus`` its VirtualBus (a plant steps with
``port.bus.steppers``).

The simulated world is described by the world options (helisnake.sim.world):
``port.world`` is that World, ``port.plant`` its plant (``.state``: the ground truth).
``state=FILE`` keeps the servos' EEPROM (ids, bauds, limits...) and the bridge's stored
config across commands (helisnake.sim.state): read at open when FILE exists (the servo
options then must not be given), written at close. ``servos=none&state=FILE`` starts an
empty bus to provision with ``helisnake servo setup``, which plugs in one factory-fresh
servo per step.

Options (all optional; OPTIONS below, then the world's):
"""

from __future__ import annotations

import contextlib
import time
import urllib.parse
from dataclasses import dataclass
from pathlib import Path
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from serial.serialutil import PortNotOpenError, SerialBase, SerialException

from helisnake.errors import ConfigError
from helisnake.link.clock import RealClock, VirtualClock
from helisnake.servo.dxl import dxl_baud_value
from helisnake.sim.bus import JOINT_IDS, WHEEL_IDS, VirtualBus, default_servos
from helisnake.sim.port import BusCapture
from helisnake.sim.servo import VirtualServo, dx117, rx28
from helisnake.sim.state import StateError, load_state, save_state
from helisnake.sim.urlhandler.options import (Choice, Ids, Number, Option, Query, Text, choice, flag,
                                              parse_query, usage)
from helisnake.sim.world import OPTIONS as WORLD_OPTIONS, World, world_from

if TYPE_CHECKING:
    from helisnake.sim.inprocess import InProcessBoard

MAX_BLOCK_S = 60.0      # a read with timeout=None gives up after this much virtual time
POLL_S = 0.0005         # wall-clock step of a waiting read in real-time mode
PACE_S = 0.001          # wall-clock step of a sleep in real-time mode (PacedClock)
SERVOS = "servos"       # group of the options a state file replaces

OWN_OPTIONS: tuple[Option, ...] = (
    flag("realtime", "run on the wall clock instead of virtual time"),
    Number("seed", 0, "seed of the fault-injection random numbers", integer=True),
    choice("servos", ("default", "factory", "none"),
           "default: 18 DX-117 (ids 1-18) and 7 RX-28 in wheel mode (ids 21-27); factory: one "
           'factory-fresh servo, id 1 at 57143 bit/s (value 34, "57600"); none: an empty bus', group=SERVOS),
    flag("factory", "the same as servos=factory", group=SERVOS),
    choice("model", ("dx117", "rx28"), "model of the factory servo", group=SERVOS),
    Number("id", 1, "id of the factory servo", 0, 253, integer=True, group=SERVOS),
    Number("baud", None, "bit/s of the virtual servos' bus (default 1000000, or the \"57600\" setting "
           "for the factory servo)", 0, above=True, metavar="BPS", group=SERVOS),
    Number("servo_baud", None, "the same as a Dynamixel baud value (bit/s = 2e6 / (V + 1))", 0, 254,
           integer=True, group=SERVOS),
    flag("configured", "boot with a stored config that matches the default servos (otherwise the "
         "EEPROM is blank and the firmware defaults apply)", group=SERVOS),
    Ids("silent", (), "these servos stop answering at silent_at"),
    Number("silent_at", 0.0, "s, when the silent servos stop answering", metavar="S",
           requires=("silent", None)),
    Ids("overload", (), "these servos raise the overload error bit at overload_at"),
    Number("overload_at", 0.0, "s, when the overload servos raise the bit", metavar="S",
           requires=("overload", None)),
    Number("loss", 0.0, "each bridge->host frame is corrupted on the wire with this probability", 0, 1,
           what="a probability"),
    Number("tx_loss", 0.0, "each host->bridge frame is corrupted with this probability", 0, 1,
           what="a probability"),
    Number("bridge_silent", None, "s, when the bridge's transmit line goes dead", metavar="S"),
    Choice("bits", 10, "bits per byte on both lines (10: 8N1)", {"10": 10, "11": 11}),
    # The step between packets: coarser than a control cycle at the default 100 Hz and the
    # servos would move only at packets (dt=10 did nothing); finer than 0.1 ms only costs time.
    Number("dt", 0.005, "s, servo/plant step between packets (servos also move at every packet)", 1e-4,
           0.01, metavar="S"),
    Text("state", None, "keep the servos' EEPROM and the bridge's config in FILE across commands",
         needs="a file name"),
)
OPTIONS = OWN_OPTIONS + WORLD_OPTIONS
USAGE = "sim://[?option=value&...] (options: " + ", ".join(o.name for o in OPTIONS) + \
    "; see helisnake.sim.urlhandler.protocol_sim)"
__doc__ += usage(OWN_OPTIONS) + "\nand the world's (helisnake.sim.world):\n" + usage(WORLD_OPTIONS)


@dataclass(frozen=True)
class Setup:
    """What a sim:// URL asks for, every value checked: from_url's result, open's recipe."""

    query: Query
    servos: str                 # default | factory | none (of a bus not read from `state`)
    baud: int                   # Dynamixel baud value of the virtual servos
    world: World
    state: Path | None          # the state file
    state_exists: bool          # ... which holds the servos

    @property
    def given_servo_options(self) -> list[str]:
        return [o.name for o in OPTIONS if o.group == SERVOS and o.name in self.query.given]


class PacedClock(RealClock):
    """The wall clock of a real-time port: a sleep on it runs `catch_up` (the board to the
    wall clock) every PACE_S on the way."""

    def __init__(self, catch_up: Callable[[], object]) -> None:
        self._catch_up = catch_up

    def sleep(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            time.sleep(min(left, PACE_S))
            self._catch_up()


class Serial(SerialBase):
    """pyserial port whose other end is an InProcessBoard's host UART."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        self.board: InProcessBoard | None = None
        self.bus: VirtualBus | None = None
        self.world: World | None = None
        self.plant: Any = None  # the world's plant: `.state` is its ground truth
        self.lock = contextlib.nullcontext()  # one thread steps the board and reads the world
        self._realtime = False
        self._wall0 = 0.0
        self._state: Path | None = None
        super().__init__(*args, **kwargs)

    # ------------------------------------------------------------ URL
    def from_url(self, url: str) -> Setup:
        """Every option of `url` checked, nothing built yet (pyserial's from_url)."""
        parts = urllib.parse.urlsplit(url)
        if parts.scheme != "sim":
            raise SerialException(f"expected {USAGE}, got {url!r}")
        rest = parts.netloc + parts.path
        if rest:  # sim://plant=physics ran the kinematic plant
            raise SerialException(f"sim://{rest}: options go after a '?': sim://?{rest}" if "=" in rest else
                                  f"sim://{rest}: sim:// names no host or file, only options after a '?'")
        try:
            q = parse_query(parts.query, OPTIONS)
            servos = "factory" if q["factory"] else q["servos"]
            if q["servo_baud"] is not None:
                baud = q["servo_baud"]
            else:
                try:
                    baud = dxl_baud_value(q["baud"] or (57600.0 if servos == "factory" else 1e6))
                except ConfigError as e:
                    raise ConfigError(f"baud: {e}") from None
            state = Path(q["state"]) if q["state"] else None
            setup = Setup(q, servos, baud, world_from(q), state, state is not None and state.exists())
        except ConfigError as e:
            raise SerialException(f"sim://: {e}") from None
        if setup.state_exists and setup.given_servo_options:
            raise SerialException(f"sim://: state={state} exists and holds the servos; drop "
                                  f"{', '.join(setup.given_servo_options)} (or remove the file to start afresh)")
        return setup

    # ------------------------------------------------------------ build
    def _servos(self, setup: Setup) -> tuple[list[VirtualServo], bytes | None]:
        """The virtual servos and the bridge's stored EEPROM (None: blank)."""
        if setup.state_exists:
            try:
                return load_state(setup.state)
            except StateError as e:
                raise SerialException(f"sim://: {e}") from None
        if setup.servos == "default":
            return default_servos(setup.baud), None
        if setup.servos == "factory":
            model = dx117 if setup.query["model"] == "dx117" else rx28
            return [model(setup.query["id"], setup.baud)], None
        return [], None

    def _build(self, setup: Setup) -> InProcessBoard:
        """The board with the servos `setup` asks for on its bus."""
        q = setup.query
        servos, eeprom = self._servos(setup)
        try:
            from helisnake.sim.inprocess import InProcessBoard  # needs `make native`; said below if missing
            board = InProcessBoard(
                servos, host_bps=self._baudrate, bits_per_byte=q["bits"], physics_dt=q["dt"],
                seed=q["seed"], loss=q["loss"], tx_loss=q["tx_loss"], bridge_silent_at=q["bridge_silent"],
                eeprom=eeprom)
        except ImportError as e:
            raise SerialException(f"sim://: {e}") from e
        if q["configured"]:
            board.configure(JOINT_IDS, WHEEL_IDS, setup.baud)
        return board

    @staticmethod
    def _inject_faults(board: InProcessBoard, q: Query) -> None:
        known = {s.id for s in board.bus.servos}
        for key, inject in (("silent", board.silence_servo), ("overload", board.overload_servo)):
            for sid in q[key]:
                if sid not in known:
                    raise SerialException(f"sim://: {key}={sid}: no virtual servo with that id "
                                          f"(ids: {sorted(known)})")
                inject(sid, q[f"{key}_at"])

    # ------------------------------------------------------------ SerialBase
    def open(self) -> None:
        if self.is_open:
            raise SerialException("Port is already open.")
        if self._port is None:
            raise SerialException("Port must be configured before it can be used.")
        setup = self.from_url(self.port)
        self._realtime = setup.query["realtime"]
        self._state = setup.state
        self.world = setup.world
        self.board = self._build(setup)
        self._inject_faults(self.board, setup.query)
        self.plant = self.world.install(self.board.bus)
        self.board.fit_rangefinder(self.world.rangefinder(self.plant))
        if self._state is not None:
            try:
                save_state(self._state, self.board.bus, self.board.eeprom)  # a bad path shows now
            except OSError as e:
                raise SerialException(f"sim://: cannot write state={self._state}: {e.strerror or e}") from None
        self.bus = self.board.bus
        if self._realtime:
            self.clock = PacedClock(self._board)
        else:
            board = self.board
            self.clock = VirtualClock(lambda: board.now, board.advance)
        self._wall0 = time.monotonic()
        self.is_open = True

    def capture_bus(self, capture: BusCapture) -> None:
        """Every bus packet to `capture` (SimulatedPort)."""
        self._board().capture = capture

    def close(self) -> None:
        if self.is_open and self._state is not None and self.board is not None:
            save_state(self._state, self.board.bus, self.board.eeprom)
        self.is_open = False

    def plug_in(self, model: str) -> None:
        """Connect one factory-fresh servo (id 1, 57143 bit/s) of `model` ("dx117" or
        "rx28") to the bus, as a user does at each step of `servo setup`."""
        self._board().bus.servos.append((dx117 if model == "dx117" else rx28)(1, 34))

    def _reconfigure_port(self, force_update: bool = False) -> None:
        if not isinstance(self._baudrate, int) or self._baudrate <= 0:
            raise ValueError(f"invalid baudrate: {self._baudrate!r}")
        if self.board is not None:
            self.board.host_bps = float(self._baudrate)

    def _board(self) -> InProcessBoard:
        if not self.is_open or self.board is None:
            raise PortNotOpenError()
        if self._realtime:
            self.board.run_until(time.monotonic() - self._wall0)
        return self.board

    @property
    def in_waiting(self) -> int:
        return len(self._board().rx)

    @property
    def out_waiting(self) -> int:
        return self._board().host_pending

    def read(self, size: int = 1) -> bytes:
        board = self._board()
        if len(board.rx) < size and self._timeout != 0:
            def enough() -> bool:
                return len(board.rx) >= size
            limit = MAX_BLOCK_S if self._timeout is None else self._timeout
            if self._realtime:
                deadline = time.monotonic() + limit
                while not enough() and time.monotonic() < deadline:
                    time.sleep(POLL_S)
                    board.run_until(time.monotonic() - self._wall0, enough)
            else:
                board.run_until(board.now + limit, enough)
        return board.host_read(size)

    def write(self, data: bytes | bytearray | memoryview) -> int:
        data = bytes(data)
        self._board().host_write(data)
        return len(data)

    def flush(self) -> None:
        """Let time pass until every written byte has reached the bridge."""
        board = self._board()
        while board.host_pending:
            if self._realtime:
                time.sleep(POLL_S)
                board.run_until(time.monotonic() - self._wall0)
            else:
                board.run_until(board.host_drained_at)

    def reset_input_buffer(self) -> None:
        self._board().rx.clear()

    def reset_output_buffer(self) -> None:
        self._board().host_discard()
