"""Host <-> bridge protocol in pure Python: CRC, COBS, frames, every message.

The message layouts come from the generated tables in protocol.spec; the
validation order and NACK reasons are the same as the C decoders (SPEC.md,
"Validation"), so a payload the bridge refuses is refused here too.

    wire = encode_frame(7, "DRIVE", speed=300)
    dec = FrameDecoder()
    for frame in dec.feed(wire):
        print(frame.seq, frame.message())   # 7 DRIVE(speed=300)
"""
from __future__ import annotations

import binascii
from dataclasses import dataclass
from typing import Any, Iterable, Mapping

from cobs import cobs as _cobs

from . import spec
from .spec import (CRC16_INIT, CRC16_POLY, FRAME_DELIMITER, MAX_PAYLOAD,
                   SPEC_HASH, FieldSpec, MessageSpec, Msg, NackReason)

if CRC16_POLY != 0x1021:  # binascii.crc_hqx computes the CCITT polynomial only
    raise ImportError(f"protocol spec CRC polynomial 0x{CRC16_POLY:04X} is not CRC-16/CCITT's 0x1021")

__all__ = ["ProtocolError", "FramingError", "CrcError", "SpecMismatchError", "Message", "Frame",
           "crc16", "cobs_encode", "cobs_decode", "encode_payload", "decode_payload", "encode_frame",
           "frame_from_payload", "crc_trailer", "decode_frame", "FrameDecoder", "FrameEncoder", "message_spec",
           "check_identify", "SPEC_HASH", "Msg", "NackReason"]

_TYPE_BOUNDS = {"u8": (1, 0, 0xFF), "u16": (2, 0, 0xFFFF), "u32": (4, 0, 0xFFFFFFFF),
                "i16": (2, -0x8000, 0x7FFF)}


class ProtocolError(ValueError):
    """Bad message or frame. reason/detail are the NACK the bridge would send, when there is one."""

    def __init__(self, text: str, reason: NackReason | None = None, detail: int = 0):
        super().__init__(text)
        self.reason = reason
        self.detail = detail


class FramingError(ProtocolError):
    """Broken COBS structure, a frame too short or too long."""


class CrcError(ProtocolError):
    """The frame's CRC-16 does not match its contents."""


class SpecMismatchError(ProtocolError):
    """Host and bridge were built from different protocol specs."""


# ------------------------------------------------------------------ CRC, COBS
# Both are standard algorithms with well-kept C implementations; the firmware's own
# (firmware/core/crc16.c, cobs.c) are checked against the same libraries in the tests.
def crc16(data: bytes, crc: int = CRC16_INIT) -> int:
    """CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, no reflection, xorout 0
    (binascii.crc_hqx is exactly this CRC with the init passed in)."""
    return binascii.crc_hqx(data, crc)


def cobs_encode(data: bytes) -> bytes:
    """COBS without the delimiter: no 0x00 in the result."""
    return _cobs.encode(data)


def cobs_decode(data: bytes) -> bytes:
    """Inverse of cobs_encode; FramingError if data holds 0x00 or ends inside a block."""
    if 0 in data:
        raise FramingError(f"COBS data holds 0x00 at offset {data.index(0)}")
    try:
        return _cobs.decode(data)
    except _cobs.DecodeError as e:
        raise FramingError(f"COBS block runs past the end of the frame ({e})") from e


# ------------------------------------------------------------------ messages
@dataclass(frozen=True)
class Message:
    """A decoded message: name plus field values (arrays as lists)."""

    name: str
    fields: Mapping[str, Any]

    @property
    def id(self) -> int:
        return spec.BY_NAME[self.name].id

    def __getattr__(self, item: str) -> Any:
        try:
            return self.fields[item]
        except KeyError:
            raise AttributeError(f"{self.name} has no field {item!r}") from None

    def __getitem__(self, item: str) -> Any:
        return self.fields[item]

    def __repr__(self) -> str:
        return f"{self.name}({', '.join(f'{k}={v!r}' for k, v in self.fields.items())})"


def message_spec(msg: str | int) -> MessageSpec:
    """The table entry for a message name or id; ProtocolError if unknown."""
    table = spec.BY_NAME if isinstance(msg, str) else spec.BY_ID
    key = msg.upper() if isinstance(msg, str) else int(msg)
    if key not in table:
        shown = repr(msg) if isinstance(msg, str) else f"0x{int(msg):02X}"
        raise ProtocolError(f"unknown message {shown}", NackReason.UNKNOWN_MSG,
                            int(msg) & 0xFF if not isinstance(msg, str) else 0)
    return table[key]


