"""Where the page is served: `--web HOST:PORT`, parsed and bound (no web library needed)."""

from __future__ import annotations

import ipaddress
import socket
from dataclasses import dataclass

from gcs.web.errors import WebOpenError


@dataclass(frozen=True, kw_only=True)
class WebAddress:
    """Where to serve the page: `--web HOST:PORT`."""

    host: str
    port: int

    def __str__(self) -> str:
        return f"[{self.host}]:{self.port}" if ":" in self.host else f"{self.host}:{self.port}"


def parse_web_address(text: str) -> WebAddress:
    """`HOST:PORT` (`[::1]:8080` for IPv6; port 0 for a free one); ValueError says what is wrong."""
    host, sep, port_text = text.rpartition(":")
    if not sep or not host:
        raise ValueError("expected HOST:PORT, e.g. 127.0.0.1:8080")
    if host.startswith("[") and host.endswith("]"):
        host = host[1:-1]
    try:
        port = int(port_text)
    except ValueError:
        raise ValueError(f"port {port_text!r} is not a number") from None
    if not 0 <= port <= 65535:
        raise ValueError(f"port {port} is not in 0..65535")
    return WebAddress(host=host, port=port)


def is_loopback(host: str) -> bool:
    """A loopback address or localhost."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def is_wildcard(host: str) -> bool:
    """The address of every interface."""
    return host in ("0.0.0.0", "::", "")


def bind_web(address: WebAddress) -> socket.socket:
    """A listening TCP socket on `address` (raises WebOpenError)."""
    try:
        infos = socket.getaddrinfo(
            address.host, address.port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE
        )
    except socket.gaierror as exc:
        raise WebOpenError(str(address), exc) from exc
    family, kind, proto, _, sockaddr = infos[0]
    sock = socket.socket(family, kind, proto)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind(sockaddr)
        sock.listen(64)
        sock.setblocking(False)
    except OSError as exc:
        sock.close()
        raise WebOpenError(str(address), exc) from exc
    return sock
