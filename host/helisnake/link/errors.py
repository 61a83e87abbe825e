"""What can go wrong on the host <-> bridge link, and the words for a bridge's NACK."""

from __future__ import annotations

from helisnake.errors import HelisnakeError
from helisnake.protocol import codec
from helisnake.protocol.spec import NackReason


class LinkError(HelisnakeError):
    """Something went wrong on the host <-> bridge link."""


class LinkLost(LinkError):
    """The bridge stopped answering."""


class LinkGarbled(LinkLost):
    """Bytes arrive from the bridge but do not decode: the line's rate is not the bridge's
    (a wrong --host-baud), or the line is damaged. Not the servos' fault."""


class HandshakeRefused(LinkError):
    """Host and bridge cannot talk: different protocol spec or firmware version."""


class BridgeNack(LinkError):
    """The bridge refused a message. `reason` is a NackReason, `detail` its detail byte."""

    def __init__(self, message: str, msg_id: int, reason: int, detail: int) -> None:
        super().__init__(message)
        self.msg_id = msg_id
        self.reason = reason
        self.detail = detail

    @classmethod
    def of(cls, msg_id: int, reason: int, detail: int) -> BridgeNack:
        """The NACK of message `msg_id`, with a message that says what was refused and why."""
        return cls(nack_text(msg_id, reason, detail), msg_id, reason, detail)


class BridgeReset(LinkError):
    """The bridge restarted and lost the session; the client opened a new one, but
    streamed commands sent in between were dropped."""


class ServoNoReply(LinkError):
    """A PASSTHROUGH instruction got no (valid) status packet from the servo."""


def nack_text(msg_id: int, reason: int, detail: int) -> str:
    try:
        m = codec.message_spec(msg_id)
        name = m.name
    except codec.ProtocolError:
        m, name = None, f"0x{msg_id:02X}"
    try:
        why = NackReason(reason).name
    except ValueError:
        why = f"reason {reason}"
    if reason in (NackReason.OUT_OF_RANGE, NackReason.BAD_CONFIG) and m and detail < len(m.fields):
        what = f"field {m.fields[detail].name!r}"
    elif reason == NackReason.UNKNOWN_SERVO:
        what = f"servo index {detail} is not in the bridge's servo table"
    elif reason == NackReason.BAD_LENGTH:
        what = f"expected payload length {detail}" if detail else "payload length does not match"
    elif reason == NackReason.UNKNOWN_MSG:
        what = f"message id 0x{detail:02X}"
    elif reason == NackReason.NO_SESSION:
        what = "no HELLO since the bridge reset"
    elif reason == NackReason.BUSY:
        what = "the bridge is busy (a passthrough in flight, or motion waiting for the bus): try again"
    elif reason == NackReason.MOVING:
        what = f"wheel index {detail} is commanded to turn: hold() first"
    elif reason == NackReason.NO_BOOTLOADER:
        what = "this firmware has no bootloader"
    else:
        what = f"detail {detail}"
    return f"bridge refused {name}: {why} ({what})"
