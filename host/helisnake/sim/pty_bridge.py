"""The simulated bridge behind a real serial device: a pseudo-terminal whose far end is
the in-process board (``sim://`` with its options: the world, the servos, faults), run on
the wall clock by a thread.

    python -m helisnake.sim.pty_bridge ['plant=physics&pole_diameter=0.16']

prints the device's path (``/dev/pts/N``) on its first line, then serves it until
stdin closes or a signal. The host opens that path exactly as it opens
``/dev/ttyUSB0``: through the kernel's tty driver and termios, with no URL handler
and no simulator clock, so it runs on the wall clock and sees nothing but bytes; the
board models the UART and bus byte times at the firmware's default host baud
(spec.HOST_BAUD_DEFAULT). The rate the host sets on the pty (termios) is the host UART's:
within UART_TOLERANCE of the board's, bytes pass as sent; beyond it each byte is damaged
with a chance that grows to 1 at UART_LIMIT (the stop bit sampled further into the next
frame), and beyond that every byte arrives as noise, their number scaled by the ratio of
the rates, both ways, as on a real line. So a wrong --host-baud shows here as it does on
hardware: a bridge that does not answer, or one whose frames arrive damaged. When this process is not
scheduled for longer than MAX_LAG_S (a loaded machine), the board's clock slips behind the
wall clock rather than jump, so its watchdog never sees a host silence the host did not
keep. The board lives as long as
the bridge, so its servos' EEPROM and stored config carry over from one command to
the next, as a powered board's do.

stdin takes what a person does at the bench: ``plug dx117`` or ``plug rx28`` connects
one factory-fresh servo (id 1, 57143 bit/s) to the bus, as at each step of
``helisnake servo setup``; ``state`` prints one JSON line of what is on the bus (each
servo's id, model, bit/s, mode, torque and speed). A line ``quit`` (or the end of stdin)
stops the bridge.
"""

from __future__ import annotations

import errno
import fcntl
import json
import os
import random
import select
import struct
import sys
import threading
import time
import tty

import serial

from helisnake.protocol import spec
from helisnake.sim.urlhandler.protocol_sim import Serial

POLL_S = 0.0005  # wall-clock step: the longest a byte waits in either direction
MAX_LAG_S = 0.02  # the most board time run in one step; more behind the wall clock slips
BLOCK = 4096
UART_TOLERANCE = 0.02  # rate mismatch two UARTs bear with every byte intact ...
UART_LIMIT = 0.05  # ... and with none (half a bit over a 10-bit frame)
TCGETS2 = 0x802C542A  # Linux: struct termios2, whose last two words are the line's bit/s
TERMIOS2 = struct.Struct("4I1B19B2I")


def line_rate(fd: int) -> int:
    """The bit/s the tty's termios sets (the host's, on the pty's slave side)."""
    return TERMIOS2.unpack(fcntl.ioctl(fd, TCGETS2, bytes(TERMIOS2.size)))[-1]


class Line:
    """The wire between two UARTs: bytes pass as sent when the rates agree, else as noise."""

    def __init__(self, board_bps: float, seed: int = 0) -> None:
        self.board_bps = board_bps
        self._rngs = random.Random(seed), random.Random(seed + 1)  # each way's damage by its byte count

    def carry(self, data: bytes, host_bps: float, to_board: bool) -> bytes:
        rng = self._rngs[to_board]
        off = abs(host_bps / self.board_bps - 1.0)
        if not data or off <= UART_TOLERANCE:
            return data
        if off >= UART_LIMIT:
            ratio = self.board_bps / host_bps if to_board else host_bps / self.board_bps
            return rng.randbytes(max(1, round(len(data) * ratio)))
        chance = (off - UART_TOLERANCE) / (UART_LIMIT - UART_TOLERANCE)
        return bytes(rng.randrange(256) if rng.random() < chance else b for b in data)


