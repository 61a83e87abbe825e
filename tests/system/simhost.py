"""Host side of the system tests: frames to the simulated board and back."""
from __future__ import annotations

from helisnake.protocol import codec as protocol
from helisnake.protocol import spec as protocol_spec
from helisnake.protocol.spec import RETURN_DELAY_SETUP
from helisnake.sim.simavr_board import SimavrBoard

JOINT_IDS = list(range(1, 19))
WHEEL_IDS = list(range(21, 28))


class Host:
    """The host end of the link, driving the board's clock itself."""

    def __init__(self, board: SimavrBoard) -> None:
        self.board = board
        self.enc = protocol.FrameEncoder()
        self.dec = protocol.FrameDecoder()
        self.inbox: list[protocol.Message] = []

    def send_wire(self, wire: bytes) -> int:
        return self.board.host_write(wire)

    def send(self, msg: str, **fields) -> int:
        """Send one frame; returns the cycle its last byte has fully arrived."""
        return self.send_wire(self.enc.encode(msg, **fields))

    def poll(self) -> None:
        for f in self.dec.feed(self.board.host_read()):
            self.inbox.append(f.message())

    def wait_for(self, name: str, timeout: float = 0.2) -> protocol.Message:
        end = self.board.cycle + self.board.cycles(timeout)
        while True:
            self.poll()
            for i, m in enumerate(self.inbox):
                if m.name == name:
                    return self.inbox.pop(i)
            if self.board.cycle >= end:
                raise AssertionError(f"no {name} within {timeout} s; got {self.inbox}")
            self.board.run_until(min(end, self.board.cycle + self.board.cycles(0.001)), stop_on_host_bytes=1)

    def take(self, name: str) -> list[protocol.Message]:
        self.poll()
        got = [m for m in self.inbox if m.name == name]
        self.inbox = [m for m in self.inbox if m.name != name]
        return got

    def hello(self) -> protocol.Message:
        self.send("HELLO", spec_hash=protocol_spec.SPEC_HASH)
        return self.wait_for("IDENTIFY")

    def configure(self, watchdog_ms: int) -> None:
        """Apply and save the robot's servo table (as protocol/vectors assume it) and let the
        EEPROM write finish (simavr writes a cell at once; the chip takes 8.5 ms)."""
        self.send("CONFIG", bus_baud=1, watchdog_ms=watchdog_ms, telemetry_mask=0, telemetry_period_ms=0,
                  joint_speed=100, n_joints=18, n_wheels=7, return_delay=250, ids=JOINT_IDS + WHEEL_IDS)
        self.wait_for("ACK")
        self.send("SAVE_CONFIG")
        self.wait_for("ACK")
        self.board.run_for(0.1)

    def stream_all(self, period_ms: int) -> None:
        """Telemetry of all 25 servos every `period_ms`, the servos' return delay as `helisnake
        servo` sets them up; the first (partial) round's frames dropped."""
        self.send("CONFIG", bus_baud=1, watchdog_ms=250, telemetry_mask=(1 << 25) - 1,
                  telemetry_period_ms=period_ms, joint_speed=100, n_joints=18, n_wheels=7,
                  return_delay=RETURN_DELAY_SETUP, ids=JOINT_IDS + WHEEL_IDS)
        self.wait_for("ACK")
        self.board.run_for(0.05)
        self.take("TELEMETRY")


def split_packets(data: bytes) -> list[bytes]:
    """Dynamixel packets from a run of bus bytes (FF FF id len ...)."""
    out, i = [], 0
    while i + 4 <= len(data):
        if data[i] == 0xFF and data[i + 1] == 0xFF:
            n = data[i + 3] + 4
            out.append(bytes(data[i:i + n]))
            i += n
        else:
            i += 1
    return out
