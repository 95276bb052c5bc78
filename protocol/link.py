"""An asyncio MAVLink link over UDP, on the generated codec (no ``mavutil``).

Why not ``mavutil``: its connection objects mix sockets, polling and a dialect
chosen by environment variable; here the codec is sans-I/O and this module is
the only one that touches a socket.

Behaviour:

- ``udpin``: bind and listen. Every valid packet teaches us its sender's address
  under its system id (``peers``), so replies go to the right vehicle;
  ``send`` without an address routes a message with ``target_system`` to that
  peer and anything else to every known peer.
- ``udpout``: send to the configured address; replies arrive on our port.
- Each datagram is parsed on its own with a fresh robust parser, so garbage in
  one cannot corrupt the next. Malformed datagrams (bad CRC, bad framing,
  truncated, unknown ids) are counted in ``stats`` and never raise.
- Optionally every packet in and out goes to a .tlog (``protocol.tlog``).
- Received messages wait in a bounded queue; when it is full the oldest is
  dropped and counted, so a stalled consumer cannot exhaust memory.
- With a signing key (``protocol.signing``) every packet sent is signed and
  every packet received must be: unsigned, wrongly signed and replayed packets
  are dropped before anything else sees them (no peer is learnt from them,
  nothing is queued or logged) and counted in ``signing.stats``.
"""

from __future__ import annotations

import asyncio
import contextlib
import ipaddress
import logging
import socket
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any, Self

from protocol import codec
from protocol.connection import ConnectionSpec, LinkMode, parse_connection
from protocol.fastparse import PlainDecoder
from protocol.peerlog import PeerWarnings
from protocol.signing import LinkSigning, SigningKey, Verdict
from protocol.tlog import TlogWriter, now_us, split_packets

_log = logging.getLogger(__name__)

_REFUSAL_TEXT = {
    Verdict.UNSIGNED: "no signature",
    Verdict.BAD_SIGNATURE: "wrong signature",
    Verdict.REPLAYED: "replayed (timestamp not later than its stream's last)",
    Verdict.STALE_STREAM: "a new stream over a minute behind our timestamp",
}

Address = tuple[str, int]
"""A UDP peer as (host, port)."""


class LinkClosedError(ConnectionError):
    """The link was closed while waiting to receive."""


@dataclass(slots=True)
class LinkStats:
    """Counters of one link; cumulative since it was opened."""

    datagrams_in: int = 0
    """Datagrams received, good or bad."""
    datagrams_out: int = 0
    """Datagrams sent (one per destination)."""
    messages_in: int = 0
    """Valid MAVLink messages received and queued."""
    messages_out: int = 0
    """Packets packed and sent (a broadcast counts once)."""
    malformed_datagrams: int = 0
    """Datagrams with anything undecodable in them (bad CRC, garbage, truncation)."""
    bad_packets: int = 0
    """Undecodable chunks within those datagrams."""
    unknown_messages: int = 0
    """Well-framed packets with a message id our dialect does not have."""
    dropped_messages: int = 0
    """Messages dropped because the receive queue was full."""
    unroutable_sends: int = 0
    """Sends with no address and no known peer to send to."""
    socket_errors: int = 0
    """Errors reported by the socket (e.g. ICMP port unreachable)."""
    skipped_messages: int = 0
    """Packets of `MavlinkLink.skip_msgids` received: logged, not decoded."""


@dataclass(frozen=True, slots=True)
class Received:
    """A message and where it came from."""

    message: codec.MavlinkMessage
    """The parsed pymavlink message."""
    addr: Address
    """The UDP address it came from."""


_CLOSED = object()

MAX_DATAGRAM_BYTES = 1400
"""Packets sent together are joined into datagrams of at most this many bytes (under
Ethernet's 1500-byte MTU after the IP and UDP headers); MAVProxy, mavlink-router and
ArduPilot read every packet of a datagram."""

RECEIVE_BUFFER_BYTES = 4 * 2**20
"""The socket receive buffer asked for (the kernel caps it at net.core.rmem_max): a
swarm's bursts (acknowledgements, telemetry) must not overflow it while the loop is busy."""


