"""MAVLink 2 message signing: keys, timestamps, signing outgoing packets, checking incoming.

The scheme is MAVLink's (https://mavlink.io/en/guide/message_signing.html): a
packet with the SIGNED incompat flag carries a 13-byte block after its CRC,
``link_id`` (1 byte), a 48-bit ``timestamp`` in 10 microsecond units since
2015-01-01 00:00 UTC, and the first 6 bytes of SHA-256(secret key + header +
payload + CRC + link_id + timestamp). A shared 32-byte secret key authenticates
every party that holds it; nobody without it can make a packet that passes.

Outgoing packets are signed by pymavlink (`configure` sets the codec's
``signing`` state; its ``sign_packet`` appends the block), or, for packets that
arrive here already packed and unsigned, by `sign_packets` with the same
bytes. Incoming packets are checked here, not by pymavlink's
``MAVLink.check_signature``, because that one stores a stream's timestamp
*before* comparing the signature: one forged packet with a future timestamp
would make every genuine packet of that stream look replayed (a lock-out
without the key). `LinkSigning.check` verifies the signature first and only
then moves the stream's timestamp.

Timestamps, as the specification's rules: each link keeps its own
(`LinkSigning` per `protocol.link.MavlinkLink`) and starts from the wall clock,
every packet sent gets the next value (at least the clock), a correctly signed
packet with a later timestamp moves ours forward; an incoming packet must be
later than the last one accepted of its stream (link id, system, component),
and a stream never seen before is accepted only if it is at most one minute
behind our timestamp. The key is never logged: `SigningKey`'s repr shows its
fingerprint only.
"""

from __future__ import annotations

import hashlib
import hmac
import os
import secrets
import stat
import struct
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path
from typing import Any

from protocol import codec
from protocol.tlog import split_packets

KEY_BYTES = 32
"""Length of a MAVLink signing key."""
EPOCH_2015_UNIX_S = 1_420_070_400
"""2015-01-01 00:00:00 UTC, the origin of signing timestamps."""
TICKS_PER_S = 100_000
"""Signing timestamps count 10 microsecond ticks."""
NEW_STREAM_WINDOW = 6_000_000
"""A stream never seen before may be this far (one minute) behind our timestamp."""
SIGNATURE_BLOCK_LEN = 13
"""link_id (1) + timestamp (6) + signature (6)."""

_MAGIC_V2 = 0xFD
_SIGNED = 0x01
_HEADER_V2 = 10


class SigningKeyError(ValueError):
    """A key file that cannot be used; the message names the file and what is wrong."""


@dataclass(frozen=True, slots=True)
class SigningKey:
    """A 32-byte MAVLink signing secret. Its repr shows the fingerprint, never the key."""

    secret: bytes = field(repr=False)
    """The shared secret."""

    def __post_init__(self) -> None:
        if len(self.secret) != KEY_BYTES:
            raise SigningKeyError(f"a signing key has {KEY_BYTES} bytes, got {len(self.secret)}")

    @property
    def fingerprint(self) -> str:
        """First 8 hex digits of SHA-256 of the key: tells keys apart without revealing one."""
        return hashlib.sha256(b"hlapf-key-fingerprint\0" + self.secret).hexdigest()[:8]

    def __repr__(self) -> str:
        return f"SigningKey(fingerprint={self.fingerprint})"


def generate_key() -> SigningKey:
    """A fresh random key from the OS's CSPRNG."""
    return SigningKey(secrets.token_bytes(KEY_BYTES))


def write_key(path: str | Path, key: SigningKey, *, overwrite: bool = False) -> Path:
    """Write `key` as 64 hex digits and a newline to a new file readable by its owner only."""
    target = Path(path)
    flags = os.O_WRONLY | os.O_CREAT | (os.O_TRUNC if overwrite else os.O_EXCL)
    try:
        fd = os.open(target, flags, 0o600)
    except FileExistsError:
        raise SigningKeyError(f"{target}: exists already (keep it, or pass --force)") from None
    except OSError as exc:
        raise SigningKeyError(f"{target}: {exc.strerror}") from None
    with os.fdopen(fd, "w", encoding="ascii") as f:
        os.fchmod(f.fileno(), 0o600)
        f.write(key.secret.hex() + "\n")
    return target


