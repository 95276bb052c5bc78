"""The .tlog writer: 8-byte big-endian microseconds, then one raw packet, per record."""

from __future__ import annotations

import struct
from pathlib import Path

import pytest

from protocol import codec
from protocol.tlog import TlogWriter, packet_length, read_tlog, split_packets


def _packets() -> list[bytes]:
    m = codec.mavlink_module()
    mav = codec.make_mavlink(1, 1)
    return [
        codec.pack(mav, m.MAVLink_heartbeat_message(2, 3, 0, 0, 4, 3)),
        codec.pack(mav, m.MAVLink_hlapf_tick_message(5, 6, 0, 0, 0)),
        codec.pack(mav, m.MAVLink_command_ack_message(400, 0, 0, 0, 255, 190)),
    ]


def test_records_are_timestamp_then_packet(tmp_path: Path) -> None:
    packets = _packets()
    path = tmp_path / "run.tlog"
    with TlogWriter(path) as writer:
        for i, packet in enumerate(packets):
            writer.write(packet, timestamp_us=1_700_000_000_000_000 + i)
    raw = path.read_bytes()
    assert raw[:8] == struct.pack(">Q", 1_700_000_000_000_000)
    assert raw[8 : 8 + len(packets[0])] == packets[0]
    records = list(read_tlog(path))
    assert [r.packet for r in records] == packets
    assert [r.timestamp_us for r in records] == [1_700_000_000_000_000 + i for i in range(3)]
    assert writer.closed and writer.records_written == 3
    with pytest.raises(ValueError, match="closed"):
        writer.write(packets[0])


def test_one_record_per_packet_when_a_buffer_holds_several(tmp_path: Path) -> None:
    packets = _packets()
    path = tmp_path / "multi.tlog"
    with TlogWriter(path) as writer:
        writer.write_packets(b"".join(packets), timestamp_us=42)
    records = list(read_tlog(path))
    assert [r.packet for r in records] == packets
    assert {r.timestamp_us for r in records} == {42}


def test_split_and_length() -> None:
    packets = _packets()
    assert split_packets(b"".join(packets)) == packets
    assert packet_length(packets[1]) == len(packets[1])
    with pytest.raises(ValueError, match="no MAVLink magic"):
        split_packets(b"\x00\x01\x02")
    with pytest.raises(ValueError, match="truncated"):
        split_packets(packets[0][:-1])


def test_append_mode(tmp_path: Path) -> None:
    packets = _packets()
    path = tmp_path / "append.tlog"
    with TlogWriter(path) as writer:
        writer.write(packets[0], timestamp_us=1)
    with TlogWriter(path, append=True) as writer:
        writer.write(packets[1], timestamp_us=2)
    assert [r.timestamp_us for r in read_tlog(path)] == [1, 2]


def test_mavutil_reads_our_tlog(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The standard reader (mavutil, as mavlogdump.py uses it) understands the file."""
    monkeypatch.setenv("MAVLINK20", "1")
    from pymavlink import mavutil

    packets = _packets()
    path = tmp_path / "std.tlog"
    with TlogWriter(path) as writer:
        writer.write(packets[0], timestamp_us=1_700_000_000_000_000)
        writer.write(packets[2], timestamp_us=1_700_000_001_500_000)
    log = mavutil.mavlink_connection(str(path), dialect="common")
    heartbeat = log.recv_match(type="HEARTBEAT")
    assert heartbeat is not None and heartbeat.type == 2 and heartbeat.autopilot == 3
    assert heartbeat._timestamp == pytest.approx(1_700_000_000.0)
    ack = log.recv_match(type="COMMAND_ACK")
    assert ack is not None and ack.command == 400
    assert ack._timestamp == pytest.approx(1_700_000_001.5)
    log.close()


def test_a_flush_period_holds_records_until_it_has_passed_and_close_writes_the_rest(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    clock = [100.0]
    monkeypatch.setattr("protocol.tlog.time.monotonic", lambda: clock[0])
    packets = _packets()
    path = tmp_path / "run.tlog"
    writer = TlogWriter(path, flush_every_s=0.5)
    writer.write_packets(packets[0])  # the first flush goes through
    assert [r.packet for r in read_tlog(path)] == packets[:1]
    clock[0] += 0.2
    writer.write_packets(packets[1])  # held: the last flush was 0.2 s ago
    assert [r.packet for r in read_tlog(path)] == packets[:1]
    clock[0] += 0.3
    writer.write_packets(packets[2])  # 0.5 s: both go
    assert [r.packet for r in read_tlog(path)] == packets
    clock[0] += 0.1
    writer.write_packets(packets[0])
    assert len(list(read_tlog(path))) == 3
    writer.close()
    assert [r.packet for r in read_tlog(path)] == [*packets, packets[0]]
    with pytest.raises(ValueError, match="flush_every_s: must be >= 0"):
        TlogWriter(tmp_path / "other.tlog", flush_every_s=-1.0)


def test_without_a_flush_period_every_datagram_is_on_disk_at_once(tmp_path: Path) -> None:
    path = tmp_path / "run.tlog"
    writer = TlogWriter(path)
    for i, packet in enumerate(_packets()):
        writer.write_packets(packet)
        assert len(list(read_tlog(path))) == i + 1  # what a crash right now would leave
    writer.close()