def join_packets(packets: Iterable[bytes], limit: int = MAX_DATAGRAM_BYTES) -> list[bytes]:
    """Packets joined in order into as few datagrams of at most `limit` bytes as fit
    (a packet longer than `limit` goes alone)."""
    out: list[bytes] = []
    current = b""
    for packet in packets:
        if current and len(current) + len(packet) > limit:
            out.append(current)
            current = b""
        current += packet
    if current:
        out.append(current)
    return out


def _normalise(addr: Any) -> Address:
    # IPv6 addresses arrive as 4-tuples (host, port, flowinfo, scope_id).
    return str(addr[0]), int(addr[1])


class _Protocol(asyncio.DatagramProtocol):
    def __init__(self, link: MavlinkLink) -> None:
        self._link = link

    def datagram_received(self, data: bytes, addr: Any) -> None:
        try:
            self._link._on_datagram(data, _normalise(addr))
        except Exception as exc:  # a receiver must survive anything a datagram can do
            self._link.stats.malformed_datagrams += 1
            self._link.warnings.warn(
                "datagram-error", "error handling a datagram from %s: %r", str(addr), exc
            )
            _log.debug("error handling a datagram from %s", addr, exc_info=True)

    def error_received(self, exc: Exception) -> None:
        self._link.stats.socket_errors += 1
        _log.debug("socket error on %s: %s", self._link.spec, exc)

    def connection_lost(self, exc: Exception | None) -> None:
        self._link._on_closed()