def read_key(path: str | Path) -> SigningKey:
    """The key in a file written by `write_key` (`gcs keygen`): 64 hex digits.

    Raises SigningKeyError naming the file; the error never contains the file's text.
    """
    source = Path(path)
    try:
        raw = source.read_bytes()
    except OSError as exc:
        raise SigningKeyError(f"{source}: {exc.strerror or exc}") from None
    text = raw.strip()
    try:
        secret = bytes.fromhex(text.decode("ascii"))
    except (UnicodeDecodeError, ValueError):
        secret = b""
    if len(secret) != KEY_BYTES:
        raise SigningKeyError(
            f"{source}: not a signing key (expected {2 * KEY_BYTES} hex digits, "
            "as `gcs keygen FILE` writes)"
        )
    return SigningKey(secret)


def key_file_is_private(path: str | Path) -> bool:
    """Whether nobody but the owner may read the key file (mode 0600 or stricter)."""
    mode = Path(path).stat().st_mode
    return not mode & (stat.S_IRWXG | stat.S_IRWXO)


def timestamp_now(unix_s: float | None = None) -> int:
    """The signing timestamp of a wall-clock time (default: now)."""
    t = time.time() if unix_s is None else unix_s
    return max(0, int((t - EPOCH_2015_UNIX_S) * TICKS_PER_S))


class Verdict(Enum):
    """What `LinkSigning.check` made of one incoming packet."""

    SIGNED = "signed"
    """Correctly signed, later than its stream's last packet: accept."""
    UNSIGNED = "unsigned"
    """No signature (or a MAVLink 1 packet, which cannot carry one): drop."""
    BAD_SIGNATURE = "bad_signature"
    """Signed with another key, or altered on the way: drop."""
    REPLAYED = "replayed"
    """Correctly signed but not later than its stream's last accepted packet: drop."""
    STALE_STREAM = "stale_stream"
    """A stream never seen before whose timestamp is more than a minute behind ours: drop."""


@dataclass(slots=True)
class SigningStats:
    """Counters of one link's signing; cumulative."""

    signed_in: int = 0
    """Packets accepted with a good signature."""
    unsigned_in: int = 0
    """Packets dropped for carrying no signature."""
    bad_signature_in: int = 0
    """Packets dropped for a wrong signature."""
    replayed_in: int = 0
    """Packets dropped for a timestamp not later than their stream's last one."""
    stale_stream_in: int = 0
    """Packets of a new stream dropped for a timestamp over a minute old."""
    signed_out: int = 0
    """Packets we signed."""

    def count(self, verdict: Verdict) -> None:
        """Add one packet with `verdict`."""
        name = {
            Verdict.SIGNED: "signed_in",
            Verdict.UNSIGNED: "unsigned_in",
            Verdict.BAD_SIGNATURE: "bad_signature_in",
            Verdict.REPLAYED: "replayed_in",
            Verdict.STALE_STREAM: "stale_stream_in",
        }[verdict]
        setattr(self, name, getattr(self, name) + 1)

    @property
    def refused(self) -> int:
        """Every packet dropped for its signature or timestamp."""
        return self.unsigned_in + self.bad_signature_in + self.replayed_in + self.stale_stream_in


def _signature(secret: bytes, signed_part: bytes | bytearray) -> bytes:
    return hashlib.sha256(secret + bytes(signed_part)).digest()[:6]


