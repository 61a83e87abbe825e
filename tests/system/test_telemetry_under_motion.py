"""Telemetry reads interleaved with a stream of motion frames on the real ELF.

Host bytes arriving during a READ delay the bus UDRE interrupt behind the host
RX interrupt; every read must still be heard by its servo and answered (a
flake of the climb on simavr:// was a READ judged cut short by the board
model, the servo silent, the telemetry reported not answered). SYNC_WRITEs streamed while still being built also park
the transmitter mid-packet, where simavr's TX pump keeps its old phase: byte ends
must be simavr's, checked against the TXC raises it reports."""
import bisect

import pytest
from simhost import split_packets

TELEM_ANSWERED = 1
ALL = (1 << 25) - 1


def update(k: int) -> dict:
    return dict(n_joints=18, n_wheels=7, goal=[(300 + k + 7 * i) % 1024 for i in range(18)],
                wheel_speed=[(100 + k) % 1024] * 7)


# leads shift the stream against simavr's TX pump; at 15 and 25 us the board's old
# phase guess judged a packet-ending byte cut that simavr had ended in time
@pytest.mark.parametrize("lead_us", [0, 15, 25, 40])
def test_every_read_answered_while_motion_streams(board, host, lead_us):
    board.run_for(lead_us * 1e-6)
    rounds, answered = 10, []
    for r in range(rounds):
        host.send("READ", mask=ALL)
        for k in range(12):                      # one UPDATE frame per 5.8-6.4 ms: the 115200 link full
            host.send("UPDATE", **update(12 * r + k))
            board.run_for(0.0058 + 0.0001 * (k % 7))
        board.run_for(0.03)
        answered += host.take("TELEMETRY")
    assert len(answered) == 25 * rounds
    assert [m.id for m in answered if not m.flags & TELEM_ANSWERED] == []
    # every READ reached the bus whole, with the driver on for all of it
    reads = [p for p in split_packets(bytes(b.byte for b in board.bus_tx if b.heard)) if p[4] == 0x02]
    assert len(reads) == 25 * rounds
    assert all(b.heard for b in board.bus_tx)
    # the byte ends the board judged by are simavr's own: each TXC it raised lands on one
    ends = sorted(b.end for b in board.bus_tx)
    assert board.bus_txc
    for c in board.bus_txc:
        i = bisect.bisect_right(ends, c)
        assert i and c - ends[i - 1] <= 4
    host.send("GET_STATUS")
    status = host.wait_for("STATUS")
    assert status.servo_timeouts == 0 and status.overruns == 0 and status.frames_lost == 0