class MavlinkLink:
    """A MAVLink endpoint on one UDP socket. Make one with ``open_link``."""

    def __init__(
        self,
        *,
        spec: ConnectionSpec,
        mav: Any,
        remote: Address | None,
        tlog: TlogWriter | None,
        queue_size: int,
        clock_us: Callable[[], int],
        signing: LinkSigning | None = None,
    ) -> None:
        self.spec = spec
        """The connection string this link was opened from."""
        self.skip_msgids: frozenset[int] = frozenset()
        """Message ids the owner has no use for (telemetry a ground station of thousands
        does not read): their packets go to the .tlog and `stats.skipped_messages`, and are
        never decoded, which is most of a swarm's receive cost."""
        self.stats = LinkStats()
        """Traffic and error counters."""
        self._mav = mav
        self._parser = codec.make_mavlink(0, 0, robust=True)
        """Parses every datagram received that `_plain` does not, emptied before each
        (`codec.reset_parser`)."""
        self._plain = PlainDecoder()
        """Decodes the plain datagrams (`protocol.fastparse`): most of them."""
        self._sources: dict[tuple[int, int], Any] = {(mav.srcSystem, mav.srcComponent): mav}
        """A codec per source (system, component) we send as: each has its own sequence."""
        self._remote = remote
        self._tlog = tlog
        self._clock_us = clock_us
        self._queue: asyncio.Queue[Received | object] = asyncio.Queue()
        self._queue_size = queue_size
        self._peers: dict[int, Address] = {}
        self._transport: asyncio.DatagramTransport | None = None
        self._closed = False
        self._corked: dict[Address, list[bytes]] | None = None
        """While corked (`cork`): the datagrams held for each destination, in order."""
        self.signing = signing
        """The link's signing state and counters (None: signing is off)."""
        self.warnings = PeerWarnings(_log)
        """This link's rate-limited warnings about what peers sent."""
        if signing is not None:
            signing.configure(mav)

    # --- properties -------------------------------------------------------------

    @property
    def source_system(self) -> int:
        """Our system id in outgoing packets."""
        return int(self._mav.srcSystem)

    @property
    def source_component(self) -> int:
        """Our component id in outgoing packets."""
        return int(self._mav.srcComponent)

    @property
    def local_address(self) -> Address:
        """The address our socket is bound to (the real port when 0 was asked)."""
        if self._transport is None:
            raise LinkClosedError(f"{self.spec}: link is not open")
        return _normalise(self._transport.get_extra_info("sockname"))

    @property
    def remote_address(self) -> Address | None:
        """For udpout, where we send by default."""
        return self._remote

    @property
    def peers(self) -> Mapping[int, Address]:
        """Last address seen for each source system id."""
        return dict(self._peers)

    @property
    def closed(self) -> bool:
        """Whether the link is closed."""
        return self._closed

    # --- sending ----------------------------------------------------------------

    def pack(self, message: codec.MavlinkMessage, source: tuple[int, int] | None = None) -> bytes:
        """Serialise with our system/component ids (or `source`'s: the vehicles of one
        process share a link) and that source's next sequence number (signed when the
        link signs)."""
        mav = self._mav if source is None else self._codec_of(source)
        if self.signing is not None:
            return self.signing.pack(mav, message)
        return codec.pack(mav, message)

    def _codec_of(self, source: tuple[int, int]) -> Any:
        mav = self._sources.get(source)
        if mav is None:
            mav = codec.make_mavlink(*source)
            if self.signing is not None:
                self.signing.configure(mav)
            self._sources[source] = mav
        return mav

    def send(
        self,
        message: codec.MavlinkMessage | bytes,
        addr: Address | None = None,
        *,
        source: tuple[int, int] | None = None,
    ) -> int:
        """Send a message (packed here, from `source` if given) or raw packet bytes; return
        the datagrams sent.

        Without ``addr``: udpout sends to its remote; udpin sends a message that
        has a known ``target_system`` to that peer, anything else to every known
        peer, and counts an unroutable send when it knows nobody.
        """
        if addr is not None:
            destinations = [addr]
        elif self._remote is not None:
            destinations = [self._remote]
        else:
            destinations = self._route(message)
        return self._send(message, destinations, source)

    def send_many(
        self,
        messages: Sequence[tuple[codec.MavlinkMessage, tuple[int, int] | None]],
        addr: Address | None = None,
    ) -> int:
        """Send (message, source) pairs to `addr` (udpout: the remote by default) in as few
        datagrams as fit (`join_packets`); return the datagrams sent."""
        if self._transport is None or self._closed:
            raise LinkClosedError(f"{self.spec}: link is closed")
        destination = addr if addr is not None else self._remote
        if destination is None:
            self.stats.unroutable_sends += len(messages)
            return 0
        packets = [self.pack(message, source) for message, source in messages]
        stamp = self._clock_us()
        self.stats.messages_out += len(packets)
        datagrams = join_packets(packets)
        for data in datagrams:
            if self._tlog is not None:
                self._tlog.write_packets(data, timestamp_us=stamp)
            self._sendto(data, destination)
        return len(datagrams)

    def send_to_system(self, system_id: int, message: codec.MavlinkMessage | bytes) -> int:
        """Send to the address last seen for ``system_id``; 0 (and counted) if unknown."""
        addr = self._peers.get(system_id)
        if addr is None:
            self.stats.unroutable_sends += 1
            return 0
        return self.send(message, addr)

    def broadcast(self, message: codec.MavlinkMessage | bytes) -> int:
        """Send one packet to every known peer (and the udpout remote)."""
        destinations = list(dict.fromkeys(self._peers.values()))
        if self._remote is not None and self._remote not in destinations:
            destinations.append(self._remote)
        return self._send(message, destinations)

    def _send(
        self,
        message: codec.MavlinkMessage | bytes,
        destinations: list[Address],
        source: tuple[int, int] | None = None,
    ) -> int:
        # Pack once: a broadcast is one packet (one sequence number) to many peers.
        if self._transport is None or self._closed:
            raise LinkClosedError(f"{self.spec}: link is closed")
        if not destinations:
            self.stats.unroutable_sends += 1
            return 0
        if isinstance(message, bytes | bytearray):
            data = bytes(message)
            if self.signing is not None:
                data = self.signing.sign_packets(data)
        else:
            data = self.pack(message, source)
        self.stats.messages_out += 1
        if self._tlog is not None:
            self._tlog.write_packets(data, timestamp_us=self._clock_us())
        for destination in destinations:
            self._sendto(data, destination)
        return len(destinations)

    def _sendto(self, data: bytes, destination: Address) -> None:
        assert self._transport is not None
        if self._corked is not None:
            self._corked.setdefault(destination, []).append(data)
            return
        self._transport.sendto(data, destination)
        self.stats.datagrams_out += 1

    def cork(self) -> None:
        """Hold what is sent from now on until `uncork`: then each destination gets its packets
        in order, joined into as few datagrams as fit (`join_packets`).

        For a burst that goes out in several calls (a step's relays, its commands, then the
        tick): one datagram wakes the peer once, instead of once per call. The caller uncorks
        before it waits on an answer to what it sent.
        """
        if self._corked is None:
            self._corked = {}

    def uncork(self) -> None:
        """Send what `cork` held (nothing when not corked or closed meanwhile)."""
        held, self._corked = self._corked, None
        if not held or self._transport is None or self._closed:
            return
        for destination, chunks in held.items():
            for data in join_packets(chunks):
                self._sendto(data, destination)

    def _route(self, message: codec.MavlinkMessage | bytes) -> list[Address]:
        if not isinstance(message, bytes | bytearray):
            target = getattr(message, "target_system", 0)
            if target and target in self._peers:
                return [self._peers[target]]
        return list(dict.fromkeys(self._peers.values()))

    # --- receiving --------------------------------------------------------------

    async def recv(self) -> Received:
        """The next message; raises LinkClosedError once the link is closed."""
        if self._closed and self._queue.empty():
            raise LinkClosedError(f"{self.spec}: link is closed")
        item = await self._queue.get()
        if item is _CLOSED:
            self._queue.put_nowait(_CLOSED)  # wake any other waiter too
            raise LinkClosedError(f"{self.spec}: link is closed")
        assert isinstance(item, Received)
        return item

    def drain(self, limit: int) -> list[Received]:
        """Up to `limit` messages already received, without waiting (the rest of a datagram
        `recv` returned the first message of); fewer at the close."""
        out: list[Received] = []
        queue = self._queue
        while len(out) < limit and not queue.empty():
            item = queue.get_nowait()
            if item is _CLOSED:
                queue.put_nowait(_CLOSED)  # `recv` raises it next
                break
            assert isinstance(item, Received)
            out.append(item)
        return out

    async def recv_match(
        self, predicate: Callable[[Received], bool], *, timeout_s: float
    ) -> Received:
        """The next message for which ``predicate`` is true, skipping others.

        Raises TimeoutError after ``timeout_s``. Meant for tests and scripts; a
        server should dispatch everything from one receive loop instead.
        """
        async with asyncio.timeout(timeout_s):
            while True:
                received = await self.recv()
                if predicate(received):
                    return received

    def __aiter__(self) -> Self:
        return self

    async def __anext__(self) -> Received:
        try:
            return await self.recv()
        except LinkClosedError:
            raise StopAsyncIteration from None

    def _on_datagram(self, data: bytes, addr: Address) -> None:
        self.stats.datagrams_in += 1
        kept = self._prefiltered(data, addr)
        if kept is None:
            return
        data, checked = kept
        plain = self._plain.messages(data)
        if plain is not None:  # whole, unsigned, known and sound: no byte-by-byte parse
            self._deliver(plain, addr, checked=checked)
            return
        parser = codec.reset_parser(self._parser)
        try:
            messages = parser.parse_buffer(data) or []
        except Exception:  # robust parsing should not raise; count it if it does
            self.stats.malformed_datagrams += 1
            self.stats.bad_packets += 1
            return
        bad = self._deliver(messages, addr, checked=checked)
        if parser.buf_len() > 0:  # a packet cut short at the end of the datagram
            bad += 1
        if bad or not messages:
            self.stats.malformed_datagrams += 1
            self.stats.bad_packets += max(bad, 1)

    def _prefiltered(self, data: bytes, addr: Address) -> tuple[bytes, bool] | None:
        """`data` less the badly signed and the skipped packets, and whether its signatures
        were checked; None when nothing is left."""
        checked = False
        if self.signing is not None:
            framed = self._signed_packets(data, addr)
            if framed is not None:  # signatures checked before the (costlier) decoding
                if not framed:
                    return None
                data, checked = framed, True
        if self.skip_msgids:
            data = self._without_skipped(data)
            if not data:
                return None
        return data, checked

    def _deliver(self, messages: list[Any], addr: Address, *, checked: bool) -> int:
        """Log and queue the parsed `messages` of one datagram; the number of bad ones."""
        bad = 0
        stamp = self._clock_us() if self._tlog is not None else 0
        for msg in messages:
            kind = msg.get_type()
            if kind == "BAD_DATA":
                bad += 1
                continue
            if self.signing is not None and not checked and not self._signed(msg, addr):
                continue
            if self._tlog is not None:
                self._tlog.write(msg.get_msgbuf(), timestamp_us=stamp, flush=False)
            if kind.startswith("UNKNOWN_"):
                self.stats.unknown_messages += 1
                continue
            system_id = msg.get_srcSystem()
            if system_id:
                self._peers[system_id] = addr
            self._enqueue(Received(msg, addr))
        if self._tlog is not None:
            self._tlog.flush()  # the datagram's records, at once
        return bad

    def _without_skipped(self, data: bytes) -> bytes:
        """`data` less the well-framed packets of `skip_msgids` (logged and counted)."""
        try:
            packets = split_packets(data)
        except ValueError:
            return data  # garbage or truncation: the parser counts it
        kept = []
        stamp = self._clock_us() if self._tlog is not None else 0
        for packet in packets:
            v2 = packet[0] == 0xFD
            msg_id = packet[7] | packet[8] << 8 | packet[9] << 16 if v2 else packet[5]
            if msg_id in self.skip_msgids:
                self.stats.skipped_messages += 1
                if self._tlog is not None:
                    self._tlog.write(packet, timestamp_us=stamp, flush=False)
            else:
                kept.append(packet)
        if self._tlog is not None and len(kept) < len(packets):
            self._tlog.flush()
        return b"".join(kept)

    def _signed_packets(self, data: bytes, addr: Address) -> bytes | None:
        """The correctly signed packets of a well-framed datagram (None: not well framed)."""
        try:
            packets = split_packets(data)
        except ValueError:
            return None  # garbage or truncation: the parser counts it, then each message
        return b"".join(p for p in packets if self._packet_signed(p, addr))

    def _packet_signed(self, packet: bytes, addr: Address) -> bool:
        assert self.signing is not None
        verdict = self.signing.check(packet)
        if verdict is Verdict.SIGNED:
            return True
        msg_id = packet[7] | packet[8] << 8 | packet[9] << 16 if len(packet) > 9 else -1
        msgtype = codec.mavlink_module().mavlink_map.get(msg_id) if packet[0] == 0xFD else None
        self._refused_unsigned(
            verdict, msgtype.msgname if msgtype else f"message {msg_id}", packet[5], addr
        )
        return False

    def _signed(self, msg: codec.MavlinkMessage, addr: Address) -> bool:
        assert self.signing is not None
        verdict = self.signing.check(msg.get_msgbuf())
        if verdict is Verdict.SIGNED:
            return True
        self._refused_unsigned(verdict, msg.get_type(), msg.get_srcSystem(), addr)
        return False

    def _refused_unsigned(self, verdict: Verdict, kind: str, sysid: int, addr: Address) -> None:
        self.warnings.warn(
            f"signing:{verdict.value}",
            "%s: dropped %s from system %d at %s:%d: %s (signing is on)",
            str(self.spec),
            kind,
            sysid,
            *addr,
            _REFUSAL_TEXT[verdict],
        )

    def _enqueue(self, received: Received) -> None:
        if self._queue.qsize() >= self._queue_size:
            with contextlib.suppress(asyncio.QueueEmpty):
                self._queue.get_nowait()
                self.stats.dropped_messages += 1
        self._queue.put_nowait(received)
        self.stats.messages_in += 1

    # --- lifecycle ----------------------------------------------------------------

    def close(self) -> None:
        """Close the socket and the tlog; pending and future ``recv`` raise LinkClosedError."""
        if self._transport is not None:
            self._transport.close()
        self._on_closed()

    def _on_closed(self) -> None:
        if self._closed:
            return
        self._closed = True
        if self._tlog is not None:
            self._tlog.close()
        self._queue.put_nowait(_CLOSED)

    async def __aenter__(self) -> Self:
        return self

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


