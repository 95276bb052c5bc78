"""`protocol.fastparse`: the same message objects as pymavlink's parser, or None.

Every message type of the dialect (common.xml's and ours) is decoded from
random payloads both ways and compared attribute by attribute; whatever is
not a plain MAVLink 2 datagram must be left to pymavlink's parser.
"""

from __future__ import annotations

import math
import random
import struct
from typing import Any

import pytest

from protocol import codec, encoding
from protocol.fastparse import PlainDecoder
from protocol.messages import PlannerStatus
from protocol.signing import LinkSigning, generate_key
from protocol.states import AssignmentState

MODULE = codec.mavlink_module()


def packet(
    msg_id: int, payload: bytes, *, seq: int = 7, system: int = 3, component: int = 1
) -> bytes:
    """A MAVLink 2 packet of `payload`, as a sender would frame it (its checksum with the type's
    CRC extra)."""
    header = struct.pack(
        "<BBBBBBBHB",
        0xFD,
        len(payload),
        0,
        0,
        seq,
        system,
        component,
        msg_id & 0xFFFF,
        msg_id >> 16,
    )
    extra = MODULE.mavlink_map[msg_id].crc_extra if msg_id in MODULE.mavlink_map else 0
    crc = MODULE.x25crc(header[1:] + payload + bytes([extra])).crc
    return header + payload + struct.pack("<H", crc)


def pymavlink(data: bytes) -> list[Any]:
    return codec.make_mavlink(0, 0).parse_buffer(data) or []


def comparable(value: Any) -> Any:
    """A value compared by what it holds (NaN equal to NaN, headers by their fields)."""
    if isinstance(value, MODULE.MAVLink_header):
        return ("header", sorted(vars(value).items()))
    if isinstance(value, float) and math.isnan(value):
        return "nan"
    if isinstance(value, list | tuple):
        return [comparable(v) for v in value]
    return value


def state(msg: Any) -> list[tuple[str, Any]]:
    return [(k, comparable(v)) for k, v in sorted(vars(msg).items())]


def random_payload(rng: random.Random, size: int) -> bytes:
    """`size` random bytes, sometimes ending in zeros that MAVLink 2 trims off the wire."""
    payload = bytearray(rng.getrandbits(8) for _ in range(size))
    if rng.random() < 0.5:
        cut = rng.randrange(size + 1)
        payload[cut:] = bytes(size - cut)
    while len(payload) > 1 and payload[-1] == 0:
        payload.pop()
    return bytes(payload)


@pytest.mark.parametrize("msg_id", sorted(MODULE.mavlink_map))
def test_every_message_type_decodes_as_pymavlink_decodes_it(msg_id: int) -> None:
    cls = MODULE.mavlink_map[msg_id]
    rng = random.Random(msg_id)
    decoder = PlainDecoder()
    for _ in range(20):
        data = packet(msg_id, random_payload(rng, cls.unpacker.size), seq=rng.randrange(256))
        (theirs,) = pymavlink(data)
        ours = decoder.messages(data)
        if theirs.get_type() == "BAD_DATA":  # a value the class refuses: the parser's to say
            assert ours is None
            continue
        assert ours is not None and len(ours) == 1
        assert type(ours[0]) is type(theirs)
        assert state(ours[0]) == state(theirs)


def test_a_datagram_of_several_packets_comes_out_in_order() -> None:
    mav = codec.make_mavlink(4, 1)
    status = PlannerStatus(
        mission_id=9,
        step=3,
        vehicle_id=4,
        cell_x=5,
        cell_y=6,
        heading_sector=2,
        field_magnitude=0.25,
        assignment_state=AssignmentState.NONE,
        assignment_subarea=None,
        detection_count=0,
        threat_count=0,
        alive=True,
        move_tier=1,
    )
    data = b"".join(
        [
            codec.pack(mav, MODULE.MAVLink_heartbeat_message(1, 3, 0, 0, 4, 3)),
            encoding.encode(status, mav),
            codec.pack(mav, MODULE.MAVLink_statustext_message(6, b"HLAPF: hello", 0, 0)),
        ]
    )
    ours = PlainDecoder().messages(data)
    assert ours is not None
    assert [state(m) for m in ours] == [state(m) for m in pymavlink(data)]
    assert encoding.from_mavlink(ours[1]) == status
    assert ours[2].text == "HLAPF: hello"


def _signed() -> bytes:
    mav = codec.make_mavlink(3, 1)
    LinkSigning(generate_key()).configure(mav)
    return codec.pack(mav, MODULE.MAVLink_heartbeat_message(1, 3, 0, 0, 4, 3))


@pytest.mark.parametrize(
    "case",
    ["empty", "garbage", "cut", "bad crc", "unknown id", "mavlink 1", "signed", "plain then cut"],
)
def test_anything_but_a_plain_datagram_is_left_to_the_parser(case: str) -> None:
    good = packet(0, bytes([1, 2, 3, 4, 5, 6, 7, 8, 9]))
    v1 = bytes([0xFE, 9, 0, 3, 1, 0]) + bytes(9) + b"\x00\x00"  # a MAVLink 1 HEARTBEAT's frame
    data = {
        "empty": b"",
        "garbage": b"\x01\x02\x03" + good,
        "cut": good[:-1],
        "bad crc": good[:-1] + bytes([good[-1] ^ 0xFF]),
        "unknown id": packet(0xABCDE, b"\x01"),
        "mavlink 1": v1,
        "signed": _signed(),
        "plain then cut": good + good[:5],
    }[case]
    assert PlainDecoder().messages(data) is None
