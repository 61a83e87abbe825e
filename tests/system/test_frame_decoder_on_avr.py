"""The frame decoder as the chip runs it (its inner loop is written out in AVR
assembly, firmware/core/frame.c) against the Python reference decoder: a
damaged host stream into the real ELF, the decoder's counters read back with
GET_STATUS. The native core runs the C version of the same loop
(tests/protocol/test_corrupt_stream.py); this is the one test of the other."""
from __future__ import annotations

import random
import sys
from pathlib import Path

from helisnake.protocol import codec as P
from helisnake.protocol import spec

sys.path.insert(0, str(Path(__file__).parents[1] / "protocol"))
from test_corrupt_stream import damage  # noqa: E402

UNKNOWN_ID = 0x7E  # an id no message has: an intact frame is answered by a NACK, nothing else


def stream(seed: int, n_frames: int) -> bytes:
    rng = random.Random(seed)
    out = bytearray()
    for k in range(n_frames):
        payload = rng.randbytes(rng.randrange(0, P.MAX_PAYLOAD + 1))
        wire = bytearray(P.frame_from_payload(k & 0xFF, UNKNOWN_ID, payload))
        if rng.random() < 0.4:
            damage(rng, wire)
        out += wire
        if k % 50 == 7:  # a body longer than any frame, then the delimiter that ends it
            out += bytes(rng.randrange(1, 256) for _ in range(spec.MAX_BODY + rng.randrange(1, 40))) + b"\x00"
        if k % 50 == 21:  # a lone code byte, and an empty frame
            out += b"\x01\x00\x00"
    return bytes(out)


def decoder_counts(msg) -> dict[str, int]:
    return {k: getattr(msg, k) for k in ("frames_ok", "crc_errors", "framing_errors", "overruns")}


def test_the_chips_decoder_counts_a_damaged_stream_as_the_reference_does(host, board):
    assert UNKNOWN_ID not in spec.BY_ID
    data = stream(21, 300)
    host.send("GET_STATUS")
    before = decoder_counts(host.wait_for("STATUS"))
    for i in range(0, len(data), 2000):  # paced: the board runs while the line is busy
        host.send_wire(data[i:i + 2000])
        board.run_for(2000 * 11 / 250_000)
    board.run_for(0.02)
    get_status = host.enc.encode("GET_STATUS")
    host.send_wire(get_status)
    after = decoder_counts(host.wait_for("STATUS", 0.5))
    ref = P.FrameDecoder()
    frames = ref.feed(data + get_status)
    want = {k: ref.counters()[k] for k in after}
    got = {k: after[k] - before[k] for k in after}
    assert got == want
    # the stream was damaged enough to reach every path: good frames, bad CRCs, broken COBS, overlong
    assert min(want["frames_ok"], want["crc_errors"], want["framing_errors"]) > 10 and want["overruns"] >= 6
    nacks = host.take("NACK")
    assert len(nacks) == len(frames) - 1 and all(n.msg_id == UNKNOWN_ID for n in nacks)
