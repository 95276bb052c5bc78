"""Connection strings in MAVProxy's form: ``udpin:HOST:PORT`` and ``udpout:HOST:PORT``.

Why MAVProxy's form: operators already type these for MAVProxy, mavlink-router
and SITL, so ``gcs serve --connect udpin:0.0.0.0:14550`` means what they expect.

- ``udpin:HOST:PORT``: bind HOST:PORT and listen; reply to whoever sent to us.
  Port 0 asks the OS for a free port (tests).
- ``udpout:HOST:PORT``: send to HOST:PORT; receive its replies on our
  ephemeral port.

IPv6 hosts go in brackets: ``udpin:[::1]:14550``. MAVProxy's bare ``udp:`` is
refused on purpose: tools disagree on whether it listens or sends.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, replace
from enum import StrEnum

_EXPECTED = "expected udpin:HOST:PORT or udpout:HOST:PORT"
_HOSTNAME_RE = re.compile(r"^[A-Za-z0-9]([A-Za-z0-9.\-]*[A-Za-z0-9])?$")
_IPV6_RE = re.compile(r"^[0-9A-Fa-f:.]+(%[A-Za-z0-9_.\-]+)?$")


class ConnectionStringError(ValueError):
    """A connection string that is not ``udpin:HOST:PORT`` or ``udpout:HOST:PORT``."""

    def __init__(self, text: str, problem: str) -> None:
        super().__init__(f"bad connection string {text!r}: {problem}")
        self.text = text
        """The string as given."""
        self.problem = problem
        """What is wrong with it."""


class LinkMode(StrEnum):
    """Which side of a UDP link we are."""

    UDPIN = "udpin"
    """Bind and listen; reply to the senders."""
    UDPOUT = "udpout"
    """Send to a known address; receive its replies."""


@dataclass(frozen=True, kw_only=True, slots=True)
class ConnectionSpec:
    """A parsed connection string."""

    mode: LinkMode
    """Listen (udpin) or send (udpout)."""
    host: str
    """Host name or address, without IPv6 brackets."""
    port: int
    """UDP port; 0 only for udpin (any free port)."""

    def __post_init__(self) -> None:
        low = 0 if self.mode is LinkMode.UDPIN else 1
        if not low <= self.port <= 65535:
            raise ConnectionStringError(str(self), f"port must be in {low}..65535, got {self.port}")

    @property
    def address(self) -> tuple[str, int]:
        """(host, port) for the socket API."""
        return self.host, self.port

    def __str__(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"{self.mode.value}:{host}:{self.port}"


def parse_connection(text: str) -> ConnectionSpec:
    """Parse ``udpin:HOST:PORT`` or ``udpout:HOST:PORT``; raise ConnectionStringError."""
    scheme, sep, rest = text.strip().partition(":")
    if not sep:
        raise ConnectionStringError(text, _EXPECTED)
    try:
        mode = LinkMode(scheme.lower())
    except ValueError:
        hint = (
            " (udp: is ambiguous; use udpin: to listen or udpout: to send)"
            if scheme.lower() == "udp"
            else ""
        )
        raise ConnectionStringError(text, _EXPECTED + hint) from None

    if rest.startswith("["):
        host, bracket, tail = rest[1:].partition("]")
        if not bracket or not tail.startswith(":"):
            raise ConnectionStringError(text, f"{_EXPECTED} (IPv6 as [ADDR]:PORT)")
        port_text = tail[1:]
        if not _IPV6_RE.match(host) or ":" not in host:
            raise ConnectionStringError(text, f"bad IPv6 address {host!r}")
    else:
        host, sep, port_text = rest.rpartition(":")
        if not sep:
            raise ConnectionStringError(text, _EXPECTED)
        if ":" in host:
            raise ConnectionStringError(text, "an IPv6 host must be in brackets: [ADDR]:PORT")
        if not host:
            raise ConnectionStringError(text, "missing host")
        if not _HOSTNAME_RE.match(host):
            raise ConnectionStringError(text, f"bad host {host!r}")

    if not port_text.isdigit():
        raise ConnectionStringError(text, f"port must be a number, got {port_text!r}")
    port = int(port_text)
    low = 0 if mode is LinkMode.UDPIN else 1
    if not low <= port <= 65535:
        raise ConnectionStringError(text, f"port must be in {low}..65535, got {port}")
    return ConnectionSpec(mode=mode, host=host, port=port)


def offset_connection(
    spec: ConnectionSpec, offset: int, *, mode: LinkMode = LinkMode.UDPIN, what: str = "process"
) -> ConnectionSpec:
    """The link PORT + `offset` when `spec` is of `mode` (the i-th process listening, the
    j-th network dialling; PORT 0: any free port), else `spec`.

    ValueError when the port would exceed 65535 ("port 65540 of process 6 exceeds 65535").
    """
    if spec.mode is not mode or spec.port == 0 or offset == 0:
        return spec
    port = spec.port + offset
    if port > 0xFFFF:
        raise ValueError(f"port {port} of {what} {offset + 1} exceeds 65535")
    return replace(spec, port=port)
