"""Telemetry logs (.tlog) as MAVProxy writes them and ``mavlogdump.py`` reads them.

Format: a sequence of records, each an 8-byte big-endian unsigned count of
microseconds since the Unix epoch followed by exactly one raw MAVLink packet
(v1 or v2, with signature if signed). There is no file header.

One packet per record matters: readers take the timestamp, then parse one
packet, then expect the next timestamp. So several packets that arrived in one
datagram are written as several records (``split_packets``).
"""

from __future__ import annotations

import math
import struct
import time
from collections.abc import Iterator
from pathlib import Path
from types import TracebackType
from typing import BinaryIO, NamedTuple, Self

_TIMESTAMP = struct.Struct(">Q")
_MAGIC_V1 = 0xFE
_MAGIC_V2 = 0xFD
_SIGNED_FLAG = 0x01
_SIGNATURE_LEN = 13


class TlogRecord(NamedTuple):
    """One record of a .tlog."""

    timestamp_us: int
    """Microseconds since the Unix epoch."""
    packet: bytes
    """One raw MAVLink packet."""


def now_us() -> int:
    """Wall-clock microseconds since the epoch, the .tlog time base."""
    return time.time_ns() // 1000


def packet_length(data: bytes | bytearray, offset: int = 0) -> int:
    """Length of the MAVLink packet starting at ``offset``, from its header alone.

    Raises ValueError if there is no MAVLink magic byte there or the header is cut.
    """
    if offset + 3 > len(data):
        raise ValueError(f"truncated MAVLink header at byte {offset}")
    magic, payload_len, incompat = data[offset], data[offset + 1], data[offset + 2]
    if magic == _MAGIC_V2:
        return 12 + payload_len + (_SIGNATURE_LEN if incompat & _SIGNED_FLAG else 0)
    if magic == _MAGIC_V1:
        return 8 + payload_len
    raise ValueError(f"no MAVLink magic at byte {offset} (0x{magic:02x})")


def split_packets(data: bytes | bytearray) -> list[bytes]:
    """Split a buffer of back-to-back MAVLink packets; raise ValueError on anything else.

    Only the framing is checked, not the CRC.
    """
    packets: list[bytes] = []
    offset = 0
    while offset < len(data):
        length = packet_length(data, offset)
        if offset + length > len(data):
            raise ValueError(f"truncated MAVLink packet at byte {offset}")
        packets.append(bytes(data[offset : offset + length]))
        offset += length
    return packets


class TlogWriter:
    """Appends records to a .tlog, flushed as they come so a crashed run keeps its log
    (one flush per record, or per datagram: `write_packets`, `write(flush=False)` + `flush`).

    With `flush_every_s` a flush hands the records to the operating system only when that
    long has passed since the last one did (and `close` hands over the rest): for a log
    that must be whole at the end, where a crash that loses its last fraction of a second
    costs nothing (a spawned mission, whose vehicles die with its ground station), one
    write a datagram is a fixed cost of every step (issue 14).
    """

    def __init__(
        self, path: str | Path, *, append: bool = False, flush_every_s: float = 0.0
    ) -> None:
        if not flush_every_s >= 0.0:
            raise ValueError(f"flush_every_s: must be >= 0, got {flush_every_s}")
        self.path = Path(path)
        """Where the log is written."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file: BinaryIO | None = open(self.path, "ab" if append else "wb")  # noqa: SIM115
        self.records_written = 0
        """Number of records written so far."""
        self.flush_every_s = flush_every_s
        """Least time between two flushes that reach the operating system (0: every one)."""
        self._flushed_s = -math.inf

    def write(
        self, packet: bytes | bytearray, *, timestamp_us: int | None = None, flush: bool = True
    ) -> None:
        """Write one packet as one record (``timestamp_us`` defaults to now); `flush=False`
        leaves it buffered until the next `flush` (the rest of its datagram first)."""
        if self._file is None:
            raise ValueError(f"{self.path}: tlog writer is closed")
        stamp = now_us() if timestamp_us is None else timestamp_us
        self._file.write(_TIMESTAMP.pack(stamp) + bytes(packet))
        if flush:
            self._file.flush()
        self.records_written += 1

    def flush(self) -> None:
        """Hand the records written so far to the operating system (with `flush_every_s`:
        unless the last flush that did is more recent)."""
        if self._file is None:
            return
        if self.flush_every_s:
            now = time.monotonic()
            if now - self._flushed_s < self.flush_every_s:
                return
            self._flushed_s = now
        self._file.flush()

    def write_packets(self, data: bytes | bytearray, *, timestamp_us: int | None = None) -> None:
        """Write a buffer of one or more packets, one record each, with one timestamp.

        A buffer that does not split into whole packets is written as one record
        rather than dropped: the log should show what went on the wire.
        """
        stamp = now_us() if timestamp_us is None else timestamp_us
        try:
            packets = split_packets(data)
        except ValueError:
            packets = [bytes(data)]
        for packet in packets:
            self.write(packet, timestamp_us=stamp, flush=False)
        self.flush()

    def close(self) -> None:
        """Close the file; further writes raise."""
        if self._file is not None:
            self._file.close()
            self._file = None

    @property
    def closed(self) -> bool:
        """Whether ``close`` was called."""
        return self._file is None

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


def read_tlog(path: str | Path) -> Iterator[TlogRecord]:
    """Every record of a .tlog; raises ValueError at the first damaged record."""
    data = Path(path).read_bytes()
    offset = 0
    while offset < len(data):
        if offset + _TIMESTAMP.size > len(data):
            raise ValueError(f"{path}: truncated timestamp at byte {offset}")
        (stamp,) = _TIMESTAMP.unpack_from(data, offset)
        offset += _TIMESTAMP.size
        length = packet_length(data, offset)
        if offset + length > len(data):
            raise ValueError(f"{path}: truncated packet at byte {offset}")
        yield TlogRecord(stamp, bytes(data[offset : offset + length]))
        offset += length


def network_tlog(tlog_path: str | Path | None, network: int) -> Path | None:
    """Network j's .tlog of a ground station of several MAVLink networks (`protocol.networks`):
    `tlog_path` for network 0, else NAME-net<j>.tlog beside it."""
    if tlog_path is None:
        return None
    path = Path(tlog_path)
    return path if network == 0 else path.with_name(f"{path.stem}-net{network}{path.suffix}")
