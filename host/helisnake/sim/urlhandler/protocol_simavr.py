"""``simavr://[path/to/elf][?options]``: a serial port onto the real bridge firmware
running on simavr, with the virtual servos on its bus.

    serial.serial_for_url("simavr://firmware/build/helisnake.elf", baudrate=115200, timeout=0.1)

The port's baudrate is the host line rate (a mismatch with the firmware's UART0
garbles bytes as on a real line).

Time. With speed=fast the board runs on virtual time, exactly as ``sim://``:
the port carries a ``clock`` (:class:`helisnake.link.clock.VirtualClock`) whose time
is the simulated time, and the board moves forward only while the host sleeps
on that clock or waits in ``read()`` (timeouts are simulated seconds), so runs
are as fast as the emulation and repeat exactly. Otherwise a background thread
runs the board paced to the wall clock: at speed=realtime the port has no
clock (the host's wall clock is the board's); at another factor its ``clock``
reads the simulated time and sleeps until the board has got there, so the
host's heartbeats keep their simulated spacing.
The board and its bus are ``port.board`` and ``port.bus`` (a plant steps with
``port.bus.steppers``); touch them only under ``port.lock``. ``port.world`` is the
simulated world (helisnake.sim.world), ``port.plant.state`` its ground truth.

Options (OPTIONS below, then the world's):
"""
from __future__ import annotations

import struct
import threading
import time
import urllib.parse
from pathlib import Path

from serial.serialutil import PortNotOpenError, SerialBase, SerialException

from helisnake.errors import ConfigError
from helisnake.link.clock import VirtualClock
from helisnake.sim.bus import VirtualBus, default_bus
from helisnake.sim.port import BusCapture
from helisnake.sim.servo import dx117, rx28
from helisnake.sim.simavr_board import DEFAULT_ELF, ROOT, BoardError, SimavrBoard
from helisnake.sim.urlhandler.options import Number, Option, Query, Text, choice, parse_query, usage
from helisnake.sim.world import OPTIONS as WORLD_OPTIONS, World, world_from

SLICE_S = 0.001      # simulated time per step of the background thread
MAX_BLOCK_S = 60.0   # a virtual-time read with timeout=None gives up after this much simulated time

OWN_OPTIONS: tuple[Option, ...] = (
    Number("speed", 1.0, "simulated seconds per wall second; fast runs on virtual time", 0, above=True,
           named={"realtime": 1.0, "fast": None}),
    choice("servos", ("default", "factory", "none"),
           "default: 18 DX-117 (ids 1-18) and 7 RX-28 in wheel mode (ids 21-27); factory: one "
           'DX-117, id 1 at 57143 bit/s (the "57600" setting); none: an empty bus'),
    Number("servo_baud", 1, "Dynamixel baud value of the default servos (1: 1 Mbit/s)", 0, 254, integer=True),
    Text("capture", None, "a human-readable capture of the bus and host lines"),
)
OPTIONS = OWN_OPTIONS + WORLD_OPTIONS
__doc__ += usage(OWN_OPTIONS) + "\nand the world's (helisnake.sim.world):\n" + usage(WORLD_OPTIONS)


def _elf_path(parts: urllib.parse.SplitResult) -> Path:
    raw = urllib.parse.unquote(parts.netloc + parts.path)
    if not raw:
        return DEFAULT_ELF
    if "=" in raw and not Path(raw).exists():
        raise SerialException(f"simavr://{raw}: options go after a '?': simavr://?{raw}")
    p = Path(raw)
    if not p.is_absolute() and not p.exists() and (ROOT / p).exists():
        p = ROOT / p
    return p


EM_AVR = 83  # ELF e_machine of Atmel AVR
ELF_LIMIT = 16 << 20  # the bridge's ELF, with debug info, is under 200 kB


def _check_elf(path: Path) -> None:
    """Refuse a file simavr would only crash on (avr_sadly_crashed at pc 0)."""
    try:
        with path.open("rb") as f:
            data = f.read(ELF_LIMIT + 1)
    except OSError as e:
        raise SerialException(f"simavr://: cannot read firmware {path}: {e.strerror or e}"
                              f"{' (make firmware builds it)' if path == DEFAULT_ELF else ''}") from None
    if data[:4] != b"\x7fELF":
        raise SerialException(f"simavr://: {path} is not an ELF file (give the firmware's .elf, "
                              f"e.g. firmware/build/helisnake.elf)")
    if len(data) > ELF_LIMIT:
        raise SerialException(f"simavr://: {path} is larger than {ELF_LIMIT >> 20} MiB: not an ATmega128 firmware")
    if data[4] != 1 or int.from_bytes(data[18:20], "little") != EM_AVR:
        raise SerialException(f"simavr://: {path} is an ELF file for another machine, not the AVR")
    cut = _elf_cut(data)
    if cut:
        raise SerialException(f"simavr://: {path} is cut short ({len(data)} bytes): {cut}; rebuild it "
                              f"(make firmware)")


