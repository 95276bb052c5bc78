"""MAVLink 2 signing: key files, signatures pymavlink agrees with, and what a link refuses."""

from __future__ import annotations

import asyncio
import stat
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from protocol import ardupilot, codec
from protocol.link import open_link
from protocol.signing import (
    NEW_STREAM_WINDOW,
    LinkSigning,
    SigningKey,
    SigningKeyError,
    Verdict,
    generate_key,
    read_key,
    timestamp_now,
    write_key,
)
from protocol.tlog import read_tlog, split_packets

pytestmark = [pytest.mark.fuzz]

KEY = SigningKey(bytes(range(32)))
OTHER = SigningKey(bytes(range(1, 33)))


def signed_heartbeat(signing: LinkSigning, sysid: int = 1) -> bytes:
    mav = codec.make_mavlink(sysid, 1)
    signing.configure(mav)
    return signing.pack(mav, ardupilot.gcs_heartbeat())


def test_a_key_file_is_private_and_read_back(tmp_path: Path) -> None:
    key = generate_key()
    path = write_key(tmp_path / "swarm.key", key)
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    assert read_key(path) == key
    with pytest.raises(SigningKeyError, match="exists already"):
        write_key(path, generate_key())
    assert read_key(write_key(path, OTHER, overwrite=True)) == OTHER


def test_the_key_never_shows_in_a_repr_or_an_error(tmp_path: Path) -> None:
    assert KEY.secret.hex() not in repr(KEY) and "fingerprint" in repr(KEY)
    bad = tmp_path / "bad.key"
    bad.write_text("not-a-key-but-a-secret-passphrase\n")
    with pytest.raises(SigningKeyError) as info:
        read_key(bad)
    assert "passphrase" not in str(info.value) and "64 hex digits" in str(info.value)
    with pytest.raises(SigningKeyError, match="No such file"):
        read_key(tmp_path / "missing.key")


def test_our_signatures_and_pymavlinks_agree() -> None:
    ours = LinkSigning(KEY, link_id=3)
    data = signed_heartbeat(ours)
    rx = codec.make_mavlink(0, 0)
    rx.signing.secret_key = KEY.secret
    (msg,) = rx.parse_buffer(data)
    assert msg.get_type() == "HEARTBEAT" and msg.get_signed() and msg._link_id == 3
    # a packet pymavlink signed passes our check, and a re-signed unsigned one passes both
    tx = codec.make_mavlink(7, 1)
    tx.signing.secret_key, tx.signing.sign_outgoing = KEY.secret, True
    tx.signing.timestamp = timestamp_now()
    theirs = codec.pack(tx, ardupilot.gcs_heartbeat())
    assert LinkSigning(KEY).check(theirs) is Verdict.SIGNED
    unsigned = codec.pack(codec.make_mavlink(9, 1), ardupilot.gcs_heartbeat())
    resigned = ours.sign_packets(unsigned + unsigned)
    assert [m.get_type() for m in rx.parse_buffer(resigned)] == ["HEARTBEAT", "HEARTBEAT"]
    assert all(m.get_signed() for m in rx.parse_buffer(ours.sign_packets(unsigned)))


def test_what_a_receiver_refuses_is_counted_by_kind() -> None:
    sender, receiver = LinkSigning(KEY), LinkSigning(KEY)
    first = signed_heartbeat(sender)
    assert receiver.check(first) is Verdict.SIGNED
    assert receiver.check(first) is Verdict.REPLAYED
    assert receiver.check(codec.pack(codec.make_mavlink(1, 1), ardupilot.gcs_heartbeat())) is (
        Verdict.UNSIGNED
    )
    assert receiver.check(signed_heartbeat(LinkSigning(OTHER))) is Verdict.BAD_SIGNATURE
    old = LinkSigning(KEY, clock_unix_s=lambda: 1.7e9)  # years ago
    assert receiver.check(signed_heartbeat(old, sysid=2)) is Verdict.STALE_STREAM
    s = receiver.stats
    assert (s.signed_in, s.replayed_in, s.unsigned_in, s.bad_signature_in, s.stale_stream_in) == (
        1,
        1,
        1,
        1,
        1,
    )
    assert s.refused == 4


def test_a_forged_packet_with_a_future_timestamp_cannot_lock_a_stream_out() -> None:
    """pymavlink's check_signature stores the timestamp before it checks the signature."""
    sender = LinkSigning(KEY)
    genuine = signed_heartbeat(sender)
    forger = LinkSigning(OTHER, clock_unix_s=lambda: 4.0e9)  # far future, wrong key
    forged = signed_heartbeat(forger)
    ours = LinkSigning(KEY)
    assert ours.check(forged) is Verdict.BAD_SIGNATURE
    assert ours.check(genuine) is Verdict.SIGNED
    theirs = codec.make_mavlink(0, 0)
    theirs.signing.secret_key = KEY.secret
    assert theirs.parse_buffer(forged)[0].get_type() == "BAD_DATA"
    assert theirs.parse_buffer(genuine)[0].get_type() == "BAD_DATA"  # locked out


