"""Long STATUSTEXTs are joined from their MAVLink 2 chunks, as they cross the wire."""

from __future__ import annotations

from protocol import codec
from protocol.codec import MavlinkMessage
from protocol.statustext import CHUNK_BYTES, StatustextAssembler

M = codec.mavlink_module()


def wire(sysid: int, chunks: list[bytes], text_id: int) -> list[MavlinkMessage]:
    """The chunks packed by one sender and decoded by a receiver, as on a link."""
    tx = codec.make_mavlink(sysid, 1)
    rx = codec.make_mavlink(255, 190)
    out = []
    for seq, chunk in enumerate(chunks):
        data = tx.statustext_encode(3, chunk, text_id, seq).pack(tx)
        out.append(rx.decode(bytearray(data)))
    return out


def chunked(text: str) -> list[bytes]:
    data = text.encode("utf-8")
    chunks = [data[i : i + CHUNK_BYTES] for i in range(0, len(data), CHUNK_BYTES)]
    return [*chunks, b""] if len(chunks[-1]) == CHUNK_BYTES else chunks


def feed(assembler: StatustextAssembler, messages: list[MavlinkMessage]) -> list[str | None]:
    return [assembler.add(m) for m in messages]


def test_a_long_text_comes_whole_with_its_last_chunk() -> None:
    text = "HLAPF: scenario mismatch (mission 2113301677): vehicle 1 has scenario a, gcs b"
    got = feed(StatustextAssembler(), wire(1, chunked(text), 7))
    assert got == [None, text]


def test_a_text_of_exactly_two_chunks_ends_with_the_empty_one() -> None:
    text = "x" * (2 * CHUNK_BYTES)
    assert feed(StatustextAssembler(), wire(1, chunked(text), 3)) == [None, None, text]


def test_a_short_text_and_id_zero_pass_at_once() -> None:
    assert feed(StatustextAssembler(), wire(1, [b"PreArm: ok"], 0)) == ["PreArm: ok"]
    assert feed(StatustextAssembler(), wire(1, [b"short"], 9)) == ["short"]


def test_a_character_cut_between_chunks_is_joined() -> None:
    text = "a" * (CHUNK_BYTES - 1) + "\u00e9 and more"  # the 2-byte character straddles
    assert feed(StatustextAssembler(), wire(1, chunked(text), 5))[-1] == text


def test_a_lost_chunk_drops_the_text_and_the_next_one_still_comes() -> None:
    asm = StatustextAssembler()
    first = wire(1, chunked("y" * 120), 1)
    assert feed(asm, [first[0], first[2]]) == [None, None]  # chunk 1 lost
    assert feed(asm, wire(1, chunked("z" * 70), 2)) == [None, "z" * 70]


def test_two_senders_interleave() -> None:
    asm = StatustextAssembler()
    a, b = wire(1, chunked("a" * 60), 4), wire(2, chunked("b" * 60), 4)
    assert feed(asm, [a[0], b[0], b[1], a[1]]) == [None, None, "b" * 60, "a" * 60]
