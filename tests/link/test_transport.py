"""FrameTransport.pump on a real pyserial port (loop://): what it does to the port."""
from __future__ import annotations

import pytest
import serial

from helisnake.link.clock import RealClock
from helisnake.link import transport as transport_mod
from helisnake.link.errors import LinkGarbled, LinkLost
from helisnake.link.transport import FrameTransport
from helisnake.protocol import codec
from helisnake.protocol.spec import Msg


def transport(timeout: float | None) -> tuple[serial.SerialBase, FrameTransport, list]:
    port = serial.serial_for_url("loop://", timeout=timeout)
    seen: list = []
    return port, FrameTransport(port, RealClock(), lambda f, m, now: seen.append(m) or True), seen


@pytest.mark.parametrize("timeout", [None, 0.25])
def test_pump_puts_the_ports_timeout_back(timeout):
    port, t, seen = transport(timeout)
    t.pump(0.01)                                      # nothing there: waits for a first byte
    assert port.timeout == timeout
    wire = codec.frame_from_payload(0, Msg.ACK, bytes([0, Msg.HOLD]))
    port.write(wire[:-1])                             # inside a frame: reads on to its delimiter
    t.pump(0.01)
    assert port.timeout == timeout
    port.write(b"\x00")
    t.pump(0.01)
    assert [m.name for m in seen] == ["ACK"] and port.timeout == timeout


def test_pump_puts_the_timeout_back_when_the_read_fails(monkeypatch):
    port, t, _ = transport(0.25)

    def broken(size: int = 1) -> bytes:
        raise serial.SerialException("device disconnected")
    monkeypatch.setattr(port, "read", broken)
    with pytest.raises(LinkLost, match="device disconnected"):
        t.pump(0.01)
    assert port.timeout == 0.25


# --- the line check: bytes that arrive against the bytes good frames account for ------

def _ack(seq: int) -> bytes:
    return codec.frame_from_payload(seq & 0xFF, Msg.ACK, bytes([seq & 0xFF, Msg.HOLD]))


def _feed(port, t, data: bytes, chunk: int = 40) -> None:
    for i in range(0, len(data), chunk):
        port.write(data[i:i + chunk])
        t.pump(0)


def test_the_decoder_counts_the_bytes_of_good_frames_and_idle_fill_only():
    dec = codec.FrameDecoder()
    good = [_ack(i) for i in range(5)]
    damaged = bytearray(_ack(9))
    damaged[3] ^= 0x40  # a flipped bit: the CRC fails
    dec.feed(b"\x00\x00" + b"".join(good) + bytes(damaged) + _ack(6)[:5])
    assert good[0][0] == 0  # each frame leads with a delimiter: idle fill, as the two before
    # the good frames' wire lengths (not the decoder's own count), and the leading delimiters
    # of the damaged frame and of the one cut short
    assert dec.bytes_ok == 2 + sum(len(w) for w in good) + 2
    assert dec.crc_errors == 1 and dec.pending == 4


def test_a_garbled_line_is_a_link_fault_naming_the_rate():
    import random
    port, t, seen = transport(0)
    port.baudrate = 57600
    noise = random.Random(1).randbytes(transport_mod.LINE_WINDOW)  # a wrong baud: every byte noise
    with pytest.raises(LinkGarbled, match=r"do not decode.*host's is 57600 bit/s.*--host-baud.*not the servos'"):
        _feed(port, t, noise)
    assert isinstance(LinkGarbled("x"), LinkLost)  # the climber's link-lost path: hold, one line


def test_a_healthy_line_that_loses_a_frame_to_a_reset_is_not_garbled():
    port, t, seen = transport(0)
    frames = b"".join(_ack(i) for i in range(3 * transport_mod.LINE_WINDOW // len(_ack(0))))
    cut = _ack(200)[:-1][: spec_max_wire()]  # a bridge reset cuts a frame short (at most one wire frame)
    _feed(port, t, cut + b"\x00" + frames)
    assert len(seen) >= 3 * transport_mod.LINE_WINDOW // len(_ack(0))


def test_a_damaged_line_losing_a_third_of_its_frames_is_garbled():
    port, t, seen = transport(0)
    stream = bytearray()
    for i in range(200):
        w = bytearray(_ack(i))
        if i % 3 == 0:
            w[2] ^= 0x10
        stream += w
    with pytest.raises(LinkGarbled):
        _feed(port, t, bytes(stream))


def spec_max_wire() -> int:
    from helisnake.protocol.spec import MAX_WIRE
    return MAX_WIRE