def _elf_cut(data: bytes) -> str:
    """What of a 32-bit little-endian ELF lies beyond the end of `data` ("" when all is there):
    simavr loads such a file as blank flash and only says avr_sadly_crashed."""
    if len(data) < 52:
        return "no whole ELF header"
    phoff, shoff = struct.unpack_from("<II", data, 28)
    phentsize, phnum, shentsize, shnum = struct.unpack_from("<HHHH", data, 42)
    if phoff + phnum * phentsize > len(data):
        return "its program headers are missing"
    if shnum and shoff + shnum * shentsize > len(data):
        return "its section headers are missing"
    for k in range(phnum):
        p_type, p_offset, _, _, p_filesz = struct.unpack_from("<IIIII", data, phoff + k * phentsize)
        if p_type == 1 and p_offset + p_filesz > len(data):  # PT_LOAD: the flash image
            return f"its segment {k} ends at byte {p_offset + p_filesz}"
    return ""


class Serial(SerialBase):
    """pyserial port whose other end is the simulated board's UART0."""

    def __init__(self, *args, **kwargs) -> None:
        self.board: SimavrBoard | None = None
        self.bus: VirtualBus | None = None
        self.world: World | None = None
        self.plant = None  # the world's plant: `.state` is its ground truth
        self.lock = threading.RLock()
        self._data = threading.Condition(self.lock)
        self._rx = bytearray()
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._failure: str | None = None
        self._speed: float | None = 1.0
        self.clock: VirtualClock | _PacedClock | None = None
        super().__init__(*args, **kwargs)

    # --- URL --------------------------------------------------------------
    def from_url(self, url: str) -> tuple[Path, Query, World]:
        """The firmware and every option of `url` checked, nothing built yet (pyserial's from_url)."""
        parts = urllib.parse.urlsplit(url)
        if parts.scheme != "simavr":
            raise SerialException(f"expected simavr://[elf][?options], got {url!r}")
        try:
            q = parse_query(parts.query, OPTIONS)
            world = world_from(q)
        except ConfigError as e:
            raise SerialException(f"simavr://: {e}") from None
        elf = _elf_path(parts)
        _check_elf(elf)
        return elf, q, world

    @staticmethod
    def _make_bus(q: Query) -> VirtualBus:
        if q["servos"] == "default":
            return default_bus(q["servo_baud"])
        return VirtualBus([dx117(1, 34)] if q["servos"] == "factory" else [])

    # --- SerialBase -------------------------------------------------------
    def open(self) -> None:
        if self.is_open:
            raise SerialException("Port is already open.")
        if self._port is None:
            raise SerialException("Port must be configured before it can be used.")
        elf, q, self.world = self.from_url(self.port)
        self._speed = q["speed"]
        capture = None
        if q["capture"]:
            from helisnake.sim.capture import CaptureWriter
            try:
                capture = CaptureWriter(q["capture"])  # writes its header: a full disk shows now
            except OSError as e:
                raise SerialException(f"simavr://: cannot write capture={q['capture']}: {e.strerror or e}") \
                    from None
        try:
            self.board = SimavrBoard(elf, bus=self._make_bus(q), host_baud=self._baudrate, capture=capture)
        except (OSError, BoardError, ImportError) as e:
            raise SerialException(f"simavr://: {e}") from e
        self.bus = self.board.bus
        self.plant = self.world.install(self.bus)
        self.board.fit_rangefinder(self.world.rangefinder(self.plant))
        self.is_open = True
        if self._speed is None:
            self.clock = VirtualClock(lambda: self.board.time, self._advance)
            return
        if self._speed != 1.0:
            self.clock = _PacedClock(self)
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="simavr-board", daemon=True)
        self._thread.start()

    def plug_in(self, model: str) -> None:
        """Connect one factory-fresh servo (id 1, 57143 bit/s) of `model` ("dx117" or
        "rx28") to the running board's bus, as at each step of `servo setup` (sim.port
        PluggablePort, as sim://)."""
        with self.lock:
            self.bus.servos.append((dx117 if model == "dx117" else rx28)(1, 34))

    def capture_bus(self, capture: BusCapture) -> None:
        """Every bus packet to `capture` (SimulatedPort); replaces a ?capture=FILE writer."""
        from helisnake.sim.capture import BusTap
        with self.lock:
            if self.board.capture is not None:
                self.board.capture.close()
            self.board.capture = BusTap(capture)

    def close(self) -> None:
        if self._thread is not None:
            self._stop.set()
            self._thread.join()
            self._thread = None
        self.is_open = False
        if self.board is not None:
            with self.lock:
                board, self.board = self.board, None
                try:
                    board.close()  # writes a ?capture=FILE
                except OSError as e:
                    raise SerialException(f"simavr://: cannot write the capture: {e.strerror or e}") from None

    def _reconfigure_port(self, force_update: bool = False) -> None:
        if not isinstance(self._baudrate, int) or self._baudrate <= 0:
            raise ValueError(f"invalid baudrate: {self._baudrate!r}")
        if self.board is not None:
            with self.lock:
                self.board.host_baud = self._baudrate

    # --- virtual time (speed=fast) ------------------------------------------
    def _advance(self, seconds: float, stop_on_host_bytes: int = 0) -> None:
        """Run the board `seconds` of simulated time forward (or until that many host bytes wait)."""
        try:
            with self.lock:
                self.board.run_for(seconds, stop_on_host_bytes)
        except BoardError as e:
            self._failure = f"simulated bridge stopped: {e}"
            raise SerialException(self._failure) from e

    # --- the board thread -------------------------------------------------
    def _run(self) -> None:
        board = self.board
        wall0, sim0 = time.monotonic(), board.time
        try:
            while not self._stop.is_set():
                with self.lock:
                    board.run_for(SLICE_S)
                    out = board.host_read()
                    if out:
                        self._rx += out
                    self._data.notify_all()   # new bytes, and the time for a _PacedClock
                    sim = board.time
                if self._speed is not None:
                    ahead = (sim - sim0) / self._speed - (time.monotonic() - wall0)
                    if ahead > 0:
                        time.sleep(ahead)
                    elif ahead < -0.1:   # too slow to keep up: stop owing time
                        wall0, sim0 = time.monotonic(), sim
        except BoardError as e:
            with self.lock:
                self._failure = f"simulated bridge stopped: {e}"
                self._data.notify_all()

    def _check(self) -> None:
        if not self.is_open:
            raise PortNotOpenError()
        if self._failure:
            raise SerialException(self._failure)

    @property
    def in_waiting(self) -> int:
        self._check()
        with self.lock:
            return len(self._rx) if self._thread else self.board.host_in_waiting

    @property
    def out_waiting(self) -> int:
        self._check()
        with self.lock:
            return self.board.host_out_pending

    def read(self, size: int = 1) -> bytes:
        self._check()
        if self._thread is None:
            board = self.board
            if board.host_in_waiting < size and self._timeout != 0:
                self._advance(MAX_BLOCK_S if self._timeout is None else self._timeout, size)
            return board.host_read(size)
        deadline = None if self._timeout is None else time.monotonic() + self._timeout
        with self._data:
            while len(self._rx) < size and not self._failure and self.is_open:
                if deadline is None:
                    self._data.wait(0.05)
                    continue
                left = deadline - time.monotonic()
                if left <= 0:
                    break
                self._data.wait(left)
            out = bytes(self._rx[:size])
            del self._rx[:size]
        if not out:
            self._check()
        return out

    def write(self, data) -> int:
        self._check()
        data = bytes(data)
        with self.lock:
            self.board.host_write(data)
        return len(data)

    def flush(self) -> None:
        """Wait (in virtual time: run) until every written byte has reached the firmware's UART."""
        while self.out_waiting:
            if self._thread is None:
                self._advance(10.0 / self._baudrate)
            else:
                time.sleep(0.0005)

    def reset_input_buffer(self) -> None:
        self._check()
        with self.lock:
            self._rx.clear()
            if self._thread is None:
                self.board.host_read()

    def reset_output_buffer(self) -> None:
        self._check()
        with self.lock:
            self.board.discard_host_in()

    def cancel_read(self) -> None:
        with self._data:
            self._data.notify_all()


class _PacedClock:
    """Simulated time of a port whose thread paces the board to the wall clock
    at a factor: `sleep` waits until the board has run that far."""

    def __init__(self, port: Serial) -> None:
        self._port = port

    def now(self) -> float:
        with self._port.lock:
            return self._port.board.time

    def sleep(self, seconds: float) -> None:
        port = self._port
        with port._data:
            end = port.board.time + seconds
            while port.board.time < end and not port._failure and port._thread is not None:
                port._data.wait(0.05)
