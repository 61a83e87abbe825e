"""Lost frames on the host link: retries, sequence-number counting, giving up."""

import pytest

from helisnake.link import LinkLost


def test_lost_reply_is_retried(open_sim) -> None:
    link = open_sim()
    board = link.port.board
    before = link.get_status().frames_ok
    board.loss = 1.0                                    # the next reply is damaged on the wire
    board.schedule(board.now + 0.005, lambda b: setattr(b, "loss", 0.0))
    status = link.get_status()
    assert board.frames_corrupted == 1
    assert status.frames_ok == before + 2               # the bridge saw the request twice
    assert link.counters["crc_errors"] + link.counters["framing_errors"] == 1


def test_every_reply_lost_gives_link_lost(open_sim) -> None:
    link = open_sim()
    link.port.board.loss = 1.0
    with pytest.raises(LinkLost, match=r"no ACK to HOLD after 4 tries of \d+ ms"):
        link.hold()
    assert link.port.board.frames_corrupted == 4


def test_lost_frames_are_counted_from_sequence_numbers(open_sim) -> None:
    # (the IDENTIFY got through, so every later loss shows as a sequence gap)
    link = open_sim("configured=1&loss=0.05&seed=7")
    assert link.port.board.loss == 0.05
    for _ in range(30):
        link.read_telemetry()                           # ACK + 25 TELEMETRY frames per round
    board = link.port.board
    board.loss = 0.0
    link.get_status()                                   # a clean frame closes the last gap
    assert board.frames_corrupted > 20
    assert link.frames_lost == board.frames_corrupted
    assert link.counters["crc_errors"] + link.counters["framing_errors"] == board.frames_corrupted


def test_host_to_bridge_loss_is_counted_by_the_bridge(open_sim) -> None:
    link = open_sim("configured=1&seed=3")
    board = link.port.board
    board.tx_loss = 0.3   # after HELLO: a gap needs a good frame before it to be seen
    for _ in range(40):
        link.get_status()
    board.tx_loss = 0.0
    status = link.get_status()
    assert board.tx_frames_corrupted > 5
    assert status.crc_errors + status.framing_errors == board.tx_frames_corrupted
    assert status.frames_lost == board.tx_frames_corrupted