def _count(f: FieldSpec, values: Mapping[str, int]) -> int | None:
    """Element count of an array from already-known scalars; None for 'rest'."""
    kind = f.count[0]
    if kind == "rest":
        return None
    if f.when and not values[f.when[0]] & f.when[1]:
        return 0
    if kind == "const":
        return f.count[1]
    if kind == "field":
        return values[f.count[1]]
    if kind == "popcount":
        return bin(values[f.count[1]]).count("1")
    return values[f.count[1]] + values[f.count[2]]  # sum


def _check_value(m: MessageSpec, f: FieldSpec, v: Any) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise ProtocolError(f"{m.name}.{f.name}: {v!r} is not an integer",
                            NackReason.OUT_OF_RANGE, f.index)
    _, tlo, thi = _TYPE_BOUNDS[f.type]
    lo, hi = f.range or (tlo, thi)
    if not lo <= v <= hi:
        raise ProtocolError(f"{m.name}.{f.name} = {v} outside {lo}..{hi}",
                            NackReason.OUT_OF_RANGE, f.index)
    return v


def _pack(f: FieldSpec, v: int) -> bytes:
    return v.to_bytes(_TYPE_BOUNDS[f.type][0], "little", signed=f.type == "i16")


def _complete_fields(m: MessageSpec, given: dict[str, Any]) -> dict[str, Any]:
    """Fill scalars that are implied by the arrays: a plain count field, or a when-flag."""
    values = dict(given)
    for f in m.fields:
        if not f.count or f.name not in given:
            continue
        if f.count[0] == "field" and f.count[1] not in values:
            values[f.count[1]] = len(given[f.name])
        if f.when and f.when[0] not in values:
            values[f.when[0]] = f.when[1] if len(given[f.name]) else 0
    for f in m.fields:
        if f.when and f.when[0] not in values:
            values[f.when[0]] = 0
    return values


def encode_payload(msg: str | int, /, **fields: Any) -> bytes:
    """Payload bytes of one message; ProtocolError (with the NACK reason) on bad fields."""
    m = message_spec(msg)
    names = {f.name for f in m.fields}
    extra = sorted(set(fields) - names)
    if extra:
        raise ProtocolError(f"{m.name} has no field(s) {', '.join(extra)}; fields: "
                            f"{', '.join(f.name for f in m.fields) or 'none'}")
    values = _complete_fields(m, fields)
    out = bytearray()
    for f in m.fields:
        if f.count is None:
            if f.name not in values:
                raise ProtocolError(f"{m.name}.{f.name} missing")
            out += _pack(f, _check_value(m, f, values[f.name]))
            continue
        seq = list(values.get(f.name, []))
        want = _count(f, values)
        if want is not None and len(seq) != want:
            raise ProtocolError(f"{m.name}.{f.name}: {len(seq)} value(s) given, the count "
                                f"({_describe_count(f)}) says {want}", NackReason.BAD_LENGTH, 0)
        if len(seq) > f.max_count:
            raise ProtocolError(f"{m.name}.{f.name}: {len(seq)} values, at most {f.max_count}",
                                NackReason.OUT_OF_RANGE, f.index)
        for v in seq:
            out += _pack(f, _check_value(m, f, v))
    return bytes(out)


def _describe_count(f: FieldSpec) -> str:
    kind = f.count[0]
    text = {"const": lambda: str(f.count[1]), "field": lambda: f.count[1],
            "popcount": lambda: f"popcount({f.count[1]})",
            "sum": lambda: f"{f.count[1]} + {f.count[2]}"}[kind]()
    return f"{text} when {f.when[0]} & {f.when[1]}" if f.when else text