def _is_loopback(host: str) -> bool:
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return host == "localhost"


async def _resolve(host: str, port: int) -> tuple[socket.AddressFamily, Address]:
    try:  # an address needs no resolver: no thread of the loop's executor either (a process
        # that runs only its main thread may fork its vehicles, `protocol.supervisor`)
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_DGRAM, flags=socket.AI_NUMERICHOST)
    except socket.gaierror:
        infos = await asyncio.get_running_loop().getaddrinfo(host, port, type=socket.SOCK_DGRAM)
    if not infos:  # pragma: no cover - getaddrinfo raises instead
        raise OSError(f"cannot resolve {host!r}")
    # Prefer IPv4 as MAVProxy does, so "localhost" on both ends meets on 127.0.0.1.
    infos.sort(key=lambda info: info[0] != socket.AF_INET)
    family, _, _, _, sockaddr = infos[0]
    return family, _normalise(sockaddr)


@dataclass(frozen=True, slots=True)
class BoundSocket:
    """A link's UDP socket, bound and not yet read: `open_link(bound=...)` makes it a link.

    Datagrams that arrive before then wait in its receive buffer.
    """

    spec: ConnectionSpec
    sock: socket.socket
    remote: Address | None
    """udpout: the peer every packet goes to; udpin: None."""

    @property
    def local_address(self) -> Address:
        """The address it is bound to (port 0 resolved by the OS)."""
        return _normalise(self.sock.getsockname())

    def close(self) -> None:
        """Close the socket (when it is not made a link after all)."""
        self.sock.close()


