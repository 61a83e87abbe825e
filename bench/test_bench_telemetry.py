"""Telemetry rates (issues 10, 21): the bridge's sweep of all 25 servos on the real
ELF under simavr, DRIVE streaming at 100 Hz, at host 115200, 250k, 500k and 1M,
each at the shortest period the CONFIG rule accepts; the share of the wire's
limit is computed from the bytes on a real 10-bit wire. Next to
the best a PC can do without the bridge, dynamixel-sdk reading each servo in
turn through a USB-RS485 adapter whose latency timer is 1 ms or 16 ms, on the
simulated bus. Figures are printed and written to build/bench-telemetry.json."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import dynamixel_sdk as sdk
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "tests" / "system"), str(ROOT / "tests" / "sim")]

from helisnake.protocol.spec import RETURN_DELAY_SETUP  # noqa: E402
from helisnake.sim import servo as sv  # noqa: E402
from helisnake.sim.bus import default_bus  # noqa: E402
from sdk_port import VirtualBusPort  # noqa: E402
from test_telemetry_stream import stream  # noqa: E402

FIGURES: dict[str, object] = {}
OUT = ROOT / "build" / "bench-telemetry.json"
IDS = list(range(1, 19)) + list(range(21, 28))
USB_FRAME = 0.001             # full-speed USB: a bulk transfer waits for the next 1 ms frame


@pytest.fixture(scope="module", autouse=True)
def report():
    yield
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(FIGURES, indent=2))
    print("\n== bench-telemetry ==")
    for k, v in FIGURES.items():
        print(f"  {k}: {v}")


def elf_for(host_baud: int) -> Path:
    build = ROOT / "build" / f"fw-host{host_baud}"
    subprocess.run(["make", "-s", "firmware", f"FW_BUILD={build.relative_to(ROOT)}", f"HOST_BAUD={host_baud}",
                    "HOST_BAUD_INEXACT=1"], cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
    return build / "helisnake.elf"


def shortest_period_ms(host_baud: int) -> int:
    """The shortest sweep period the CONFIG rule accepts for 25 servos: per
    servo the slower of its READ on the bus (8 + 14 bytes at 11 bit times at
    1 Mbit/s, the return delay) and its 20-byte TELEMETRY frame on the host
    line at 11 bit times; whole ms, rounded up."""
    us = max((8 + 14) * 11 + 2 * RETURN_DELAY_SETUP, 20 * 11 * 1e6 / host_baud)
    return int(-(-25 * us // 1000))


def wire_limit_hz(host_baud: int) -> float:
    """The wire's limit per servo on real 10-bit bytes, from the bytes: each
    read is 8 + 14 bus bytes plus the return delay on the bus, and a 20-byte
    TELEMETRY frame on the host line; DRIVE at 100 Hz takes 29 bus bytes of
    each 10 ms. The slower line sets it."""
    bus_s = (8 + 14) * 10 / 1e6 + 2 * RETURN_DELAY_SETUP * 1e-6
    bus_free = 1 - 100 * 29 * 10 / 1e6
    host_s = 20 * 10 / host_baud
    return min(bus_free / bus_s, 1 / host_s) / 25


# every host rate at the shortest period the bridge accepts for it
@pytest.mark.parametrize("host_baud", [115200, 250000, 500000, 1000000])
def test_bridge_sweep(host_baud):
    period_ms = shortest_period_ms(host_baud)
    f = stream(elf_for(host_baud), host_baud, period_ms, seconds=0.5)
    limit = wire_limit_hz(host_baud)
    f["period_ms"] = period_ms
    f["wire_limit_servo_hz_10bit"] = round(limit, 1)
    f["share_of_wire_limit"] = round(f["min_hz"] / limit, 3)
    f["host_line_max_servo_hz_11bit"] = round(host_baud / 11 / 20 / 25, 1)
    f["meets_target"] = f["min_hz"] >= 100 and f["min_hz"] / limit >= 0.6 if host_baud == 1000000 else None
    # issue 21: a sweep READ <= 3000 cycles of CPU (the BUSY pin, DRIVE's share in)
    f["read_cycles_target"] = 3000
    FIGURES[f"bridge_host_{host_baud}"] = {k: round(v, 3) if k.startswith("share") else round(v, 1) if isinstance(v, float)
                                           else v for k, v in f.items()}
    assert f["drive_packets_hz"] >= 99.0 and f["unanswered"] == 0 and f["tx_dropped"] == 0


class UsbAdapterPort(VirtualBusPort):
    """A USB-RS485 adapter (FTDI-like) on the simulated bus: a write leaves at the
    next USB frame; received bytes reach the PC when the latency timer has run
    since the last byte (a short reply never fills the 62-byte packet), at the
    next USB frame after that."""

    def __init__(self, bus, latency_s: float) -> None:
        super().__init__(bus)
        self.latency = latency_s

    def _frame(self, t: float) -> float:
        return (int(t / USB_FRAME) + 1) * USB_FRAME

    def writePort(self, packet):
        self.now = self._frame(self.now)
        n = super().writePort(packet)
        if self.rx:
            ready = self._frame(self.rx[-1][0] + self.latency)
            self.rx = [(max(t, ready), b) for t, b in self.rx]
        return n

    def readPort(self, length):
        if self.rx and self.rx[0][0] > self.now:
            self.now = self.rx[0][0]             # the SDK polls; the PC sees nothing until then
        return super().readPort(length)


@pytest.mark.parametrize("latency_ms", [1, 16])
def test_sdk_reads_each_servo_in_turn(latency_ms):
    bus = default_bus(baud=1)
    for s in bus.servos:
        s._put(sv.RETURN_DELAY, RETURN_DELAY_SETUP)
    port = UsbAdapterPort(bus, latency_ms / 1000)
    ph = sdk.PacketHandler(1.0)
    t0, reads, next_drive = port.now, 0, 0.0
    while port.now - t0 < 1.0:
        if port.now >= next_drive:               # DRIVE at 100 Hz: one SYNC_WRITE, no reply
            group = sdk.GroupSyncWrite(port, ph, 32, 2)
            for i in IDS[18:]:
                group.addParam(i, [100, 0])
            group.txPacket()
            next_drive += 0.01
        data, result, _ = ph.readTxRx(port, IDS[reads % 25], 36, 8)
        assert result == sdk.COMM_SUCCESS and len(data) == 8
        reads += 1
    hz = reads / 25 / (port.now - t0)
    FIGURES[f"sdk_usb_latency_{latency_ms}ms"] = {"per_servo_hz": round(hz, 1),
                                                  "reads_per_s": round(reads / (port.now - t0), 1)}
    assert hz > 0
