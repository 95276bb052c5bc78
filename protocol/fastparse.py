"""Plain MAVLink 2 datagrams decoded without pymavlink's byte-by-byte parser.

pymavlink's `MAVLink.parse_buffer` runs a state machine per packet and, in
`decode`, works out again for every packet where each field of its type lies
(`sum(len_map)`, a slice sum per array field, an `isinstance` per field). A
lockstep step is a dozen packets each way, and that bookkeeping was the
largest single share of both processes' Python (issue 14). `PlainDecoder`
does the same decoding with each type's layout worked out once
(`_Layout`), and gives the same message objects: the generated class built
from the same field values, with the same `_header`, `_msgbuf`, `_payload`,
`_crc` and `_signed`.

It takes only the plain case: a datagram of whole MAVLink 2 packets, none
signed, no incompatibility flag, every message id known, every checksum
right. Anything else (MAVLink 1, a signed or damaged packet, garbage, a cut
packet, an unknown message) returns None, and the caller hands the datagram
to pymavlink's parser, whose answers (BAD_DATA, UNKNOWN_*, its errors) stay
the reference. `tests/protocol/test_protocol_fastparse.py` holds the two to
the same objects for every message of the dialect.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, replace
from types import ModuleType
from typing import Any

from protocol import codec

_MAGIC_V2 = 0xFD
_HEADER_LEN = 10
_CRC_LEN = 2
_HEADER = struct.Struct("<cBBBBBBHB")
"""pymavlink's `mav20_unpacker` (magic as one byte, msgid as 16 + 8 bits)."""


@dataclass(frozen=True, slots=True)
class _Layout:
    """Where each field of one message type lies in its unpacked payload."""

    cls: Any
    """The generated message class."""
    crc_extra: int
    unpacker: struct.Struct
    size: int
    """The unpacked payload's length (a shorter one is zero-filled, MAVLink 2's truncation)."""
    plain: tuple[int, ...] | None
    """No array field: the unpacked item of each field, in the class's order."""
    spans: tuple[tuple[int, int], ...]
    """Arrays: (first item, length) of each field, in the class's order."""
    chars: tuple[int, ...]
    """Fields that come out as bytes (char, char[]): their NULs are stripped."""

    def fields(self, t: tuple[Any, ...]) -> list[Any]:
        """The class's field values from the unpacked payload `t` (pymavlink's order)."""
        if self.plain is not None:
            fields = [t[j] for j in self.plain]
        else:
            fields = []
            for tip, n in self.spans:
                first = t[tip]
                fields.append(first if n == 1 or type(first) is bytes else list(t[tip : tip + n]))
        for i in self.chars:
            value = fields[i]
            if type(value) is bytes:
                fields[i] = value.rstrip(b"\x00")
        return fields


def _layout(cls: Any) -> _Layout:
    orders, lengths = cls.orders, cls.lengths
    plain = tuple(orders[i] for i in range(len(lengths))) if sum(lengths) == len(lengths) else None
    spans = tuple((sum(lengths[:order]), lengths[order]) for order in orders)
    size = cls.unpacker.size
    layout = _Layout(cls, cls.crc_extra, cls.unpacker, size, plain, spans, ())
    # which fields are bytes: as the struct unpacks them (a zero payload has every type)
    zero = layout.fields(cls.unpacker.unpack(bytes(size)))
    return replace(layout, chars=tuple(i for i, v in enumerate(zero) if type(v) is bytes))


class PlainDecoder:
    """Decodes plain MAVLink 2 datagrams into pymavlink's message objects (see above)."""

    def __init__(self, module: ModuleType | None = None) -> None:
        self._module = codec.mavlink_module() if module is None else module
        self._layouts: dict[int, _Layout] = {}
        self._enabled = not self._module.MAVLINK_IGNORE_CRC  # pymavlink's own switch: its way

    def messages(self, data: bytes) -> list[Any] | None:
        """Every message of `data`, in order; None unless the whole datagram is plain."""
        if not self._enabled or not data:  # (an empty datagram is malformed: the parser's)
            return None
        out = []
        offset, end = 0, len(data)
        while offset < end:
            if data[offset] != _MAGIC_V2 or end - offset < _HEADER_LEN + _CRC_LEN:
                return None
            length = data[offset + 1] + _HEADER_LEN + _CRC_LEN
            if data[offset + 2] or offset + length > end:  # incompat flags (signed), or cut
                return None
            msg = self._decode(bytearray(data[offset : offset + length]))
            if msg is None:
                return None
            out.append(msg)
            offset += length
        return out

    def _decode(self, msgbuf: bytearray) -> Any:
        """pymavlink's `MAVLink.decode` of one unsigned MAVLink 2 packet, or None (unknown id,
        bad checksum, a payload its class refuses: pymavlink's parser says which)."""
        _, mlen, incompat, compat, seq, system, component, low, high = _HEADER.unpack_from(msgbuf)
        msg_id = low | high << 16
        layout = self._layouts.get(msg_id)
        if layout is None:
            cls = self._module.mavlink_map.get(msg_id)
            if cls is None:
                return None
            layout = self._layouts[msg_id] = _layout(cls)
        crc = msgbuf[-2] | msgbuf[-1] << 8
        checked = msgbuf[1:-2]
        checked.append(layout.crc_extra)
        if self._module.x25crc(checked).crc != crc:
            return None
        payload = msgbuf[_HEADER_LEN:-2]
        if len(payload) < layout.size:
            payload.extend(bytes(layout.size - len(payload)))
        try:
            fields = layout.fields(layout.unpacker.unpack(payload[: layout.size]))
            m = layout.cls(*fields)
        except Exception:
            return None
        m._signed = False
        m._msgbuf = msgbuf
        m._payload = msgbuf[6:-2]  # sic: pymavlink's (a MAVLink 1 header's length)
        m._crc = crc
        m._header = self._module.MAVLink_header(
            msg_id, incompat, compat, mlen, seq, system, component
        )
        return m