def decode_payload(msg_id: int, payload: bytes) -> Message:
    """Decode and validate one payload exactly as the C decoders do.

    Order: length of the scalar head; each scalar's range; each array count;
    total length; each array element's range. The first failure raises."""
    m = message_spec(msg_id)
    n = len(payload)
    fixed = not any(f.count for f in m.fields)
    bad_len = (NackReason.BAD_LENGTH, m.head_len if fixed else 0)
    if (n != m.head_len) if fixed else (n < m.head_len):
        raise ProtocolError(f"{m.name}: payload {n} bytes, expected "
                            f"{'' if fixed else 'at least '}{m.head_len}", *bad_len)
    values: dict[str, Any] = {}
    pos = 0
    for f in m.fields:
        if f.count:
            continue
        size = _TYPE_BOUNDS[f.type][0]
        v = int.from_bytes(payload[pos:pos + size], "little", signed=f.type == "i16")
        pos += size
        if f.range and not f.range[0] <= v <= f.range[1]:
            raise ProtocolError(f"{m.name}.{f.name} = {v} outside {f.range[0]}..{f.range[1]}",
                                NackReason.OUT_OF_RANGE, f.index)
        values[f.name] = v
    counts = {}
    for f in m.fields:
        if not f.count:
            continue
        size = _TYPE_BOUNDS[f.type][0]
        c = _count(f, values)
        if c is None:
            rest = n - m.head_len
            if rest % size or rest // size > f.max_count:
                raise ProtocolError(f"{m.name}.{f.name}: {rest} trailing bytes, want a multiple of "
                                    f"{size} up to {size * f.max_count}", *bad_len)
            c = rest // size
        elif c > f.max_count:
            raise ProtocolError(f"{m.name}.{f.name}: count {_describe_count(f)} = {c} > {f.max_count}",
                                NackReason.OUT_OF_RANGE, f.index)
        counts[f.name] = c
    want = m.head_len + sum(_TYPE_BOUNDS[f.type][0] * counts[f.name] for f in m.fields if f.count)
    if n != want:
        raise ProtocolError(f"{m.name}: payload {n} bytes, the counts make it {want}", *bad_len)
    for f in m.fields:
        if not f.count:
            continue
        size = _TYPE_BOUNDS[f.type][0]
        arr = []
        for _ in range(counts[f.name]):
            v = int.from_bytes(payload[pos:pos + size], "little", signed=f.type == "i16")
            pos += size
            if f.range and not f.range[0] <= v <= f.range[1]:
                raise ProtocolError(f"{m.name}.{f.name}[{len(arr)}] = {v} outside "
                                    f"{f.range[0]}..{f.range[1]}", NackReason.OUT_OF_RANGE, f.index)
            arr.append(v)
        values[f.name] = arr
    return Message(m.name, {f.name: values[f.name] for f in m.fields})


# ------------------------------------------------------------------ frames
@dataclass(frozen=True)
class Frame:
    """One frame that passed COBS and CRC. The payload is not yet validated."""

    seq: int
    msg_id: int
    payload: bytes

    @property
    def name(self) -> str:
        m = spec.BY_ID.get(self.msg_id)
        return m.name if m else f"0x{self.msg_id:02X}"

    def message(self) -> Message:
        return decode_payload(self.msg_id, self.payload)


def crc_trailer(crc: int) -> bytes:
    """The 3 CRC bytes after the COBS bytes: 7, 7 and 2 bits, each byte with bit 7 set."""
    mark = spec.FRAME_TRAILER_MARK
    return bytes([mark | crc & 0x7F, mark | (crc >> 7) & 0x7F, mark | crc >> 14])


def _trailer_crc(t: bytes) -> int | None:
    mark = spec.FRAME_TRAILER_MARK
    if any(not b & mark for b in t) or t[2] & 0x7C:
        return None
    return (t[0] & 0x7F) | (t[1] & 0x7F) << 7 | (t[2] & 0x03) << 14


def frame_from_payload(seq: int, msg_id: int, payload: bytes) -> bytes:
    """Wire bytes (0x00, COBS(seq msg_id payload), CRC trailer, 0x00) around a payload."""
    if not 0 <= seq <= 0xFF or not 0 <= msg_id <= 0xFF:
        raise ProtocolError(f"seq {seq} and msg_id {msg_id} must be bytes")
    if len(payload) > MAX_PAYLOAD:
        raise ProtocolError(f"payload {len(payload)} bytes > MAX_PAYLOAD {MAX_PAYLOAD}")
    body = cobs_encode(bytes([seq, msg_id]) + bytes(payload))
    lead = bytes([FRAME_DELIMITER]) if spec.FRAME_LEAD_DELIMITER else b""
    return lead + body + crc_trailer(crc16(body)) + bytes([FRAME_DELIMITER])


def encode_frame(seq: int, msg: str | int, /, **fields: Any) -> bytes:
    """Wire bytes of one message: encode_frame(3, "DRIVE", speed=200)."""
    m = message_spec(msg)
    return frame_from_payload(seq, m.id, encode_payload(m.id, **fields))