def test_each_link_has_its_own_increasing_timestamps() -> None:
    a, b = LinkSigning(KEY, link_id=0), LinkSigning(KEY, link_id=1)
    packets = [signed_heartbeat(a) for _ in range(50)] + [signed_heartbeat(b)]
    stamps = [int.from_bytes(p[-12:-6], "little") for p in packets[:50]]
    assert stamps == sorted(set(stamps)) and stamps[0] >= timestamp_now() - 100_000
    assert [p[-13] for p in packets] == [0] * 50 + [1]
    receiver = LinkSigning(KEY)
    assert [receiver.check(p) for p in packets] == [Verdict.SIGNED] * 51
    # a correctly signed later timestamp moves the receiver's own on
    ahead = LinkSigning(KEY, clock_unix_s=lambda: 4.0e9)
    receiver.check(signed_heartbeat(ahead, sysid=5))
    assert receiver.timestamp >= timestamp_now(4.0e9)
    late = LinkSigning(KEY)  # a new stream more than a minute behind that is refused now
    assert receiver.check(signed_heartbeat(late, sysid=6)) is Verdict.STALE_STREAM
    assert NEW_STREAM_WINDOW == 60 * 100_000


@settings(max_examples=300, deadline=None)
@given(position=st.integers(min_value=0), flip=st.integers(min_value=1, max_value=255))
def test_any_changed_byte_breaks_the_signature(position: int, flip: int) -> None:
    packet = bytearray(signed_heartbeat(LinkSigning(KEY)))
    packet[position % len(packet)] ^= flip
    assert LinkSigning(KEY).check(bytes(packet)) is not Verdict.SIGNED


def test_a_signing_link_drops_unsigned_and_foreign_packets_before_anyone_sees_them(
    tmp_path: Path,
) -> None:
    async def main() -> tuple[list[str], Any, Any, dict[int, Any]]:
        tlog = tmp_path / "server.tlog"
        server = await open_link(
            "udpin:127.0.0.1:0",
            source_system=255,
            source_component=190,
            signing_key=KEY,
            tlog_path=tlog,
        )
        port = server.local_address[1]
        friend = await open_link(
            f"udpout:127.0.0.1:{port}", source_system=1, source_component=1, signing_key=KEY
        )
        rogue = await open_link(f"udpout:127.0.0.1:{port}", source_system=2, source_component=1)
        stranger = await open_link(
            f"udpout:127.0.0.1:{port}", source_system=3, source_component=1, signing_key=OTHER
        )
        m = codec.mavlink_module()
        for link in (rogue, stranger):
            link.send(m.MAVLink_command_long_message(1, 1, 185, 0, 1, 0, 0, 0, 0, 0, 0))
        raw = codec.pack(codec.make_mavlink(1, 1), ardupilot.gcs_heartbeat())
        friend.send(raw)  # unsigned bytes handed to a signing link are signed on the way
        got = await server.recv()
        await asyncio.sleep(0.1)
        server.send(ardupilot.gcs_heartbeat(), friend.local_address)
        back = await friend.recv()
        peers = server.peers
        stats = server.signing.stats if server.signing else None
        for link in (server, friend, rogue, stranger):
            link.close()
        kinds = [
            codec.make_mavlink(0, 0).parse_buffer(r.packet)[0].get_type() for r in read_tlog(tlog)
        ]
        return [got.message.get_type(), back.message.get_type(), *kinds], stats, server.stats, peers

    kinds, stats, link_stats, peers = asyncio.run(main())
    assert kinds == ["HEARTBEAT", "HEARTBEAT", "HEARTBEAT", "HEARTBEAT"]  # in, out, tlog in, out
    assert stats is not None
    assert (stats.signed_in, stats.unsigned_in, stats.bad_signature_in) == (1, 1, 1)
    assert link_stats.messages_in == 1 and link_stats.malformed_datagrams == 0
    assert list(peers) == [1]


def test_a_key_file_written_by_keygen_is_refused_when_truncated(tmp_path: Path) -> None:
    path = write_key(tmp_path / "k", generate_key())
    path.write_text(path.read_text()[:40])
    with pytest.raises(SigningKeyError, match="not a signing key"):
        read_key(path)


def test_bundles_of_packets_are_signed_one_by_one() -> None:
    m = codec.mavlink_module()
    tx = codec.make_mavlink(255, 190)
    bundle = b"".join(codec.pack(tx, m.MAVLink_hlapf_tick_message(k, 7, 0, 0, 0)) for k in range(5))
    signer = LinkSigning(KEY)
    signed = signer.sign_packets(bundle)
    parts = split_packets(signed)
    assert len(parts) == 5 and signer.stats.signed_out == 5
    assert signer.sign_packets(signed) == signed  # signed already: passed on unchanged
    assert signer.sign_packets(b"garbage") == b"garbage"
    receiver = LinkSigning(KEY)
    assert [receiver.check(p) for p in parts] == [Verdict.SIGNED] * 5
