"""The ground station's UDP sockets, bound before the station exists.

`gcs serve --spawn` binds them first and starts the vehicles at once, so the
vehicle processes start (0.3-0.4 s of CPU each to their first heartbeat)
while this process imports and builds the station; what they send meanwhile
waits in the sockets' receive buffers. `gcs.server.serve` makes links of them.
One socket per MAVLink network: network 0 as configured, network j on its
port + j (after the port the OS gave network 0, if it was 0).
"""

from __future__ import annotations

from dataclasses import replace

from gcs.server.config import ServeConfig
from gcs.server.errors import LinkOpenError
from protocol.connection import parse_connection
from protocol.link import BoundSocket, bind_link

PORT_TRIES = 20
"""With port 0 and several networks: OS-chosen base ports tried until the ports after one
are free as well."""


async def bind_networks(config: ServeConfig, networks: int) -> list[BoundSocket]:
    """One bound socket per network (LinkOpenError naming the connection that failed)."""
    spec = parse_connection(config.connection)
    tries = PORT_TRIES if spec.port == 0 and config.connect is None and networks > 1 else 1
    for attempt in range(tries):
        try:
            return await _bind(config, networks)
        except LinkOpenError:
            if attempt == tries - 1:
                raise
    raise AssertionError("unreachable")


def connection_of(config: ServeConfig, network: int, base_port: int) -> str:
    """The connection string of `network`: the configured one, its port + `network` after
    network 0 (`base_port`: the port network 0 got)."""
    connection = config.connection
    if not network:
        return connection
    spec = parse_connection(connection)
    base = base_port if config.connect is None else spec.port
    if base + network > 0xFFFF:
        raise LinkOpenError(connection, OSError(f"port {base + network} of network {network}"))
    return str(replace(spec, port=base + network))


async def _bind(config: ServeConfig, networks: int) -> list[BoundSocket]:
    bound: list[BoundSocket] = []
    try:
        for network in range(networks):
            base = bound[0].local_address[1] if bound else 0
            connection = connection_of(config, network, base)
            try:
                bound.append(await bind_link(connection))
            except OSError as exc:  # the port is taken, the address not ours, the host unknown
                raise LinkOpenError(connection, exc) from exc
    except BaseException:
        for b in bound:
            b.close()
        raise
    return bound
