"""Whole STATUSTEXTs from MAVLink 2 chunks.

A STATUSTEXT carries 50 characters. MAVLink 2 sends a longer text as chunks
sharing a nonzero `id`, numbered by `chunk_seq` from 0; the text ends with the
first chunk shorter than 50 characters (a text of exactly 50 k characters
ends with an empty chunk). `id` 0 is a text in one message. Reading only the
first chunk cuts a vehicle's refusal to `HLAPF: scenario mismatch (mission
21...): veh`, so a receiver joins them here first.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from protocol.codec import MavlinkMessage

CHUNK_BYTES = 50
"""Characters of one STATUSTEXT (MAVLink's char[50])."""
MAX_CHUNKS = 64
"""A text longer than this many chunks is given up (no sender of ours comes near)."""


def text_bytes(msg: MavlinkMessage) -> bytes:
    """The STATUSTEXT's text as sent, without the NUL padding."""
    raw = getattr(msg, "_text_raw", None)
    if not isinstance(raw, bytes | bytearray):
        text = msg.text
        raw = text if isinstance(text, bytes | bytearray) else str(text).encode("utf-8")
    return bytes(raw).split(b"\0", 1)[0]


@dataclass
class _Partial:
    text_id: int
    chunks: list[bytes] = field(default_factory=list)


@dataclass
class StatustextAssembler:
    """Joins the chunks of each sender's texts; one text in the making per sender."""

    _pending: dict[tuple[int, int], _Partial] = field(default_factory=dict)

    def add(self, msg: MavlinkMessage) -> str | None:
        """Take one STATUSTEXT; return the whole text once it is complete, else None.

        A chunk out of order (one was lost) drops the text in the making; a new
        `id` from the same sender replaces it.
        """
        data = text_bytes(msg)
        text_id = int(getattr(msg, "id", 0) or 0)
        if text_id == 0:
            return _decode(data)
        sender = (msg.get_srcSystem(), msg.get_srcComponent())
        seq = int(getattr(msg, "chunk_seq", 0) or 0)
        partial = self._pending.get(sender)
        if partial is None or partial.text_id != text_id:
            partial = self._pending[sender] = _Partial(text_id)
        if seq != len(partial.chunks) or seq >= MAX_CHUNKS:
            del self._pending[sender]
            return None
        partial.chunks.append(data)
        if len(data) == CHUNK_BYTES:
            return None
        del self._pending[sender]
        return _decode(b"".join(partial.chunks))


def _decode(data: bytes) -> str:
    # chunks are cut by bytes, so a character may straddle two: decode the whole
    return data.decode("utf-8", "replace")