class LinkSigning:
    """The signing state of one link: its id, its timestamp, the streams it has heard."""

    def __init__(
        self,
        key: SigningKey,
        *,
        link_id: int = 0,
        clock_unix_s: Callable[[], float] = time.time,
    ) -> None:
        if not 0 <= link_id <= 255:
            raise ValueError(f"link_id: must be 0..255, got {link_id}")
        self._secret = key.secret
        self.key = key
        """The key (its repr is the fingerprint)."""
        self.link_id = link_id
        """Sent in every signature block of this link."""
        self._clock = clock_unix_s
        self.timestamp = timestamp_now(clock_unix_s())
        """Our timestamp: the last one used, or the latest of a correctly signed packet."""
        self.streams: dict[tuple[int, int, int], int] = {}
        """(link id, system, component) -> timestamp of its last accepted packet."""
        self.stats = SigningStats()
        """What was accepted, refused and signed."""

    def _next_timestamp(self) -> int:
        self.timestamp = max(self.timestamp + 1, timestamp_now(self._clock()))
        return self.timestamp

    # --- outgoing -----------------------------------------------------------------

    def configure(self, mav: Any) -> None:
        """Make pymavlink's codec object `mav` sign what it packs, with our key and link id."""
        mav.signing.secret_key = self._secret
        mav.signing.link_id = self.link_id
        mav.signing.sign_outgoing = True

    def pack(self, mav: Any, message: codec.MavlinkMessage) -> bytes:
        """Pack `message` with `mav` (set up by `configure`), signed with our next timestamp."""
        mav.signing.timestamp = self._next_timestamp()
        data = codec.pack(mav, message)  # pymavlink's sign_packet appends the block
        self.stats.signed_out += 1
        return data

    def sign_packets(self, data: bytes | bytearray) -> bytes:
        """`data` (back-to-back packets) with every unsigned MAVLink 2 packet signed.

        A packet signed already (forwarded from another holder of the key) keeps
        its signature; MAVLink 1 packets cannot be signed and are passed on as
        they are (a signing receiver drops them). Data that is not a sequence of
        packets is returned unchanged.
        """
        try:
            packets = split_packets(data)
        except ValueError:
            return bytes(data)
        return b"".join(self._sign_one(p) for p in packets)

    def _sign_one(self, packet: bytes) -> bytes:
        if packet[0] != _MAGIC_V2 or packet[2] & _SIGNED:
            return packet
        msg_id = packet[7] | (packet[8] << 8) | (packet[9] << 16)
        msgtype = codec.mavlink_module().mavlink_map.get(msg_id)
        if msgtype is None:
            return packet  # no CRC_EXTRA to re-compute the CRC with
        x25 = codec.mavlink_module().x25crc
        body = bytearray(packet[:-2])
        body[2] |= _SIGNED
        crc = x25(body[1:])
        crc.accumulate(struct.pack("B", msgtype.crc_extra))
        body += struct.pack("<H", crc.crc)
        body += struct.pack("<BQ", self.link_id, self._next_timestamp())[:7]
        body += _signature(self._secret, body)
        self.stats.signed_out += 1
        return bytes(body)

    # --- incoming -----------------------------------------------------------------

    def check(self, packet: bytes | bytearray) -> Verdict:
        """Whether one received packet (CRC checked already) may be accepted; counted."""
        verdict = self._verdict(packet)
        self.stats.count(verdict)
        return verdict

    def _verdict(self, packet: bytes | bytearray) -> Verdict:
        if len(packet) < _HEADER_V2 + 2 + SIGNATURE_BLOCK_LEN or packet[0] != _MAGIC_V2:
            return Verdict.UNSIGNED
        if not packet[2] & _SIGNED:
            return Verdict.UNSIGNED
        expected = _signature(self._secret, packet[:-6])
        if not hmac.compare_digest(expected, bytes(packet[-6:])):
            return Verdict.BAD_SIGNATURE
        link_id = packet[-13]
        stamp = int.from_bytes(packet[-12:-6], "little")
        stream = (link_id, packet[5], packet[6])
        last = self.streams.get(stream)
        if last is not None and stamp <= last:
            return Verdict.REPLAYED
        if last is None and stamp + NEW_STREAM_WINDOW < self.timestamp:
            return Verdict.STALE_STREAM
        self.streams[stream] = stamp
        self.timestamp = max(self.timestamp, stamp)
        return Verdict.SIGNED