async def bind_link(
    connection: str | ConnectionSpec, *, bind_host: str | None = None
) -> BoundSocket:
    """The socket of a link to ``connection``, bound (``open_link``'s first half; OSError when
    the port is taken, the address not ours, the host unknown).

    A udpout link sends from ``bind_host`` if given, else from loopback to a
    loopback peer and from any address otherwise.
    """
    spec = parse_connection(connection) if isinstance(connection, str) else connection
    family, target = await _resolve(spec.host, spec.port)
    sock = socket.socket(family, socket.SOCK_DGRAM)
    try:
        sock.setblocking(False)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER_BYTES)
        if spec.mode is LinkMode.UDPIN:
            sock.bind(target)
            remote = None
        else:
            wildcard = "::" if family == socket.AF_INET6 else "0.0.0.0"
            loopback = "::1" if family == socket.AF_INET6 else "127.0.0.1"
            default = loopback if _is_loopback(target[0]) else wildcard
            sock.bind((default if bind_host is None else bind_host, 0))
            remote = target
    except OSError:
        sock.close()
        raise
    return BoundSocket(spec=spec, sock=sock, remote=remote)


async def open_link(
    connection: str | ConnectionSpec,
    *,
    source_system: int,
    source_component: int,
    tlog_path: str | Path | None = None,
    queue_size: int = 4096,
    clock_us: Callable[[], int] = now_us,
    signing_key: SigningKey | None = None,
    link_id: int = 0,
    bind_host: str | None = None,
    tlog_append: bool = False,
    tlog_flush_s: float = 0.0,
    bound: BoundSocket | None = None,
) -> MavlinkLink:
    """Open a link from a connection string such as ``udpin:0.0.0.0:14550``.

    ``source_system``/``source_component`` go into every packet we send;
    ``tlog_path`` logs all traffic; ``clock_us`` stamps the log. With
    ``signing_key`` the link signs what it sends (with ``link_id`` in the
    signature block) and accepts only correctly signed packets. A udpout link
    sends from ``bind_host`` if given (the address of this host that the peer
    should see), else from loopback to a loopback peer and from any address
    otherwise. With ``tlog_append`` the log is continued, not started afresh;
    ``tlog_flush_s`` is its `TlogWriter.flush_every_s` (0: flushed every datagram).
    With ``bound`` (`bind_link`'s, for ``connection``) its socket is used, not
    a new one; the link owns it from here, and closes it if this fails.
    """
    if queue_size < 1:
        if bound is not None:
            bound.close()
        raise ValueError(f"queue_size: must be >= 1, got {queue_size}")
    if bound is None:
        bound = await bind_link(connection, bind_host=bind_host)
    spec, sock, remote = bound.spec, bound.sock, bound.remote
    try:
        mav = codec.make_mavlink(source_system, source_component)
        tlog = (
            None
            if tlog_path is None
            else TlogWriter(tlog_path, append=tlog_append, flush_every_s=tlog_flush_s)
        )
        signing = None if signing_key is None else LinkSigning(signing_key, link_id=link_id)
        link = MavlinkLink(
            spec=spec,
            mav=mav,
            remote=remote,
            tlog=tlog,
            queue_size=queue_size,
            clock_us=clock_us,
            signing=signing,
        )
        loop = asyncio.get_running_loop()
        transport, _ = await loop.create_datagram_endpoint(lambda: _Protocol(link), sock=sock)
    except BaseException:
        sock.close()
        raise
    link._transport = transport
    return link