class PtyBridge:
    """A pseudo-terminal with the board on its master side, served by a thread.

    `path` is the device to open. The slave side stays open here as well, so the tty
    outlives each host that opens and closes it; bytes the board sends while no host
    reads are dropped once the pty's buffer is full, as a UART with nobody listening
    drops them."""

    def __init__(self, options: str = "", host_bps: int = spec.HOST_BAUD_DEFAULT) -> None:
        # on virtual time: this bridge's thread runs the board to the wall clock itself
        self.sim = Serial(f"sim://?{options.lstrip('?')}", baudrate=host_bps, timeout=0)
        self.world = self.sim.world
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)  # no echo, no line discipline, until the host sets its own
        os.set_blocking(self._master, False)
        self.path = os.ttyname(self._slave)
        self.lock = threading.Lock()
        self.line = Line(host_bps)
        self.dropped = 0  # bytes the board sent that no host took
        self.slipped = 0.0  # s the board's clock fell behind the wall clock (this process starved)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, name="helisnake-pty-bridge", daemon=True)

    def start(self) -> PtyBridge:
        self._thread.start()
        return self

    def plug_in(self, model: str) -> None:
        with self.lock:
            self.sim.plug_in(model)

    def servos(self) -> list[dict[str, object]]:
        """What is on the bus, as a person with a meter would tell: each servo's id, model,
        bit/s, mode, torque and speed (speed units, signed)."""
        with self.lock:
            return [{"id": sv.id, "model": sv.model, "bps": sv.bps, "wheel_mode": sv.wheel_mode,
                     "torque": sv.torque_enabled, "speed": sv.speed} for sv in self.sim.bus.servos]

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join()
        for fd in (self._master, self._slave):
            os.close(fd)
        self.sim.close()

    def __enter__(self) -> PtyBridge:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _serve(self) -> None:
        board = self.sim.board
        wall0 = time.monotonic() - board.now
        pending = b""
        while not self._stop.is_set():
            ready, _, _ = select.select([self._master], [], [], POLL_S)
            data = b""
            if ready:
                try:
                    data = os.read(self._master, BLOCK)
                except BlockingIOError:
                    pass
            host_bps = line_rate(self._slave)
            with self.lock:
                if data:
                    self.sim.write(self.line.carry(data, host_bps, True))  # reaches the core from the board's now on
                target = time.monotonic() - wall0
                if target - board.now > MAX_LAG_S:
                    # This process was not scheduled for a while: the board's time slips
                    # rather than jump, so it never sees a host silence the host did not keep.
                    self.slipped += target - board.now - MAX_LAG_S
                    wall0 += target - board.now - MAX_LAG_S
                    target = board.now + MAX_LAG_S
                board.run_until(target)
                n = self.sim.in_waiting
                if n:
                    pending += self.line.carry(self.sim.read(n), host_bps, False)
            if pending:
                try:
                    pending = pending[os.write(self._master, pending):]
                except BlockingIOError:
                    pass
                except OSError as e:
                    if e.errno != errno.EIO:
                        raise
                if len(pending) > BLOCK:  # nobody reads: the oldest bytes are lost
                    self.dropped += len(pending) - BLOCK
                    pending = pending[-BLOCK:]


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) > 1 or args[:1] in (["-h"], ["--help"]):
        print(__doc__)
        return 0 if args[:1] in (["-h"], ["--help"]) else 2
    try:
        bridge = PtyBridge(args[0] if args else "")
    except (serial.SerialException, ValueError) as e:
        print(f"pty_bridge: error: {e}", file=sys.stderr)
        return 1
    with bridge:
        print(bridge.path, flush=True)
        print(f"simulated bridge on {bridge.path} (world: {bridge.world.describe()}); "
              f"stdin: plug dx117 | plug rx28 | state | quit", file=sys.stderr, flush=True)
        for line in sys.stdin:
            words = line.split()
            if words == ["quit"]:
                break
            if len(words) == 2 and words[0] == "plug" and words[1] in ("dx117", "rx28"):
                bridge.plug_in(words[1])
                print(f"plugged {words[1]}", flush=True)
            elif words == ["state"]:
                print(json.dumps({"servos": bridge.servos(), "slipped_s": bridge.slipped}), flush=True)
            elif words:
                print(f"pty_bridge: unknown command {line.strip()!r}", file=sys.stderr, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