def decode_frame(body: bytes) -> Frame:
    """One frame from the bytes between two delimiters (the delimiters may be included).

    Checks in order: length, trailer marks, COBS structure and a raw of at
    least seq + msg_id (all FramingError), then the CRC (CrcError)."""
    body = bytes(body).strip(b"\x00")
    if 0 in body:
        raise FramingError(f"0x00 inside a frame at offset {body.index(0)}")
    n = len(body)
    if n > spec.MAX_BODY:
        raise FramingError(f"frame of {n} bytes between delimiters > MAX_BODY {spec.MAX_BODY}")
    if n < 4:
        raise FramingError(f"frame of {n} bytes, shorter than a COBS code byte plus the 3-byte trailer")
    cobs, trailer = body[:-3], body[-3:]
    want = _trailer_crc(trailer)
    if want is None:
        raise FramingError(f"CRC trailer {trailer.hex(' ')} lacks its marks "
                           "(bit 7 set in all three, bits 6..2 clear in the last)")
    raw = cobs_decode(cobs)
    if len(raw) < 2:
        raise FramingError(f"frame decodes to {len(raw)} byte(s), shorter than seq + msg_id")
    got = crc16(cobs)
    if got != want:
        raise CrcError(f"CRC 0x{want:04X} in trailer, 0x{got:04X} computed over the COBS bytes")
    return Frame(raw[0], raw[1], raw[2:])


class FrameDecoder:
    """Streaming decoder: feed() any chunk of bytes, get the good frames back.

    Memory is bounded (MAX_BODY bytes). At each 0x00 the bytes since the last one
    are judged: none (idle fill, ignored); more than MAX_BODY (overruns); broken
    structure (framing_errors); CRC (crc_errors); else frames_ok, and frames_lost
    grows by the seq gap since the last good frame. Damage therefore never
    reaches past the next 0x00. `bytes_ok` counts the bytes of good frames and idle
    fill, delimiters included: the rest of what was fed did not decode."""

    def __init__(self) -> None:
        self.frames_ok = self.crc_errors = self.framing_errors = 0
        self.overruns = self.frames_lost = self.bytes_ok = 0
        self._next_seq: int | None = None
        self._body = bytearray()
        self._overlong = False

    @property
    def pending(self) -> int:
        """Bytes of the frame still arriving (not judged yet)."""
        return len(self._body)

    def counters(self) -> dict[str, int]:
        return {"frames_ok": self.frames_ok, "crc_errors": self.crc_errors,
                "framing_errors": self.framing_errors, "overruns": self.overruns,
                "frames_lost": self.frames_lost}

    def feed(self, data: Iterable[int] | bytes) -> list[Frame]:
        frames = []
        for b in bytes(data):
            if b != FRAME_DELIMITER:
                if len(self._body) < spec.MAX_BODY:
                    self._body.append(b)
                else:
                    self._overlong = True
                continue
            body, overlong = bytes(self._body), self._overlong
            self._body.clear()
            self._overlong = False
            if overlong:
                self.overruns += 1
            elif body:
                frame = self._judge(body)
                if frame is not None:
                    frames.append(frame)
                    self.bytes_ok += len(body) + 1
            else:
                self.bytes_ok += 1
        return frames

    def _judge(self, body: bytes) -> Frame | None:
        try:
            frame = decode_frame(body)
        except CrcError:
            self.crc_errors += 1
            return None
        except FramingError:
            self.framing_errors += 1
            return None
        if self._next_seq is not None:
            self.frames_lost += (frame.seq - self._next_seq) & 0xFF
        self._next_seq = (frame.seq + 1) & 0xFF
        self.frames_ok += 1
        return frame


class FrameEncoder:
    """Numbers outgoing frames: seq counts up from 0 and wraps at 256."""

    def __init__(self, seq: int = 0) -> None:
        self.seq = seq & 0xFF

    def encode(self, msg: str | int, /, **fields: Any) -> bytes:
        wire = encode_frame(self.seq, msg, **fields)
        self.seq = (self.seq + 1) & 0xFF
        return wire


def check_identify(identify: Message) -> None:
    """Raise SpecMismatchError unless an IDENTIFY carries this host's spec hash."""
    if identify.name != "IDENTIFY":
        raise ProtocolError(f"expected IDENTIFY, got {identify.name}")
    if identify.spec_hash != SPEC_HASH:
        raise SpecMismatchError(
            f"bridge protocol spec hash 0x{identify.spec_hash:08X} (firmware "
            f"{identify.fw_major}.{identify.fw_minor}.{identify.fw_patch}) differs from the host's "
            f"0x{SPEC_HASH:08X}: host and bridge were built from different protocol/spec.toml; "
            f"rebuild and reflash the firmware or update the host", NackReason.SPEC_MISMATCH, 0)

