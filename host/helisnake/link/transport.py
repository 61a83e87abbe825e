"""Frames over a pyserial port: write with capture, read and decode, hand each message
to the owner's dispatch, and wait until a message matches or a deadline passes.

Single-threaded by design: bytes are read only while the owner waits or polls.

The line check: of every LINE_WINDOW bytes that arrive, more than GARBLED_SHARE outside
good frames is a line whose rate is not the bridge's (a wrong --host-baud garbles every
byte) or a damaged line, and raises LinkGarbled, a link fault: left to itself it would
show as the servos' (goals that never arrive: "joints did not reach the coil"). A healthy line loses at most a frame cut by a bridge reset
(MAX_WIRE bytes, 17 % of a window); a servo that does not answer still sends good frames."""

from __future__ import annotations

from collections.abc import Callable

import serial

from helisnake.link.clock import Clock
from helisnake.link.errors import LinkGarbled, LinkLost
from helisnake.protocol import codec
from helisnake.protocol.spec import HOST_BAUD_DEFAULT, MAX_WIRE

Match = Callable[[codec.Frame, codec.Message], bool]
Capture = Callable[[float, str, bytes], None]
INBOX_MAX = 64  # unclaimed replies of long-finished requests are dropped beyond this
LINE_WINDOW = 512  # bytes received per judgement of the line (the line check)
GARBLED_SHARE = 0.25  # of them outside good frames: a garbled line
GARBLED_MIN = 16  # bytes that did not decode, at least, to call an unanswered request garbled


def garbled_text(port: serial.SerialBase, bad: int, rx: int) -> str:
    """Why a line's bytes do not decode, and what to check."""
    if port.baudrate == HOST_BAUD_DEFAULT:
        why = (f"the line is damaged, or the bridge runs at another rate than the host's {port.baudrate} "
               f"bit/s, the firmware's default (check --host-baud)")
    else:
        why = (f"the line's rate is not the bridge's (the host's is {port.baudrate} bit/s, the firmware's "
               f"default {HOST_BAUD_DEFAULT}: check --host-baud) or the line is damaged")
    return (f"the bytes from the bridge on {port.port} do not decode: {bad} of {rx} outside good "
            f"frames, so {why}; a link fault, not the servos'")


class FrameTransport:
    """The byte side of a bridge session. `dispatch(frame, msg, now)` sees every decoded
    message first and returns False to keep it out of the inbox that `wait()` reads."""

    def __init__(self, port: serial.SerialBase, clock: Clock,
                 dispatch: Callable[[codec.Frame, codec.Message, float], bool],
                 capture: Capture | None = None) -> None:
        self.port = port
        self.clock = clock
        self.capture = capture
        self._dispatch = dispatch
        self.enc = codec.FrameEncoder()
        self.dec = codec.FrameDecoder()
        self.last_tx = self.last_rx = clock.now()
        self._inbox: list[tuple[codec.Frame, codec.Message]] = []
        self.rx_bytes = 0  # every byte read (the line check)
        self._window = (0, 0)  # rx_bytes and the decoder's bytes_ok where the window began

    def restart(self) -> None:
        """Forget received bytes and frames (a new session): a fresh decoder, an empty inbox."""
        self.port.reset_input_buffer()
        self.dec = codec.FrameDecoder()
        self._inbox.clear()
        self.rx_bytes = 0
        self._window = (0, 0)

    def undecoded(self) -> int:
        """Bytes read that are neither in good frames nor in the frame still arriving."""
        return self.rx_bytes - self.dec.bytes_ok - self.dec.pending

    def _check_line(self) -> None:
        rx0, ok0 = self._window
        rx = self.rx_bytes - rx0
        if rx < LINE_WINDOW:
            return
        bad = rx - (self.dec.bytes_ok - ok0) - self.dec.pending
        self._window = (self.rx_bytes, self.dec.bytes_ok)
        if bad > GARBLED_SHARE * rx:
            raise LinkGarbled(garbled_text(self.port, bad, rx))

    def write(self, data: bytes) -> None:
        try:
            self.port.write(data)
        except serial.SerialException as e:
            raise LinkLost(f"write to {self.port.port} failed: {e}") from e
        self.last_tx = self.clock.now()

    def send_payload(self, msg_id: int, payload: bytes) -> int:
        """Frame and write one message; returns its sequence number."""
        seq = self.enc.seq
        wire = codec.frame_from_payload(seq, msg_id, payload)
        self.enc.seq = (seq + 1) & 0xFF
        self.write(wire)
        if self.capture:
            self.capture(self.last_tx, "tx", wire)
        return seq

    def wait(self, match: Match, deadline: float) -> codec.Message | None:
        """Handle incoming frames until `match` accepts one (returned) or the deadline."""
        while True:
            items, self._inbox = self._inbox, []
            for frame, msg in items:
                if match(frame, msg):
                    return msg
            left = deadline - self.clock.now()
            if left <= 0:
                return None
            self.pump(left)

    def pump(self, timeout: float | None) -> None:
        """Read what is there (or wait up to `timeout` s for the first byte) and dispatch it.
        The port's own timeout is put back afterwards, whatever happens."""
        port = self.port
        saved = port.timeout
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
                data += port.read_until(b"\x00", MAX_WIRE)
        except serial.SerialException as e:
            raise LinkLost(f"read from {port.port} failed: {e}") from e
        finally:
            if port.timeout != saved:
                port.timeout = saved
        if not data:
            return
        now = self.clock.now()
        self.rx_bytes += len(data)
        frames = self.dec.feed(data)
        self._check_line()
        for frame in frames:
            self.last_rx = now
            if self.capture:
                self.capture(now, "rx", codec.frame_from_payload(frame.seq, frame.msg_id, frame.payload))
            try:
                msg = frame.message()
            except codec.ProtocolError:
                continue  # counted as good framing; a payload we cannot read is ignored
            if self._dispatch(frame, msg, now):
                self._inbox.append((frame, msg))
                del self._inbox[:-INBOX_MAX]
