"""A dynamixel-sdk port object wired to a VirtualBus on a virtual clock.

The SDK's PacketHandler only calls these methods; bytes it writes go onto the
bus back to back at the port's baud, replies become readable once their last
byte has arrived on the virtual clock, and the packet timeout is measured on
that same clock, so the round trips are deterministic."""
from __future__ import annotations

from helisnake.sim.bus import VirtualBus


class VirtualBusPort:
    def __init__(self, bus: VirtualBus, baudrate: int = 1_000_000) -> None:
        self.bus = bus
        self.baudrate = baudrate
        self.is_open = True
        self.is_using = False
        self.now = 0.0
        self.rx: list[tuple[float, int]] = []   # (arrival time, byte)
        self.deadline = 0.0

    def byte_time(self) -> float:
        return self.bus.byte_time(self.baudrate)

    def clearPort(self) -> None:
        self.rx.clear()

    def writePort(self, packet: list[int]) -> int:
        replies = self.bus.receive_bytes(bytes(packet), self.now, self.baudrate)
        self.now += len(packet) * self.byte_time()
        for r in replies:
            t = r.start
            for b in r.data:
                t += self.bus.byte_time(r.bps)
                # a reply at another baud reaches this UART as garbage
                if abs(r.bps - self.baudrate) <= 0.03 * self.baudrate:
                    self.rx.append((t, b))
        return len(packet)

    def readPort(self, length: int) -> list[int]:
        out = []
        while self.rx and len(out) < length:
            t, b = self.rx.pop(0)
            self.now = max(self.now, t)
            out.append(b)
        if not out:
            self.now += self.byte_time()   # waiting costs time
        self.bus.advance_to(self.now)
        return out

    def setPacketTimeout(self, packet_length: int) -> None:
        self.deadline = self.now + packet_length * self.byte_time() + 0.016 + 0.002

    def setPacketTimeoutMillis(self, msec: float) -> None:
        self.deadline = self.now + msec / 1000.0

    def isPacketTimeout(self) -> bool:
        return self.now > self.deadline

    def getBaudRate(self) -> int:
        return self.baudrate
